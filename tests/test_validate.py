"""walkswap.validate: one check per concept, the same words from the CLI and the job file."""

from __future__ import annotations

import os

import numpy as np
import pytest

from walkswap.errors import InputError
from walkswap.progress import Progress, chained
from walkswap.validate import (check_focal_px, check_height_m, check_output_file,
                               check_output_folder, parse_threshold, plugin_passes)


@pytest.mark.parametrize("value", [0.3, 0.1, 3.0, 4.5, -1.0, float("nan"), float("inf")])
def test_implausible_heights_are_refused(value):
    with pytest.raises(InputError, match=r"^camera\.height_m: "):
        check_height_m(value, key="camera.height_m")


def test_plausible_heights_and_none_pass():
    assert check_height_m(None) is None
    assert check_height_m(1.72) == 1.72
    assert check_height_m(2) == 2.0


def test_focal_length_positive_and_not_with_a_camera_file():
    assert check_focal_px(None, camera_file="cam.yaml") is None
    assert check_focal_px(1100, camera_file=None) == 1100.0
    with pytest.raises(InputError, match="--focal-px: must be positive, got -5"):
        check_focal_px(-5.0)
    with pytest.raises(InputError, match="--focal-px: is for shots without a camera file") \
            as info:
        check_focal_px(1100.0, camera_file="cam.yaml")
    assert info.value.path == "cam.yaml"


@pytest.mark.parametrize("value, expected", [(None, None), ("auto", "auto"), ("0.1", 0.1),
                                             (0.25, 0.25), (1, None)])
def test_threshold_text_or_number(value, expected):
    if expected is None and value is not None:
        with pytest.raises(InputError, match="must be between 0 and 1"):
            parse_threshold(value)
    else:
        assert parse_threshold(value) == expected


@pytest.mark.parametrize("value", ["x", True, [0.1], "1.5", 0.0])
def test_bad_thresholds_name_the_key(value):
    with pytest.raises(InputError) as info:
        parse_threshold(value, key="matte.threshold", path="job.yaml")
    assert info.value.message.startswith("matte.threshold: "), info.value.message
    assert info.value.path == "job.yaml" and str(info.value).startswith("job.yaml: ")


def test_output_folders(tmp_path):
    missing = tmp_path / "a" / "b"
    with pytest.raises(InputError, match="output folder does not exist"):
        check_output_folder(missing)
    assert check_output_folder(missing, create=True) == str(missing) and missing.is_dir()
    a_file = tmp_path / "f.txt"
    a_file.write_text("x")
    with pytest.raises(InputError, match="is a file, not a folder"):
        check_output_folder(a_file)
    with pytest.raises(InputError, match="unsupported output format"):
        check_output_file(tmp_path / "plate.jpg")
    with pytest.raises(InputError, match="does not exist") as info:
        check_output_file(tmp_path / "nowhere" / "plate.exr")
    assert info.value.path == str(tmp_path / "nowhere")


def test_plugin_passes_for_sizing_only():
    class Two:
        passes = 2

    class Broken:
        @property
        def passes(self):
            raise RuntimeError("boom")

    class Zero:
        passes = 0

    assert plugin_passes(Two) == 2 and plugin_passes(Two()) == 2
    assert plugin_passes(Broken()) == 1 and plugin_passes(Zero) == 1
    assert plugin_passes(type("N", (), {"passes": np.int64(3)})) == 3


def test_cli_and_job_file_refuse_a_height_in_the_same_words(tmp_path, capsys):
    from walkswap.cli import main
    from walkswap.io import write_image
    from walkswap.jobfile import load_job

    frames = tmp_path / "shot"
    frames.mkdir()
    for f in (1, 2, 3):
        write_image(str(frames / f"shot.{f:04d}.png"), np.full((8, 8, 3), 0.5, np.float32))
    assert main(["track", str(frames / "shot.####.png"), "--height-m", "5",
                 "-o", str(tmp_path / "t.json")]) == 2
    cli_message = capsys.readouterr().err.strip().removeprefix("walkswap: error: ")
    job = tmp_path / "job.yaml"
    job.write_text("input: {pattern: shot/shot.####.png}\ncamera: {height_m: 5}\n")
    with pytest.raises(InputError) as info:
        load_job(job)
    job_message = str(info.value).removeprefix(f"{job}: ")
    assert cli_message == "--height-m: 5 m is not a plausible height"
    assert job_message == "camera.height_m: 5 m is not a plausible height"


def test_the_progress_protocol_is_done_and_total(tmp_path):
    seen = []
    report = chained(lambda done, total: seen.append((done, total)), 10, 30)
    report(1, 5)
    report(5, None)
    assert seen == [(11, 30), (15, 30)]
    assert chained(None, 3) is None
    with open(os.devnull, "w") as sink:
        bar = Progress("x", 4, enabled=False, stream=sink)
        bar(3, None)
        assert (bar.count, bar.total) == (3, 4)
        bar(4, 8)
        assert (bar.count, bar.total) == (4, 8)
