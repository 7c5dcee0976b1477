import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.body import (PART_NAMES, BodyModel, SilhouetteRasterizer, forward_kinematics,
                           joint_index)
from walkswap.body import raster as raster_mod
from walkswap.body.raster import row_spans, span_counts
from walkswap.camera import Camera, WalkLine

BODY = BodyModel(1.75)
PLATE = Camera(1280, 720, 1100.0, [640.0, 360.0], [0.0, 1.4, 6.0], [0.0, 0.9, 0.0])
SIDE = WalkLine([-3.0, 0.0, 0.0], [1.0, 0.0, 0.0])
DIAG = WalkLine([-2.0, 0.0, -1.5], [1.0, 0.0, 0.6])

POSES = np.array([
    [3.0, 0, 0, 0, 0, 0, 0, 0, 0],
    [3.0, 20, -20, 30, 10, 25, -15, 5, 40],
    [2.6, -25, 30, 60, 5, -20, 30, 50, 10],
    [3.4, 10, -35, 0, 80, 40, -5, 70, 0],
])


# -- an independent reference: one ray per pixel centre against each primitive ------
def _ray_segment_distance(origin, d, a, b):
    # distance between the line origin + t d and the segment a..b
    def perp(x):
        return x - np.sum(x * d, axis=-1, keepdims=True) * d
    ap = perp(a - origin)
    e = perp(np.broadcast_to(b - a, d.shape))
    ee = np.sum(e * e, axis=-1)
    s = np.clip(-np.sum(ap * e, axis=-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    return np.linalg.norm(ap + s[..., None] * e, axis=-1)


def _ray_hits_tapered_capsule(origin, d, a, b, ra, rb, samples=161):
    """Does the line origin + t d meet the convex hull of the spheres (a, ra), (b, rb)?

    The hull is the union of the spheres centred on the segment with the
    radius varying linearly along it; sampled finely along the segment."""
    hit = np.zeros(d.shape[:-1], bool)
    for s in np.linspace(0.0, 1.0, samples):
        c = a + s * (b - a)
        hit |= _ray_segment_distance(origin, d, c, c) <= ra + s * (rb - ra)
    return hit


def _reference_mask(camera, body, walk, q, *, margin=12):
    """Per-pixel ray test, evaluated inside the joints' bounding box (+ margin)."""
    pose = forward_kinematics(body, walk, q)
    jt = pose.joints[0]
    uv = camera.project(jt)
    # the toe reaches past the joints' box
    pad = margin + camera.focal_px * (body.head_radius + body.toe_reach) / camera.depth(jt).min()
    c0, r0 = (int(v) for v in np.maximum(np.floor(uv.min(axis=0) - pad), 0))
    c1 = int(min(np.ceil(uv[:, 0].max() + pad), camera.width))
    r1 = int(min(np.ceil(uv[:, 1].max() + pad), camera.height))
    v, u = np.mgrid[r0:r1, c0:c1]
    d = camera.ray(np.stack([u, v], axis=-1).astype(float))
    o = camera.position
    inside = np.zeros(d.shape[:2], bool)
    caps = [("neck", "head", body.neck_radius),
            ("shoulder_l", "elbow_l", body.upper_arm_radius),
            ("elbow_l", "hand_l", body.forearm_radius),
            ("shoulder_r", "elbow_r", body.upper_arm_radius),
            ("elbow_r", "hand_r", body.forearm_radius)]
    # the legs taper: (proximal, distal) radii, documented in docs/body-model.md
    legs = [(hip, knee, body.thigh_radius * 1.2, body.thigh_radius * 0.8)
            for hip, knee in (("hip_l", "knee_l"), ("hip_r", "knee_r"))]
    legs += [(knee, ankle, body.shank_radius * 1.1, body.shank_radius * 0.8)
             for knee, ankle in (("knee_l", "ankle_l"), ("knee_r", "ankle_r"))]
    def point(name):
        if name.startswith("hand_"):  # the hand's centre, on past the wrist
            e, w = jt[joint_index("elbow" + name[4:])], jt[joint_index("wrist" + name[4:])]
            return w + (w - e) * body.hand_reach / body.forearm_length
        return jt[joint_index(name)]

    for a, b, r in caps:
        inside |= _ray_segment_distance(o, d, point(a), point(b)) <= r
    for a, b, ra, rb in legs:
        inside |= _ray_hits_tapered_capsule(o, d, point(a), point(b), ra, rb)
    # flat feet: the axis from behind the ankle to the toe, below the ankle
    for ankle in ("ankle_l", "ankle_r"):
        a = jt[joint_index(ankle)] - [0.0, body.foot_drop, 0.0]
        heel, toe = a - body.heel_back * walk.forward, a + body.toe_reach * walk.forward
        inside |= _ray_segment_distance(o, d, heel, toe) <= body.foot_radius
    c = jt[joint_index("head")]
    inside |= _ray_segment_distance(o, d, c, c) <= body.head_radius
    # torso: ray against an upright elliptic cylinder with flat caps
    p = jt[joint_index("pelvis")]
    lat, fwd = walk.left, walk.forward
    a_, b_ = body.torso_half_width, body.torso_half_depth
    # a leaning trunk is the sheared cylinder: its axis moves forward by
    # torso_shear over the torso's height, linear in the ray's parameter too
    y0 = pose.pelvis_height[0]
    k = body.torso_shear / body.torso_length
    ol, of = (o - p) @ lat / a_, ((o - p) @ fwd - k * (o[1] - y0)) / b_
    dl, df = d @ lat / a_, (d @ fwd - k * d[..., 1]) / b_
    qa = dl * dl + df * df
    qb = 2 * (ol * dl + of * df)
    qc = ol * ol + of * of - 1.0
    disc = qb * qb - 4 * qa * qc
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, 0.0))
    t1, t2 = (-qb - sq) / (2 * qa), (-qb + sq) / (2 * qa)
    y0, y1 = pose.pelvis_height[0], pose.pelvis_height[0] + body.torso_length
    dy = d[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (y0 - o[1]) / dy, (y1 - o[1]) / dy
    lo = np.where(dy != 0, np.minimum(ta, tb), -np.inf)
    hi = np.where(dy != 0, np.maximum(ta, tb), np.inf)
    inside |= ok & (np.maximum(t1, lo) <= np.minimum(t2, hi)) & (np.minimum(t2, hi) > 0)
    # the crop must hold the whole silhouette
    assert not (inside[0].any() or inside[-1].any() or inside[:, 0].any()
                or inside[:, -1].any())
    full = np.zeros((camera.height, camera.width), bool)
    full[r0:r1, c0:c1] = inside
    return full


def _iou(a, b):
    a, b = a.astype(bool), b.astype(bool)
    return np.count_nonzero(a & b) / np.count_nonzero(a | b)


@pytest.mark.parametrize("walk", [SIDE, DIAG], ids=["side", "diagonal"])
def test_render_matches_per_pixel_ray_test(walk):
    ras = SilhouetteRasterizer(PLATE, BODY, walk, scale=1.0)
    for q in POSES:
        ref = _reference_mask(ras.camera, BODY, walk, q)
        got = ras.render(q)
        assert got.dtype == np.uint8 and set(np.unique(got)) <= {0, 1}
        assert _iou(got, ref) >= 0.985, (q, _iou(got, ref))
        # and no systematic growth or shrinkage
        assert abs(int(got.sum()) - int(ref.sum())) <= 0.015 * ref.sum()


@pytest.mark.parametrize("walk", [SIDE, DIAG], ids=["side", "diagonal"])
def test_leaning_body_of_other_proportions_matches_per_pixel_ray_test(walk):
    body = BodyModel(1.75, lean_deg=-8.0, proportions=(("leg", 0.96), ("torso", 1.07),
                                                      ("arm", 1.05), ("shoulder_width", 0.9)))
    ras = SilhouetteRasterizer(PLATE, body, walk, scale=1.0)
    for q in POSES[[0, 2]]:
        ref = _reference_mask(ras.camera, body, walk, q)
        got = ras.render(q)
        assert _iou(got, ref) >= 0.985, (q, _iou(got, ref))
        assert abs(int(got.sum()) - int(ref.sum())) <= 0.015 * ref.sum()
    # and the lean moves the shoulders: the upright body's render differs
    upright = SilhouetteRasterizer(PLATE, body.with_lean(0.0), walk, scale=1.0)
    assert _iou(upright.render(POSES[0]), ras.render(POSES[0])) < 0.97


@pytest.mark.parametrize("scale", [0.5, 0.25])
def test_render_at_processing_scale_matches_ray_test_there(scale):
    # limbs are 4-8 px wide at 320x180: pixel quantisation alone costs a few %
    ras = SilhouetteRasterizer(PLATE, BODY, DIAG, scale=scale)
    for q in POSES:
        ref = _reference_mask(ras.camera, BODY, DIAG, q)
        assert _iou(ras.render(q), ref) >= 0.96


def test_standing_silhouette_has_the_expected_pixel_height():
    # level camera at 0.5 H looking along -z at a walker 8 m away
    cam = Camera(1280, 720, 1000.0, [639.5, 359.5], [0.0, 0.875, 8.0], [0.0, 0.875, 0.0])
    walk = WalkLine([-2.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    for scale in (0.25, 0.5):
        ras = SilhouetteRasterizer(cam, BODY, walk, scale=scale)
        rows = np.nonzero(ras.render(np.r_[2.0, np.zeros(8)]).any(axis=1))[0]
        height_px = rows[-1] - rows[0] + 1
        # the model spans from the shank caps (0.004 H) to the head top (H)
        expected = cam.focal_px * scale * 0.996 * BODY.height_m / 8.0
        assert abs(height_px - expected) <= 0.03 * expected


def test_silhouette_of_a_frontal_symmetric_pose_is_mirror_symmetric():
    # walking straight at the camera, the optical axis on the walking line
    cam = Camera(320, 240, 300.0, [159.5, 119.5], [0.0, 1.2, 8.0], [0.0, 0.9, 0.0])
    walk = WalkLine([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    ras = SilhouetteRasterizer(cam, BODY, walk, scale=1.0)
    q = np.array([1.0, 15, 15, 30, 30, 10, 10, 20, 20])
    m = ras.render(q).astype(bool)
    assert m.sum() > 500
    assert _iou(m, m[:, ::-1]) >= 0.99
    # an asymmetric pose is not
    q2 = q.copy()
    q2[[1, 3]] = [80, 90]
    m2 = ras.render(q2).astype(bool)
    assert _iou(m2, m2[:, ::-1]) < 0.95


def test_score_counts_equal_numpy_recomputation():
    rng = np.random.default_rng(3)
    ras = SilhouetteRasterizer(PLATE, BODY, DIAG, scale=0.25)
    k = 40
    params = np.tile(POSES[1], (k, 1))
    params[:, 0] += rng.uniform(-1.5, 1.5, k)
    params[:, 1:] += rng.normal(0, 15, (k, 8))
    params[:, [3, 4, 7, 8]] = np.abs(params[:, [3, 4, 7, 8]])
    for density in (0.1, 0.5):
        matte = rng.random(ras.shape) < density
        ras.evaluations = 0
        counts = ras.score(params, matte)
        assert counts.shape == (k, 3) and ras.evaluations == k
        for i in range(k):
            m = ras.render(params[i]).astype(bool)
            assert counts[i, 0] == np.count_nonzero(m & matte)
            assert counts[i, 1] == np.count_nonzero(matte)
            assert counts[i, 2] == np.count_nonzero(m)


def _random_candidates(rng, k):
    """Poses from well inside the picture to past its borders and behind the camera."""
    params = np.tile(POSES[1], (k, 1))
    params[:, 0] = rng.uniform(-4.0, 9.5, k)
    params[:, 1:] += rng.normal(0, 30, (k, 8))
    return params


# ("head", "leg_l"): rows without any outline between the two
@pytest.mark.parametrize("parts", [None, ("torso", "head"), ("arm_l", "leg_r"), ("head", "leg_l")])
def test_compiled_and_numpy_counts_are_equal(monkeypatch, parts):
    if raster_mod._load_jit() is None:
        pytest.skip("numba is not available: only the numpy path runs here")
    rng = np.random.default_rng(11)
    for walk, scale in ((DIAG, 0.25), (SIDE, 0.5)):
        ras = SilhouetteRasterizer(PLATE, BODY, walk, scale=scale)
        params = _random_candidates(rng, 300)
        mattes = rng.random((4,) + ras.shape) < 0.4
        which = rng.integers(0, 4, len(params))
        compiled = ras.score_frames(params, which, mattes, parts=parts)
        with monkeypatch.context() as m:
            m.setattr(raster_mod, "_load_jit", lambda: None)
            numpy_path = ras.score_frames(params, which, mattes, parts=parts)
        assert np.array_equal(compiled, numpy_path)
        # the sample reaches past the borders and draws nothing for some
        assert (compiled[:, 2] == 0).any() and (compiled[:, 2] > 500).any()


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_counts_do_not_depend_on_the_scoring_threads(monkeypatch, threads):
    # the compiled loop split over threads: each part writes its own rows
    if raster_mod._load_jit() is None:
        pytest.skip("numba is not available: only the numpy path runs here")
    rng = np.random.default_rng(12)
    ras = SilhouetteRasterizer(PLATE, BODY, DIAG, scale=0.25)
    params = _random_candidates(rng, 1000)
    mattes = rng.random((5,) + ras.shape) < 0.4
    which = rng.integers(0, 5, len(params))
    monkeypatch.setattr(raster_mod, "SCORE_THREADS", 1)
    one = ras.score_frames(params, which, mattes)
    monkeypatch.setattr(raster_mod, "SCORE_THREADS", threads)
    started = []
    real = raster_mod.threading.Thread

    def thread(*a, **k):
        started.append(real(*a, **k))
        return started[-1]

    monkeypatch.setattr(raster_mod.threading, "Thread", thread)
    assert np.array_equal(ras.score_frames(params, which, mattes), one)
    assert len(started) == threads - 1         # the calling thread scores a part too
    assert not any(t.is_alive() for t in started)   # joined: none outlives the call


def test_compiled_outlines_are_numpys(monkeypatch):
    # every outline (limbs, head, torso) from the compiled loops: numpy's to rounding (its
    # trigonometry is the C library's), the same behind-the-camera flags
    if raster_mod._load_jit() is None:
        pytest.skip("numba is not available: only the numpy path runs here")
    rng = np.random.default_rng(5)
    behind = 0
    for walk, scale, body in ((DIAG, 0.25, BodyModel(1.62, girth=1.3)),
                              (SIDE, 1.0, BodyModel(1.9, lean_deg=-8.0, girth=0.9))):
        ras = SilhouetteRasterizer(PLATE, body, walk, scale=scale)
        params = _random_candidates(rng, 400)
        params[:100, 0] = rng.uniform(12.0, 20.0, 100)   # past the camera on the diagonal
        compiled, ok_c, names = ras.polygons(params)
        with monkeypatch.context() as m:
            m.setattr(raster_mod, "_load_jit", lambda: None)
            numpy_path, ok_n, _ = ras.polygons(params)
        assert np.array_equal(ok_c, ok_n)
        behind += len(params) - ok_c.sum()
        assert len(names) >= 12 and {"head", "torso"} <= set(names)
        assert_allclose(compiled[ok_c], numpy_path[ok_n], rtol=0, atol=1e-9)
    assert behind > 0                # the sample has poses behind the camera too


def test_row_spans_take_the_pixels_whose_centres_are_inside():
    # a rectangle from (0.5, 0.5) to (3.5, 2.5): centres x in 1..3, y in 1..2
    rect = np.array([[0.5, 0.5], [3.5, 0.5], [3.5, 2.5], [0.5, 2.5]])
    c0, c1 = row_spans(rect, 4, 6)
    assert c0.tolist()[1:3] == [1, 1] and c1.tolist()[1:3] == [3, 3]
    assert (c1[[0, 3]] < c0[[0, 3]]).all()
    # a centre on the left or top edge is in, on the right or bottom edge out
    square = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]])
    img = SilhouetteRasterizer._paint(square[None], (5, 5))
    expected = np.zeros((5, 5), np.uint8)
    expected[1:3, 1:3] = 1
    assert np.array_equal(img, expected)
    # clipped at the image: columns past the border are not counted
    c0, c1 = row_spans(rect - [2.0, 0.0], 4, 6)
    assert c0[1] == 0 and c1[1] == 1
    # a triangle: row y covers x in [y, 4) for y = 0..3
    tri = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    c0, c1 = row_spans(tri, 4, 8)
    assert c0.tolist() == [0, 1, 2, 3] and c1.tolist() == [3, 3, 3, 3]


def test_span_counts_count_the_union_once():
    # three spans on one row: 2..5, 4..8 overlap, 10..10 apart; one empty
    c0 = np.array([[[2], [4], [10], [7]]])
    c1 = np.array([[[5], [8], [10], [6]]])
    row = np.zeros((1, 1, 12), np.uint8)
    row[0, 0, [0, 3, 8, 9, 10]] = 1
    area, overlap = span_counts(c0, c1, 12, row)
    assert area.tolist() == [8] and overlap.tolist() == [3]


def test_score_with_parts_draws_only_those_parts():
    ras = SilhouetteRasterizer(PLATE, BODY, SIDE, scale=0.25)
    q = POSES[1]
    parts = ras.render_parts(q)
    assert set(parts) == set(PART_NAMES)
    full = ras.render(q).astype(bool)
    union = np.zeros_like(full)
    for m in parts.values():
        union |= m
    assert np.array_equal(union, full)
    matte = np.ones(ras.shape, bool)
    got = ras.score(q, matte, parts=("torso", "head"))
    expected = parts["torso"] | parts["head"]
    assert got[0, 2] == np.count_nonzero(expected)
    assert got[0, 0] == np.count_nonzero(expected)
    with pytest.raises(ValueError, match="parts"):
        ras.score(q, matte, parts=("tail",))


def test_candidates_outside_or_behind_the_camera_draw_nothing():
    ras = SilhouetteRasterizer(PLATE, BODY, SIDE, scale=0.25)
    matte = np.zeros(ras.shape, bool)
    matte[10:20, 10:20] = True
    far = np.array([[60.0, 0, 0, 0, 0, 0, 0, 0, 0],          # off to the side
                    [3.0, 0, 0, 0, 0, 0, 0, 0, 0]])
    c = ras.score(far, matte)
    assert c[0].tolist() == [0, 100, 0]
    behind = WalkLine([-3.0, 0.0, 8.0], [1.0, 0.0, 0.0])     # behind the camera (z = 6)
    ras_b = SilhouetteRasterizer(PLATE, BODY, behind, scale=0.25)
    assert ras_b.score(far[1:], matte)[0].tolist() == [0, 100, 0]
    assert not ras_b.render(far[1]).any()


def test_downscale_matte_is_area_average_with_half_threshold():
    ras = SilhouetteRasterizer(PLATE, BODY, SIDE, scale=0.25)
    big = np.zeros((720, 1280), bool)
    big[0:4, 0:4] = True          # full block
    big[0:4, 4:6] = True          # half block -> in
    big[0:4, 8:9] = True          # quarter block -> out
    small = ras.downscale_matte(big)
    assert small.shape == (180, 320) and small.dtype == bool
    assert small[0, :3].tolist() == [True, True, False]
    assert small.sum() == 2
    with pytest.raises(ValueError, match="matte"):
        ras.downscale_matte(np.zeros((10, 10), bool))


def test_downscaled_matte_of_a_rendered_pose_matches_the_small_render():
    full = SilhouetteRasterizer(PLATE, BODY, DIAG, scale=1.0)
    small = SilhouetteRasterizer(PLATE, BODY, DIAG, target_width=320)
    assert small.shape == (180, 320)
    for q in POSES:
        a = small.downscale_matte(full.render(q).astype(bool))
        assert _iou(a, small.render(q)) >= 0.9


def test_arguments_are_checked():
    with pytest.raises(ValueError, match="scale"):
        SilhouetteRasterizer(PLATE, BODY, SIDE, scale=0.0)
    with pytest.raises(TypeError, match="camera"):
        SilhouetteRasterizer("cam", BODY, SIDE)
    ras = SilhouetteRasterizer(PLATE, BODY, SIDE)
    with pytest.raises(ValueError, match="matte"):
        ras.score(POSES, np.zeros((720, 1280), bool))
    with pytest.raises(ValueError, match="params_row"):
        ras.render(POSES)
    with pytest.raises(ValueError, match="which"):
        ras.score_frames(POSES, [0, 1, 0, 0], np.zeros((1,) + ras.shape, bool))
    assert_allclose(ras.camera.focal_px, 275.0)


# -- bodies past the image border ---------------------------------------------------
def _padded_counts(params, pad=400):
    """(inside, total) silhouette pixels, drawn by a camera whose image extends the
    plate's by ``pad`` pixels on every side (an independent way to see past the border)."""
    big = Camera(PLATE.width + 2 * pad, PLATE.height + 2 * pad, PLATE.focal_px,
                 [PLATE.principal[0] + pad, PLATE.principal[1] + pad],
                 PLATE.position, PLATE.position + PLATE.R[2])
    sil = SilhouetteRasterizer(big, BODY, SIDE, scale=1.0).render(params)
    inside = sil[pad:pad + PLATE.height, pad:pad + PLATE.width]
    return int(inside.sum()), int(sil.sum())


@pytest.mark.parametrize("q0", [-1.0, -0.6, -0.3, 3.0, 6.25, 6.5, 6.8])
def test_visible_fraction_and_scores_count_only_the_picture(q0):
    pose = POSES[1].copy()
    pose[0] = q0
    raster = SilhouetteRasterizer(PLATE, BODY, SIDE, scale=1.0)
    inside, total = _padded_counts(pose)
    vf = raster.visible_fraction(pose)[0]
    assert vf == pytest.approx(inside / total, abs=2e-3)
    # the energy's model area |M| is the part inside the picture: the image
    # border is no silhouette edge, the rest of the body costs nothing
    full = np.ones((PLATE.height, PLATE.width), bool)
    a, s, m = raster.score(pose, full)[0]
    assert m == pytest.approx(inside, rel=2e-3, abs=20) and a == m
    if q0 in (-0.6, 6.5):     # straddling the left / right border
        assert 0.2 < vf < 0.8
    if q0 == 3.0:
        assert vf == 1.0


def test_visible_fraction_of_a_pose_behind_the_camera_is_nan():
    raster = SilhouetteRasterizer(PLATE, BODY, WalkLine([-3.0, 0.0, 8.0], [1.0, 0.0, 0.0]),
                                  scale=0.5)
    assert np.isnan(raster.visible_fraction(POSES[0])[0])


@pytest.mark.parametrize("girth", [1.0, 1.5])
def test_standing_silhouette_ends_at_the_floor_whatever_the_girth(girth):
    # level camera at 0.5 H looking along -z at a walker 8 m away: the soles'
    # row is the floor's row below the feet, a wider body does not sink into it
    cam = Camera(1280, 720, 1000.0, [639.5, 359.5], [0.0, 0.875, 8.0], [0.0, 0.875, 0.0])
    walk = WalkLine([-2.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    body = BodyModel(BODY.height_m, girth=girth)
    ras = SilhouetteRasterizer(cam, body, walk, scale=1.0)
    q = np.r_[2.0, np.zeros(8)]
    rows = np.nonzero(ras.render(q).any(axis=1))[0]
    jt = forward_kinematics(body, walk, q).joints[0]
    # the nearer foot's sole (the foot capsule's radius nearer than its ankle)
    soles = np.array([jt[joint_index(a)] * [1, 0, 1] + body.foot_radius * np.array([0, 0, 1])
                      for a in ("ankle_l", "ankle_r")])
    floor_v = cam.project(soles)[:, 1].max()
    assert abs((rows[-1] + 1.0) - floor_v) <= 0.6
