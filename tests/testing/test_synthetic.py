"""Synthetic walker shots: the ground truth must agree with the rendered pixels."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.camera_files import load_camera_file
from walkswap.errors import InputError, RenderError
from walkswap.io.images import read_image, read_rgb
from walkswap.testing import SyntheticShot, synthetic_walker
from walkswap.testing import motion as M

H = 1.75
MOCAP = (Path(__file__).resolve().parents[2] / ".." / "shared" / "realdata" / "mocap"
         / "cmu_02_01_walk.bvh")
SAMPLES = Path(__file__).resolve().parents[2] / "samples"
BODY_JOINTS = ("pelvis", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r",
               "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r",
               "neck", "head")
SMALL = {"width": 320, "height": 180, "noise": 0.0}


@pytest.fixture(scope="module")
def plain():
    """Side-on walk, no occluder, no noise: 24 frames at 320x180."""
    with synthetic_walker(n_frames=24, **SMALL) as shot:
        yield shot


@pytest.fixture(scope="module")
def pillar():
    """The same walk behind a pillar."""
    with synthetic_walker(n_frames=24, occluder=True, **SMALL) as shot:
        yield shot


@pytest.fixture(scope="module")
def diagonal():
    with synthetic_walker(n_frames=16, direction_deg=35.0, **SMALL) as shot:
        yield shot


def pixel(uv):
    return int(round(uv[1])), int(round(uv[0]))


# -- geometry of the truth against the pixels --------------------------------

@pytest.mark.parametrize("name", ["plain", "diagonal"])
def test_projected_joints_land_on_the_walker(name, request):
    shot = request.getfixturevalue(name)
    uv = shot.joints2d
    for i, f in enumerate(shot.frame_numbers):
        matte = shot.true_matte(f)
        for joint in BODY_JOINTS:
            r, c = pixel(uv[joint][i])
            assert matte[r, c], f"frame {f}: {joint} at ({c}, {r}) is off the matte"


@pytest.mark.parametrize("name", ["plain", "diagonal"])
def test_head_top_and_feet_bound_the_matte(name, request):
    shot = request.getfixturevalue(name)
    cam = shot.camera
    for i, f in enumerate(shot.frame_numbers):
        matte = shot.true_matte(f)
        rows = np.nonzero(matte.any(axis=1))[0]
        top = cam.project(shot.joints3d["head"][i] + [0.0, 0.065 * H, 0.0])
        assert abs(rows[0] - top[1]) <= 1.0
        # the lowest pixel is a shoe sole on the floor: not above the stance
        # foot's ground point, nor much below the nearer foot's
        ground = {s: cam.project(shot.joints3d[f"ankle_{s}"][i] * [1.0, 0.0, 1.0])[1]
                  for s in "lr"}
        stance = ground["l" if shot.stance[i] == "left" else "r"]
        assert stance - 1.0 <= rows[-1] <= max(ground.values()) + 2.0
        if name == "plain":
            assert abs(rows[-1] - stance) <= 2.0


def test_matte_is_where_the_noise_free_frame_differs_from_the_plate(pillar):
    plate = pillar.plate
    total = 0
    for f in pillar.frame_numbers[::2]:
        differs = np.any(pillar.render_frame(f) != plate, axis=2)
        matte = pillar.true_matte(f)
        assert not np.any(differs & ~matte), f"frame {f}: pixels changed outside the matte"
        # inside, the walker's colour may equal the room's by chance in a few pixels
        assert (matte & ~differs).sum() <= 0.002 * matte.sum() + 1
        total += matte.sum()
    assert total > 2000


def test_fast_render_equals_one_full_render(pillar):
    renderer = pillar._renderer
    seen = 0
    for i in (0, 11, 23):
        colour, coverage = renderer.render(pillar._poses[i])
        ref_colour, ref_coverage = renderer.render_reference(pillar._poses[i])
        # the window moves the principal point, so depth ties where the
        # walker's own parts meet (hair and head, sleeve and arm) may resolve
        # the other way in a few pixels; nothing else may differ
        diff = np.abs(colour - ref_colour).max(axis=2) > 0
        assert not np.any(diff & (coverage == 0))
        assert np.count_nonzero(diff) <= 0.003 * np.count_nonzero(coverage) + 2
        assert np.count_nonzero(coverage != ref_coverage) <= 2
        seen += coverage.sum()
    assert seen > 300


def test_occluder_hides_the_walker(plain, pillar):
    occ = pillar.occluder_mask
    assert occ is not None and occ.shape == (180, 320) and occ.any()
    assert plain.occluder_mask is None
    inner = cv2.erode(occ.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    hidden_frames = 0
    for f in pillar.frame_numbers:
        assert not np.any(pillar.true_matte(f) & inner), f"frame {f}: walker seen through"
        # the same walk without the pillar shows the walker there
        if (plain.true_matte(f) & inner).sum() > 50:
            hidden_frames += 1
            assert pillar.true_matte(f).sum() < plain.true_matte(f).sum() - 50
    assert hidden_frames >= 3
    # and the pillar changes nothing of the truth
    assert_array_equal(pillar.params, plain.params)


def test_occluder_mask_is_the_projected_box():
    # antialias=1: a pixel is the box's where its centre is; the corners are
    # projected with walkswap.camera, so this pins the OpenCV -> OpenGL
    # conversion (axes and the half-pixel offset)
    box = {"center": [0.9, 2.2], "width_m": 0.5, "depth_m": 0.3, "height_m": 1.1}
    with synthetic_walker(n_frames=1, antialias=1, occluder=box, **SMALL) as shot:
        mask = shot.occluder_mask
        cam = shot.camera
    xs, ys, zs = (0.65, 1.15), (0.0, 1.1), (2.05, 2.35)
    corners = np.array([(x, y, z) for x in xs for y in ys for z in zs])
    hull = cv2.convexHull(cam.project(corners).astype(np.float32))
    dist = np.array([[cv2.pointPolygonTest(hull, (float(c), float(r)), True)
                      for c in range(cam.width)] for r in range(cam.height)])
    expected = dist > 0
    assert expected.sum() > 500
    wrong = expected != mask
    assert np.all(np.abs(dist[wrong]) < 0.02), f"{wrong.sum()} pixels off the projected box"


def test_walk_stays_in_frame_at_a_natural_size():
    for direction in (0.0, 35.0):
        with synthetic_walker(n_frames=100, direction_deg=direction, **SMALL) as shot:
            uv = shot.joints2d
            cam = shot.camera
            for joint in M.JOINT_NAMES:
                assert np.all((uv[joint] >= 0) & (uv[joint] < [cam.width, cam.height]))
            top = cam.project(shot.joints3d["head"] + [0, 0.065 * H, 0])[:, 1]
            feet = np.maximum(uv["toe_l"][:, 1], uv["toe_r"][:, 1])
            tall = (feet - top) / cam.height
            # side-on about half the frame height; the diagonal walk recedes
            assert (0.40 if direction == 0 else 0.33) <= tall.min() and tall.max() <= 0.62
            span = np.ptp(uv["pelvis"][:, 0]) / cam.width
            assert span > (0.5 if direction == 0 else 0.4)
            assert np.all(np.diff(shot.params[:, 0]) > 0.02)  # never stands still
            if direction:
                # the diagonal walk recedes: the walker gets smaller
                assert tall[-1] < 0.85 * tall[0]


# -- motion truth ------------------------------------------------------------------

def check_planted_feet(shot):
    j = shot.joints3d
    index = {f: i for i, f in enumerate(shot.frame_numbers)}
    for fh in shot.footholds:
        i0, i1 = index[fh["frame_on"]], index[fh["frame_off"]] + 1
        assert set(shot.stance[i0:i1]) == {fh["foot"]}
        ankle = j["ankle_l" if fh["foot"] == "left" else "ankle_r"][i0:i1]
        assert np.abs(ankle[:, [0, 2]] - ankle[0, [0, 2]]).max() < 0.01
        assert_allclose(ankle[:, 1], 0.039 * H, atol=1e-9)
        assert_allclose(fh["position"], ankle.mean(axis=0) * [1, 0, 1], atol=1e-9)
    for a, b in zip(shot.footholds, shot.footholds[1:]):
        assert a["foot"] != b["foot"] and b["frame_on"] == a["frame_off"] + 1
        step = np.subtract(b["position"], a["position"]) @ shot.setup.walk.forward
        assert step > 0.2


def test_truth_follows_the_body_model(diagonal):
    shot = diagonal
    assert shot.params.shape == (16, 9) and shot.params.dtype == np.float64
    assert shot.frame_numbers == tuple(range(1001, 1017))
    assert shot.setup.estimated is False and shot.setup.height_m == H
    assert set(shot.joints3d) == set(M.JOINT_NAMES)
    again = M.forward_kinematics(shot.params, height_m=H, walk=shot.setup.walk)
    for k, v in again.items():
        assert_allclose(shot.joints3d[k], v)
    # the walk line is horizontal at 35 deg to the image plane
    fwd = shot.setup.walk.forward
    right = shot.camera.R[0]
    assert_allclose(np.degrees(np.arccos(fwd @ right)), 35.0, atol=1e-9)
    check_planted_feet(shot)


def test_stance_foot_does_not_slide(plain):
    check_planted_feet(plain)
    assert len(plain.footholds) >= 2


@pytest.mark.realdata
def test_mocap_shot():
    if not MOCAP.is_file():
        pytest.skip("real material not available: ../shared/realdata/mocap/"
                    "cmu_02_01_walk.bvh is absent")
    with synthetic_walker(n_frames=40, motion="mocap", width=160, height=90,
                          noise=0.0) as shot:
        assert shot.motion == "mocap"
        check_planted_feet(shot)
        assert 30 <= np.ptp(shot.params[:, 5]) <= 50
        f = shot.frame_numbers[20]
        uv = shot.joints2d
        matte = shot.true_matte(f)
        assert all(matte[pixel(uv[j][20])] for j in ("pelvis", "neck", "head", "knee_l"))


def test_missing_mocap_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="mocap take not found"):
        synthetic_walker(n_frames=3, motion="mocap", bvh_path=tmp_path / "none.bvh", **SMALL)


# -- noise and seeds ---------------------------------------------------------------

def test_seeded_noise_is_deterministic_and_only_noise_differs():
    kw = {"n_frames": 3, "width": 160, "height": 90, "noise": 0.01}
    with synthetic_walker(seed=1, **kw) as a, synthetic_walker(seed=1, **kw) as b, \
            synthetic_walker(seed=2, **kw) as c, \
            synthetic_walker(seed=1, **{**kw, "noise": 0.0}) as clean:
        fa = a.render_frame(1002)
        assert fa.dtype == np.float32 and fa.shape == (90, 160, 3)
        a.render_frame(1003)
        assert_array_equal(a.render_frame(1002), fa)  # order does not matter
        assert_array_equal(b.render_frame(1002), fa)
        fc = c.render_frame(1002)
        assert not np.array_equal(fa, fc)
        assert_array_equal(a.plate, c.plate)
        assert_array_equal(a.true_matte(1002), c.true_matte(1002))
        assert_array_equal(a.params, c.params)
        ref = clean.render_frame(1002)
        bright = ref > 0.05  # away from the clip at zero
        noise = (fa - ref)[bright]
        assert abs(noise.mean()) < 0.001
        assert_allclose(noise.std(), 0.01, rtol=0.05)
        assert_allclose((fa - fc)[bright].std(), 0.01 * np.sqrt(2), rtol=0.05)
        # frames differ from one another in noise too
        assert not np.array_equal(a.render_frame(1001) - clean.render_frame(1001),
                                  fa - ref)


def test_flicker_scales_whole_frames():
    kw = {"n_frames": 4, "width": 160, "height": 90, "noise": 0.0}
    with synthetic_walker(flicker=0.05, **kw) as shot, synthetic_walker(**kw) as ref:
        gains = []
        for f in shot.frame_numbers:
            img, base = shot.render_frame(f), ref.render_frame(f)
            ratio = img[base > 0.05] / base[base > 0.05]
            assert np.ptp(ratio) < 1e-4
            gains.append(ratio.mean())
        assert 0.0 < np.std(gains) < 0.2


# -- clothing, camera, files ---------------------------------------------------------

def chest_and_legs(shot, i):
    """Median colour of the walker's pixels at chest and at thigh height in frame i."""
    f = shot.frame_numbers[i]
    img, matte = shot.render_frame(f), shot.true_matte(f)
    out = []
    for point in (shot.joints3d["neck"][i] - [0.0, 0.12 * H, 0.0],
                  shot.joints3d["pelvis"][i] - [0.0, 0.10 * H, 0.0]):
        r = pixel(shot.camera.project(point))[0]
        band = matte[r - 1:r + 2]
        out.append(np.median(img[r - 1:r + 2][band], axis=0))
    return out


def test_clothing_colours(plain):
    shirt, trousers = chest_and_legs(plain, 5)
    assert shirt[0] > 1.8 * shirt[1]  # red shirt
    assert trousers[2] > 2 * trousers[0]  # blue trousers
    with synthetic_walker(n_frames=6, clothing={"shirt": (0.05, 0.5, 0.05),
                                                "trousers": (0.4, 0.4, 0.4)}, **SMALL) as other:
        shirt, trousers = chest_and_legs(other, 5)
        assert shirt[1] > 1.8 * shirt[0]
        assert np.ptp(trousers) < 0.15 * trousers.mean()  # grey (the key light is warm)
    with pytest.raises(ValueError, match="clothing: unknown part"):
        synthetic_walker(clothing={"hat": (1, 0, 0)})
    with pytest.raises(ValueError, match=r"clothing\['shirt'\]"):
        synthetic_walker(clothing={"shirt": (2, 0, 0)})


def test_given_camera_setup_and_walk_line_are_used():
    setup = load_camera_file(SAMPLES / "camera.yaml")
    assert setup.camera.width == 1280 and setup.walk is not None
    with synthetic_walker(n_frames=5, camera=setup, **SMALL) as shot:
        assert shot.camera.width == 320
        assert_allclose(shot.camera.focal_px, 275.0)
        assert_allclose(shot.setup.walk.origin, setup.walk.origin)
        assert_allclose(shot.joints3d["pelvis"][0, [0, 2]], [-3.0, 0.0], atol=1e-12)
    with pytest.raises(ValueError, match="aspect"):
        synthetic_walker(camera=setup.camera, width=320, height=320)


def test_argument_checks(plain):
    for kw, match in (({"direction_deg": 95}, "direction_deg"), ({"n_frames": 0}, "n_frames"),
                      ({"motion": "ballet"}, "motion"), ({"noise": -1}, "noise"),
                      ({"cadence_spm": 400}, "cadence_spm"), ({"antialias": 9}, "antialias"),
                      ({"camera": "cam.yaml"}, "camera"), ({"occluder": "yes"}, "occluder")):
        with pytest.raises(ValueError, match=match):
            synthetic_walker(**kw)
    with pytest.raises(InputError, match="frame 999 is not in the shot"):
        plain.true_matte(999)


def test_closed_shot_keeps_its_truth():
    shot = synthetic_walker(n_frames=2, width=64, height=36)
    shot.close()
    assert shot.params.shape == (2, 9) and shot.plate.shape == (36, 64, 3)
    with pytest.raises(RenderError, match="closed"):
        shot.render_frame(1001)


def test_write_round_trip(tmp_path):
    with synthetic_walker(n_frames=3, width=160, height=90, occluder=True, seed=4) as shot:
        paths = shot.write(tmp_path / "shot")
        for f in shot.frame_numbers:
            img = read_rgb(paths["frames"].replace("####", str(f)))
            assert_allclose(img, np.clip(shot.render_frame(f), 0, 1), atol=0.006)
            matte, _ = read_image(paths["mattes"].replace("####", str(f)))
            assert_array_equal(matte[..., 0] > 0.5, shot.true_matte(f))
        assert_allclose(read_rgb(paths["background"]), shot.plate, atol=0.006)
        occ, _ = read_image(paths["occluder"])
        assert_array_equal(occ[..., 0] > 0.5, shot.occluder_mask)
        setup = load_camera_file(paths["camera"])
        assert setup.camera.to_dict() == shot.camera.to_dict()
        assert setup.walk.to_dict() == shot.setup.walk.to_dict()
        assert setup.height_m == H and setup.fps == 25.0
        truth = json.loads(Path(paths["motion"]).read_text())
        assert truth["schema"] == "walkswap.synthetic_truth" and truth["version"] == 1
        assert truth["frame_numbers"] == [1001, 1002, 1003]
        assert truth["param_names"] == list(M.PARAM_NAMES)
        assert_allclose(truth["params"], shot.params, atol=1e-6)
        assert_allclose(truth["joints3d"]["ankle_r"], shot.joints3d["ankle_r"], atol=1e-6)
        assert truth["stance"] == list(shot.stance)
        assert truth["footholds"] == shot.footholds
        exr = shot.write(tmp_path / "exr", fmt="exr")
        assert exr["frames"].endswith("shot.####.exr")
        assert_allclose(read_rgb(exr["background"]), shot.plate, rtol=2e-3, atol=1e-4)
    assert sorted(p.name for p in (tmp_path / "shot" / "frames").iterdir()) == [
        "shot.1001.png", "shot.1002.png", "shot.1003.png"]
    with pytest.raises(ValueError, match="fmt"):
        shot.write(tmp_path / "x", fmt="jpg")


def test_shot_is_a_frozen_dataclass(plain):
    assert isinstance(plain, SyntheticShot)
    with pytest.raises(AttributeError):
        plain.params = None
    frames = list(plain.frames())
    assert [f for f, _ in frames] == list(plain.frame_numbers)
    assert_array_equal(frames[3][1], plain.render_frame(plain.frame_numbers[3]))


@pytest.mark.slow
def test_sample_shot_script(tmp_path, capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_sample_shot",
                                                  SAMPLES / "make_sample_shot.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["-o", str(tmp_path / "demo"), "--frames", "2"]) == 0
    assert "wrote 2 frames" in capsys.readouterr().out
    frame = read_rgb(tmp_path / "demo" / "frames" / "shot.1001.png")
    assert frame.shape == (720, 1280, 3)
    occ, _ = read_image(tmp_path / "demo" / "truth" / "occluder.png")
    assert occ.any()
    setup = load_camera_file(tmp_path / "demo" / "camera.yaml")
    assert setup.walk.to_dict() == load_camera_file(SAMPLES / "camera.yaml").walk.to_dict()
    assert script.main(["-o", str(tmp_path / "x"), "--camera", str(tmp_path / "no.yaml")]) == 2
