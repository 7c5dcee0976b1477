"""The wheel: it carries what walkswap needs at run time, and it runs when installed.

Built with ``pip wheel --no-build-isolation`` from a copy of the package
(so the source tree gets no ``build/``).  The installed check makes a fresh
virtual environment without access to the source tree: the wheel is
installed there with pip, and only the dependencies are borrowed from the
running environment (a ``.pth`` line naming its site-packages, so nothing
is downloaded and no editable ``walkswap`` finder comes along).  It runs
from an empty folder with no PYTHONPATH.

``WALKSWAP_WHEEL_DEMO=1`` makes the installed check run the full
``walkswap demo -o DIR`` (minutes; the CI step), instead of the demo job on
a small shot.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _git_files(under: str) -> list:
    """Files of the package as committed (or added), so stray outputs do not count."""
    try:
        out = subprocess.run(["git", "ls-files", under], cwd=REPO, capture_output=True,
                             text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: cannot tell the package's files")
    return [f for f in out if (REPO / f).is_file()]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    pytest.importorskip("wheel", reason="building a wheel with setuptools needs 'wheel'")
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    for rel in _git_files("walkswap"):
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO / rel, src / rel)
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                           "--no-build-isolation", "--no-index", "-q", "-w", str(out)],
                          capture_output=True, text=True, cwd=src)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    wheels = list(out.glob("walkswap-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_the_wheel_holds_the_package_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    committed = _git_files("walkswap/data") + _git_files("walkswap/tracks/schemas")
    assert any(f.endswith("avatar.yaml") for f in committed)
    assert any(f.endswith(".json") for f in committed)
    missing = sorted(f for f in committed if f not in names)
    assert not missing, f"package data missing from the wheel: {missing}"
    # the rig's meshes, as the rig file names them
    import yaml

    rig = yaml.safe_load(zipfile.ZipFile(wheel).read(
        "walkswap/data/avatars/default/avatar.yaml"))
    for part in rig["parts"].values():
        assert f"walkswap/data/avatars/default/{part['mesh']}" in names
    # and every module
    assert not sorted(f for f in _git_files("walkswap") if f.endswith(".py")
                      and f not in names)
    # the console script and the built-in plugins
    meta = zipfile.ZipFile(wheel).read(
        next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
    assert "walkswap = walkswap.cli:entry" in meta
    assert "histogram-mode = walkswap.background.histogram" in meta


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("venv")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                                             "['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    proc = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install",
                           "--no-deps", "--no-index", "-q", str(wheel)],
                          capture_output=True, text=True, env=env, cwd=root)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (Path(purelib) / "walkswap" / "__init__.py").is_file(), proc.stdout
    # then the dependencies of the running environment (after the install, or
    # pip would take its editable walkswap for this one), without its .pth files
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    Path(purelib, "walkswap_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    cwd = root / "work"
    cwd.mkdir()
    return {"python": py, "bin": venv / "bin", "site": Path(purelib), "env": env, "cwd": cwd}


def _run(inst, args, timeout=900):
    return subprocess.run(args, cwd=inst["cwd"], env=inst["env"], capture_output=True,
                          text=True, timeout=timeout)


_PROBE = """
import json, walkswap
from walkswap.avatar import default_rig_path, load_rig
from walkswap.tracks import load_schema
rig = load_rig(default_rig_path())
print(json.dumps({"module": walkswap.__file__, "rig": default_rig_path(),
                  "parts": sorted(rig.parts), "schema": load_schema()["$id"]}))
"""


def test_the_installed_wheel_finds_its_data_outside_the_source_tree(installed):
    proc = _run(installed, [str(installed["python"]), "-c", _PROBE])
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout)
    site = installed["site"].resolve()
    assert Path(found["module"]).resolve().is_relative_to(site), found
    assert Path(found["rig"]).resolve().is_relative_to(site), found
    assert not Path(found["module"]).resolve().is_relative_to(REPO)
    assert {"head", "torso", "pelvis", "foot_l", "foot_r"} <= set(found["parts"])
    assert found["schema"]


_SMALL_DEMO = """
import sys
from walkswap.demo import run_demo
files = run_demo(sys.argv[1], quiet=True, shot=dict(n_frames=16, width=240, height=135,
                 first_frame=1001, direction_deg=0.0, occluder=True, seed=7))
print(files["composite"])
"""


def test_the_installed_demo_runs(installed):
    out = installed["cwd"] / "demo"
    if os.environ.get("WALKSWAP_WHEEL_DEMO") == "1":
        proc = _run(installed, [str(installed["bin"] / "walkswap"), "demo", "-q", "-o",
                                str(out)], timeout=3600)
    else:
        proc = _run(installed, [str(installed["python"]), "-c", _SMALL_DEMO, str(out)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (out / "contact_sheet.png").stat().st_size > 1000
    assert (out / "tracks.json").is_file()
    assert len(list((out / "composite").glob("composite.*.png"))) >= 16
    # the console script is installed and starts
    proc = _run(installed, [str(installed["bin"] / "walkswap"), "--version"])
    assert proc.returncode == 0 and proc.stdout.startswith("walkswap "), proc
