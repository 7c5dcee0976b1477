"""Shared fixtures: paths to the real material in ../shared, fake plugin installs."""

from __future__ import annotations

import os
import sys
import textwrap
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def shared_file(*parts: str) -> Path:
    """A file under ../shared, or skip the test with the reason."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"real material not available: ../shared/{'/'.join(parts)} is absent")
    return path


@pytest.fixture(scope="session")
def shared():
    """``shared("realdata", "walking", "walking.avi")``: a path under ../shared, or skip."""
    return shared_file


@pytest.fixture
def fake_plugins(tmp_path, monkeypatch):
    """Install fake plugin distributions (dist-info + module) on sys.path.

    Returns a function ``install(dist, version, entries, module_name, source)``
    where ``entries`` maps group -> {name: "module:attr"}.
    """
    root = tmp_path / "site"
    root.mkdir()
    monkeypatch.syspath_prepend(str(root))

    def install(dist, version, entries, module_name=None, source=None):
        info = root / f"{dist}-{version}.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(
            f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
        lines = []
        for group, items in entries.items():
            lines.append(f"[{group}]")
            lines.extend(f"{k} = {v}" for k, v in items.items())
        (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
        if module_name is not None:
            (root / f"{module_name}.py").write_text(textwrap.dedent(source))
            sys.modules.pop(module_name, None)

    yield install
    for name in list(sys.modules):
        if name.startswith("fakeplug"):
            sys.modules.pop(name, None)
