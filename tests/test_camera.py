import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from walkswap.camera import (Camera, WalkLine, complete_setup, estimate_camera,
                             matte_extremes, parse_camera_dict)
from walkswap.camera_files import load_camera_file
from walkswap.errors import InputError

CAM = Camera(width=1280, height=720, focal_px=1100.0, principal=[640.0, 360.0],
             position=[0.0, 1.4, 6.0], look_at=[0.0, 0.9, 0.0])


def test_axes_and_principal():
    r = CAM.R
    assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert_allclose(np.linalg.det(r), 1.0)
    assert_allclose(CAM.project(CAM.look_at), CAM.principal, atol=1e-9)
    # world +x is image right, world up is image up (smaller v)
    p0 = CAM.project([0.0, 0.9, 0.0])
    assert CAM.project([0.5, 0.9, 0.0])[0] > p0[0]
    assert CAM.project([0.0, 1.5, 0.0])[1] < p0[1]


def test_known_projection():
    # A point 1 m right of the axis at distance d projects f/d px right of centre.
    cam = Camera(width=100, height=100, focal_px=50.0, principal=[50, 50],
                 position=[0, 1, 0], look_at=[0, 1, -10])
    assert_allclose(cam.project([1.0, 1.0, -5.0]), [60.0, 50.0])
    assert_allclose(cam.depth([1.0, 1.0, -5.0]), 5.0)


def test_behind_camera_is_not_finite():
    assert not np.all(np.isfinite(CAM.project([0.0, 1.0, 10.0])))


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-4, 4), y=st.floats(0, 2.5), z=st.floats(-4, 3))
def test_project_unproject_roundtrip(x, y, z):
    # the plane through the camera's centre is seen edge-on: every ray in it
    # meets it at the camera (NaN, below), so no point of it comes back
    assume(abs(y - CAM.position[1]) > 1e-2)
    p = np.array([x, y, z])
    uv = CAM.project(p)
    back = CAM.unproject_to_plane(uv, height=y)
    assert_allclose(back, p, atol=1e-6)


def test_unproject_to_the_cameras_own_height_is_nan():
    # hypothesis found this: a point at the camera's height projects onto the
    # horizon, and the plane through the camera does not give it back
    uv = CAM.project([0.0, CAM.position[1], 0.0])
    assert np.all(np.isfinite(uv))
    assert np.all(np.isnan(CAM.unproject_to_plane(uv, height=CAM.position[1])))


def test_scaled_camera_projects_scaled():
    small = CAM.scaled(0.25)
    p = np.array([0.7, 1.2, -0.5])
    assert_allclose(small.project(p), (CAM.project(p) + 0.5) * 0.25 - 0.5, atol=1e-9)


@pytest.mark.parametrize("bad", [
    {"focal_px": -5.0}, {"focal_px": 0}, {"width": 0},
])
def test_invalid_camera_values(bad):
    d = CAM.to_dict() | bad
    with pytest.raises(InputError):
        parse_camera_dict({"camera": d}, path="cam.yaml")


def test_camera_file_missing_field(tmp_path):
    p = tmp_path / "cam.yaml"
    p.write_text("camera:\n  width: 10\n  height: 10\n")
    with pytest.raises(InputError) as exc:
        load_camera_file(p)
    assert "cam.yaml" in str(exc.value) and "focal_px" in str(exc.value)


def test_camera_file_roundtrip(tmp_path):
    from walkswap.camera import CameraSetup, save_camera_file

    setup = CameraSetup(CAM, WalkLine([-3, 0, 0], [1, 0, 0]), 1.75, 25.0)
    save_camera_file(setup, tmp_path / "c.yaml")
    back = load_camera_file(tmp_path / "c.yaml")
    assert_allclose(back.camera.position, CAM.position)
    assert_allclose(back.walk.direction, [1, 0, 0])
    assert back.height_m == 1.75 and back.fps == 25.0


def test_invalid_yaml(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("camera: [1, 2\n")
    with pytest.raises(InputError, match="invalid YAML"):
        load_camera_file(p)


def _box_person_mattes(camera, walk, height, positions, width=0.4):
    """Mattes of a flat box 'person' standing on the walking line (ground truth)."""
    import cv2

    mattes = np.zeros((len(positions), camera.height, camera.width), dtype=np.uint8)
    for i, q in enumerate(positions):
        g = walk.point_at(q)
        lat = walk.left * 0.0 + walk.forward * width / 2
        corners = np.array([g - lat, g + lat, g + lat + [0, height, 0], g - lat + [0, height, 0]])
        uv = camera.project(corners)
        cv2.fillConvexPoly(mattes[i], np.round(uv).astype(np.int32), 1)
    return mattes.astype(bool)


@pytest.mark.parametrize("angle", [0.0, 35.0])
def test_estimate_walk_line_and_height(angle):
    a = math.radians(angle)
    walk = WalkLine([-2.0 * math.cos(a), 0, -2.0 * math.sin(a)], [math.cos(a), 0, math.sin(a)])
    positions = np.linspace(0.0, 4.0, 30)
    mattes = _box_person_mattes(CAM, walk, 1.8, positions)
    from walkswap.camera import CameraSetup

    setup, notes = complete_setup(CameraSetup(CAM), mattes, width=1280, height=720)
    assert_allclose(abs(setup.walk.direction @ walk.direction), 1.0, atol=2e-3)
    assert setup.walk.direction @ walk.direction > 0  # oriented along travel
    # origin lies on the true line
    off = setup.walk.origin - walk.origin
    assert abs(off @ walk.left) < 0.03
    assert setup.height_m == pytest.approx(1.8 * 1.01, rel=0.02)
    assert any("walking line" in n for n in notes)


def test_estimate_camera_diagonal_recovers_tilt_and_height():
    a = math.radians(35.0)
    walk = WalkLine([-2.0, 0, -1.0], [math.cos(a), 0, math.sin(a)])
    positions = np.linspace(0.0, 4.0, 40)
    mattes = _box_person_mattes(CAM, walk, 1.75, positions, width=0.05)
    foot, head, valid = matte_extremes(mattes)
    cam = estimate_camera(1280, 720, foot, head, valid, focal_px=1100.0, subject_height_m=1.75)
    assert cam.position[1] == pytest.approx(1.4, abs=0.12)
    true_tilt = math.atan2(0.5, 6.0)
    fwd = cam.look_at - cam.position
    tilt = math.atan2(-fwd[1], math.hypot(fwd[0], fwd[2]))
    assert tilt == pytest.approx(true_tilt, abs=math.radians(1.5))


def test_no_person_cannot_estimate():
    mattes = np.zeros((5, 72, 128), dtype=bool)
    with pytest.raises(InputError, match="walking line"):
        from walkswap.camera import CameraSetup

        complete_setup(CameraSetup(CAM.scaled(0.1)), mattes, width=128, height=72)


def _diagonal_walk_mattes(height_m=1.75):
    a = math.radians(35.0)
    walk = WalkLine([-2.0, 0, -1.0], [math.cos(a), 0, math.sin(a)])
    return _box_person_mattes(CAM, walk, height_m, np.linspace(0.0, 4.0, 40), width=0.05)


def test_estimate_reports_uncertainty_and_goes_into_the_setup():
    setup, notes = complete_setup(None, _diagonal_walk_mattes(), width=1280, height=720,
                                  height_m=1.75)
    est = setup.extra["camera_estimate"]
    assert setup.estimated
    for key in ("focal_px", "focal_std_px", "pitch_deg", "pitch_std_deg", "camera_height_m",
                "camera_height_std_m", "height_ratio", "reliable", "reasons"):
        assert key in est
    assert est["camera_height_std_m"] > 0 and est["pitch_std_deg"] > 0
    # the box walks a receding line: the camera height is found (true 1.4 m)
    assert est["camera_height_m"] == pytest.approx(1.4, abs=max(0.1, 3 * est["camera_height_std_m"]))
    assert any("camera estimated from the walker" in n and "±" in n for n in notes)


def test_given_focal_length_wins_and_camera_file_is_not_estimated():
    mattes = _diagonal_walk_mattes()
    setup, _ = complete_setup(None, mattes, width=1280, height=720, focal_px=1234.0)
    assert setup.camera.focal_px == 1234.0
    assert setup.extra["camera_estimate"]["focal_source"] == "given"
    from walkswap.camera import CameraSetup

    setup, notes = complete_setup(CameraSetup(CAM), mattes, width=1280, height=720)
    assert setup.camera is CAM and not setup.estimated
    assert "camera_estimate" not in setup.extra
    assert not any("camera estimated" in n for n in notes)


def test_few_frames_fall_back_and_say_unreliable():
    mattes = _diagonal_walk_mattes()[:5]
    setup, notes = complete_setup(None, mattes, width=1280, height=720)
    est = setup.extra["camera_estimate"]
    assert not est["reliable"] and est["method"] == "simple"
    assert any("unreliable" in n for n in notes)


def test_camera_height_given_gives_walker_height():
    setup, notes = complete_setup(None, _diagonal_walk_mattes(1.80), width=1280, height=720,
                                  focal_px=1100.0, camera_height_m=1.4)
    assert setup.extra["camera_estimate"]["subject_height_source"] == "from camera height"
    assert setup.height_m == pytest.approx(1.80, rel=0.05)
