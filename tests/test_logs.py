"""Logs a farm can read: the walkswap logger, -v, --log-file, progress lines off a terminal."""

from __future__ import annotations

import io
import re

import numpy as np
import pytest

from walkswap import logs
from walkswap.cli import main
from walkswap.progress import Progress

LINE = re.compile(r"^(?P<label>\w+): (?P<done>\d+)/(?P<total>\d+) \((?P<pct>\d+)%\), "
                  r"(?P<rate>[\d.]+) frames/s(, ETA (?P<eta>\S+)|, (?P<took>\S+))$")


class FakeClock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def _seconds(text) -> int:
    """'1h06m' / '2m05s' / '42s' -> seconds (minutes for the hour form)."""
    m = re.fullmatch(r"(?:(\d+)h)?(?:(\d+)m)?(?:(\d+)s)?", text)
    h, mi, s = (int(g or 0) for g in m.groups())
    return h * 3600 + mi * 60 + s


def _lines(text) -> list:
    return [LINE.match(line) for line in text.splitlines() if LINE.match(line)]


def test_progress_lines_every_tenth_with_rate_and_eta(capsys):
    clock = FakeClock()
    with logs.configured():
        with Progress("matte", 100, enabled=False, clock=clock) as bar:
            for done in range(1, 101):
                clock.t += 2.0                      # 0.5 frames/s
                bar(done, 100)
    err = capsys.readouterr().err                   # off a terminal: standard error
    lines = _lines(err)
    assert [int(m["done"]) for m in lines] == list(range(10, 101, 10))
    for m in lines:
        done = int(m["done"])
        assert m["label"] == "matte" and int(m["pct"]) == done
        assert float(m["rate"]) == pytest.approx(0.5)
        if done < 100:
            assert _seconds(m["eta"]) == pytest.approx((100 - done) * 2.0, abs=1)
        else:
            assert _seconds(m["took"]) == 200


def test_progress_lines_every_30_s_when_a_tenth_takes_longer(capsys):
    clock = FakeClock()
    with logs.configured():
        bar = Progress("render", 1000, enabled=False, clock=clock)
        for done in range(1, 121):
            clock.t += 4.0                          # 0.25 frames/s: 10 % is 400 s
            bar(done)
        bar.close()
    lines = _lines(capsys.readouterr().err)
    # a line once 30 s have passed (8 frames), and at the 10 % mark (frame 100)
    assert [int(m["done"]) for m in lines] == list(range(8, 100, 8)) + [100, 108, 116, 120]
    first = lines[0]
    assert float(first["rate"]) == pytest.approx(0.25)
    assert _seconds(first["eta"]) == pytest.approx(992 / 0.25, abs=60)   # 1h06m


def test_no_lines_on_the_console_where_the_bar_draws(capsys, tmp_path):
    clock = FakeClock()
    tty = io.StringIO()
    log = tmp_path / "walkswap.log"
    with logs.configured(log_file=log):
        with Progress("plate", 10, enabled=True, stream=tty, clock=clock) as bar:
            for done in range(1, 11):
                clock.t += 1.0
                bar(done, 10)
    captured = capsys.readouterr()
    assert not _lines(captured.err) and not _lines(captured.out)
    assert "plate" in tty.getvalue() and "[" in tty.getvalue()          # the bar
    in_file = [line.split(" INFO    ", 1)[1] for line in log.read_text().splitlines()]
    assert [int(m["done"]) for m in _lines("\n".join(in_file))] == list(range(1, 11))


def test_unconfigured_library_progress_is_silent(capsys):
    assert not logs.is_configured()
    with Progress("matte", 10, enabled=False) as bar:
        for done in range(1, 11):
            bar(done, 10)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


@pytest.fixture
def frames(tmp_path):
    from walkswap.io import frame_path, write_image

    rng = np.random.default_rng(3)
    pattern = str(tmp_path / "shot" / "f.####.png")
    (tmp_path / "shot").mkdir()
    for f in range(1, 13):
        write_image(frame_path(pattern, f), rng.random((12, 16, 3)).astype(np.float32))
    return pattern


def test_plate_command_logs_to_a_file_and_off_a_terminal(frames, tmp_path, capsys):
    log = tmp_path / "logs" / "plate.log"
    log.parent.mkdir()
    plate = tmp_path / "plate.png"
    assert main(["plate", frames, "-o", str(plate), "--log-file", str(log)]) == 0
    captured = capsys.readouterr()
    # the result line on stdout as before; progress lines with rate and ETA on stderr
    assert captured.out.startswith(f"wrote {plate} (12 frames, histogram-mode")
    progress = _lines(captured.err)
    assert progress and int(progress[-1]["done"]) == int(progress[-1]["total"])
    assert any(m["eta"] for m in progress)
    text = log.read_text(encoding="utf-8")
    assert re.search(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3} INFO    wrote ", text, re.M)
    assert re.search(r" INFO    plate: \d+/\d+ \(100%\), [\d.]+ frames/s", text)
    assert "DEBUG" not in text


def test_verbose_adds_debug_lines_and_quiet_keeps_the_file(frames, tmp_path, capsys):
    log = tmp_path / "v.log"
    assert main(["-v", "plate", frames, "-o", str(tmp_path / "p.png"),
                 "--log-file", str(log)]) == 0
    out = capsys.readouterr().out
    assert "debug: walkswap plate:" in out
    assert " DEBUG   walkswap plate: " in log.read_text(encoding="utf-8")

    quiet = tmp_path / "q.log"
    assert main(["plate", frames, "-o", str(tmp_path / "q.png"), "-q",
                 "--log-file", str(quiet)]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and not _lines(captured.err)
    assert " INFO    wrote " in quiet.read_text(encoding="utf-8")


def test_unwritable_log_file_is_one_line(frames, tmp_path, capsys):
    bad = tmp_path / "missing" / "x.log"
    assert main(["plate", frames, "-o", str(tmp_path / "p.png"), "--log-file", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]
    assert not logs.is_configured()
