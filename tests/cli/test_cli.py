"""CLI behaviour: exit codes, one-line messages, outputs on small real files."""

import numpy as np
import pytest

from walkswap.cli import main


def _write_frames(tmp_path, n=12, size=(48, 64), gap=None):
    from walkswap.io import write_image

    rng = np.random.default_rng(0)
    bg = rng.uniform(0.1, 0.6, size=size + (3,)).astype(np.float32)
    d = tmp_path / "in"
    d.mkdir()
    for i in range(n):
        frame = 1001 + i
        if gap is not None and frame in gap:
            continue
        img = bg.copy()
        x = 4 + 4 * i
        img[10:30, x:x + 6] = [0.9, 0.1, 0.1]
        write_image(str(d / f"shot.{frame:04d}.png"), img)
    return bg, str(d / "shot.####.png")


def test_version(capsys):
    assert main(["--version"]) == 0
    assert "walkswap" in capsys.readouterr().out


def test_help_everywhere(capsys):
    for cmd in (["--help"], ["plate", "--help"], ["matte", "--help"], ["plugins", "--help"]):
        assert main(cmd) == 0
    assert "usage" in capsys.readouterr().out


def test_plate_and_matte_roundtrip(tmp_path, capsys):
    from walkswap.io import open_sequence, read_rgb

    bg, pattern = _write_frames(tmp_path)
    plate = tmp_path / "plate.exr"
    assert main(["plate", pattern, "-o", str(plate), "-q"]) == 0
    got = read_rgb(str(plate))
    # 8-bit source: the plate equals the background up to quantisation.
    np.testing.assert_allclose(got, bg, atol=0.01)
    out = tmp_path / "m"
    out.mkdir()
    assert main(["matte", pattern, "--plate", str(plate), "-o",
                 str(out / "matte.####.png"), "-q"]) == 0
    seq = open_sequence(str(out / "matte.####.png"))
    assert seq.frames == tuple(range(1001, 1013))
    m = seq.read(1003)[..., 0] > 0.5
    assert m[20, 4 + 8 + 3] and not m[40, 60]


def test_missing_frames_named(tmp_path, capsys):
    _, pattern = _write_frames(tmp_path, gap={1004, 1005})
    code = main(["plate", pattern, "-o", str(tmp_path / "p.exr")])
    err = capsys.readouterr().err
    assert code == 2
    assert "1004" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p.exr").exists()


def test_unknown_model_lists_available(tmp_path, capsys):
    _, pattern = _write_frames(tmp_path, n=3)
    code = main(["plate", pattern, "-o", str(tmp_path / "p.exr"), "--model", "nope"])
    err = capsys.readouterr().err
    assert code == 2 and "histogram-mode" in err


def test_corrupt_frame_named(tmp_path, capsys):
    _, pattern = _write_frames(tmp_path, n=5)
    bad = tmp_path / "in" / "shot.1003.png"
    bad.write_bytes(b"not a png at all")
    code = main(["plate", pattern, "-o", str(tmp_path / "p.exr"), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and "1003" in err and "shot.1003.png" in err


def test_no_match(tmp_path, capsys):
    code = main(["plate", str(tmp_path / "nothing.####.exr"), "-o", str(tmp_path / "p.exr")])
    assert code == 2
    assert "nothing" in capsys.readouterr().err


def test_unwritable_output(tmp_path, capsys):
    _, pattern = _write_frames(tmp_path, n=3)
    code = main(["plate", pattern, "-o", str(tmp_path / "no" / "such" / "p.exr"), "-q"])
    assert code == 2
    assert "does not exist" in capsys.readouterr().err


def test_debug_shows_traceback(tmp_path):
    from walkswap.errors import WalkswapError

    with pytest.raises(WalkswapError):
        main(["--debug", "plate", str(tmp_path / "x.####.exr"), "-o", str(tmp_path / "p.exr")])


def test_usage_error_exit_2(capsys):
    assert main(["plate"]) == 2
    assert main(["frobnicate"]) == 2


def test_bad_threshold(tmp_path, capsys):
    _, pattern = _write_frames(tmp_path, n=3)
    code = main(["matte", pattern, "--plate", "p.exr", "-o", "m.####.png", "--threshold", "x"])
    assert code == 2 and "--threshold" in capsys.readouterr().err


def test_plugins_command(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "histogram-mode" in out and "median" in out


@pytest.mark.parametrize("argv, status", [(["--version"], 0), (["no-such-command"], 2)])
def test_the_command_ends_with_mains_status_after_the_exit_handlers(tmp_path, argv, status):
    # walkswap.cli.entry skips Python's teardown, not the exit handlers or the
    # streams: a handler's line (and a buffered one) reach the pipe
    import subprocess
    import sys

    code = ("import atexit, sys, walkswap.cli as cli\n"
            "atexit.register(lambda: print('handler ran', flush=True))\n"
            "print('buffered line', end='')\n"
            f"cli.entry({argv!r})\n"
            "print('not reached')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == status, proc.stderr
    assert "handler ran" in proc.stdout and "buffered line" in proc.stdout
    assert "not reached" not in proc.stdout
