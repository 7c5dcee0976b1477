"""A seeded population of walkers that are *not* the matcher's body model.

:func:`population_specs` draws, from one seed, a list of :class:`ShotSpec`
(walker, gait, camera, occluder, matte source, camera given or estimated);
:func:`population_shot` renders one of them into a :class:`PopulationShot`
that carries its full ground truth.

What differs from :func:`walkswap.testing.synthetic_walker` on purpose:

- **Skeleton.** Its own segment ratios (:data:`BASE_RATIOS`: shorter legs,
  a longer torso, narrower shoulders, wider hips, a shorter upper arm and a
  longer forearm than the Winter fractions of :mod:`walkswap.body`), each
  multiplied by its own factor drawn in ``1 ± 0.08``; the vertical chain
  (ankle, shank, thigh, torso, neck-to-head, head top) is then scaled as a
  whole so that the stature is the drawn height (1.50-1.95 m).  Girth
  0.85-1.3 scales every radius.
- **Clothing and hair.** Tight trousers, loose trousers, long sleeves or a
  skirt; short hair, long hair or a bun; colours drawn per walker.
- **Motion in 3D.** Limb *directions* per sample, not the nine sagittal
  angles: the analytic gait curves of :mod:`walkswap.testing.motion` with
  hip abduction and rotation, toe-out, pelvis yaw and list, trunk lean and
  counter-rotation, arm abduction and an out-of-plane (inward) arm swing;
  or the CMU motion-capture take (every limb direction of the take,
  retargeted onto this skeleton), optionally mirrored, time-scaled to the
  cadence.  Arm-swing amplitude and the elbow's mean (5-50°) are applied to
  both sources.  The pelvis path follows from the planted foot (the lower
  ankle does not move over the ground), in 3D: the pelvis sways sideways
  and bobs as the legs make it.
- **Camera.** Side-on to 45° (either walking direction), 0.8-2 m high,
  640x360 to 1280x720, horizontal field of view 45-65°, far enough that
  every joint stays in the frame.  In some shots a pillar hides 10-30 % of
  the walk (the share of frames whose pelvis is behind it); in some the
  matcher gets the noisy mattes of the real plate and matte stages instead
  of the true mattes; in some the camera is estimated from the mattes
  rather than handed over (:attr:`ShotSpec.camera_given`).

The ground truth (:class:`PopulationShot`): true 3D joints of this
skeleton (``joints3d``; ``joints2d`` projected), the true mattes, stance
legs, footholds with their timing, the gait period, and the nine parameters
*measured on the true skeleton* in the matcher's conventions
(docs/tracks-schema.md, "Angles"): each limb vector projected onto the
plane of the walking direction and up; hip and shoulder = thigh and upper
arm from vertical, forward positive; knee = thigh - shank angle, elbow =
forearm - upper-arm angle, both clipped at 0 as the schema's flexions are;
position = the pelvis along the walking line.  No perfect fit exists: the
matcher's model has other proportions and only the nine sagittal degrees of
freedom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from walkswap.camera import Camera, CameraSetup, WalkLine, WORLD_UP
from walkswap.errors import InputError
from walkswap.testing import motion as _motion
from walkswap.testing import synthetic as _syn

__all__ = ["BASE_RATIOS", "VERTICAL_CHAIN", "CLOTHING_STYLES", "HAIR_STYLES", "Skeleton",
           "ShotSpec", "PopulationShot", "draw_spec", "population_specs", "population_shot",
           "nine_angles", "frozen_mean_rmse"]

#: The population's own segment ratios, fractions of the stature.  They are
#: deliberately not the Winter fractions of :mod:`walkswap.body` (hip height
#: 0.514 against 0.530, thigh 0.232 against 0.245, shank 0.236 against
#: 0.246, shoulder above the hip joints 0.308 against 0.288, shoulder
#: half-width 0.120 against 0.1295, hip joint half-width 0.058 against 0.050,
#: upper arm 0.172 against 0.186, forearm 0.156 against 0.146), and within
#: the spread of adult anthropometric surveys.
BASE_RATIOS = {
    "ankle_height": 0.046,
    "shank": 0.236,
    "thigh": 0.232,
    "torso": 0.308,            # hip-joint line to shoulder-joint line
    "head_above_neck": 0.114,  # shoulder line to head centre
    "head_top": 0.064,         # head centre to the crown
    "hip_half_width": 0.058,
    "shoulder_half_width": 0.120,
    "upper_arm": 0.172,
    "forearm": 0.156,
    "toe_forward": 0.102,
}

#: Ratios whose sum is the stature (scaled together to the drawn height).
VERTICAL_CHAIN = ("ankle_height", "shank", "thigh", "torso", "head_above_neck", "head_top")

#: Largest relative change of each segment ratio.
RATIO_SPREAD = 0.08

CLOTHING_STYLES = ("tight", "loose_trousers", "long_sleeves", "skirt")
HAIR_STYLES = ("short", "long", "bun")

JOINT_NAMES = _motion.JOINT_NAMES
PARAM_NAMES = _motion.PARAM_NAMES

_OVERSAMPLE = 16


# --------------------------------------------------------------------------
# the skeleton

@dataclass(frozen=True)
class Skeleton:
    """One walker's proportions.

    Attributes
    ----------
    height_m : float
        Stature (sole to crown), metres.
    factors : dict of str to float
        The drawn factor of each ratio of :data:`BASE_RATIOS` (within
        ``1 ± RATIO_SPREAD``).
    girth : float
        Scale of every radius (0.85-1.3).
    """

    height_m: float
    factors: dict
    girth: float = 1.0

    @property
    def ratios(self) -> dict:
        """Segment lengths as fractions of the stature (the vertical chain sums to 1)."""
        r = {k: BASE_RATIOS[k] * self.factors[k] for k in BASE_RATIOS}
        chain = sum(r[k] for k in VERTICAL_CHAIN)
        for k in VERTICAL_CHAIN:
            r[k] /= chain
        return r

    @property
    def lengths(self) -> dict:
        """Segment lengths in metres."""
        return {k: v * self.height_m for k, v in self.ratios.items()}

    @property
    def hip_height_m(self) -> float:
        """Hip joints above the ground when standing straight."""
        L = self.lengths
        return L["ankle_height"] + L["shank"] + L["thigh"]

    def to_dict(self) -> dict:
        return {"height_m": self.height_m, "girth": self.girth,
                "factors": dict(self.factors), "lengths_m": self.lengths}


# --------------------------------------------------------------------------
# the specification of a shot

@dataclass(frozen=True)
class ShotSpec:
    """Everything that decides one population shot (drawn by :func:`draw_spec`).

    Lengths in metres, angles in degrees.  ``camera_given`` says whether the
    matcher gets the true camera set-up (camera, walking line, height) or
    must estimate it from the mattes; ``matte`` is ``"true"`` (the exact
    mattes) or ``"stages"`` (histogram-mode plate + difference matte on the
    noisy frames).
    """

    index: int
    seed: int
    skeleton: Skeleton
    clothing: str
    hair: str
    colours: dict
    source: str                 # "curves" or "mocap"
    mirrored: bool
    cadence_spm: float
    stride_gain: float          # hip swing scale (curves)
    knee_gain: float            # knee flexion scale (curves)
    arm_swing: float            # shoulder swing scale about its mean
    elbow_mean_deg: float
    hip_abduction_deg: float    # amplitude of stance adduction (curves)
    hip_rotation_deg: float     # amplitude of the leg's axial rotation (curves)
    toe_out_deg: float
    pelvis_yaw_deg: float
    pelvis_list_deg: float
    trunk_lean_deg: float
    arm_abduction_deg: float
    arm_plane_deg: float        # arm swing plane turned inward about the vertical
    mocap_start: float          # start in the take's first half, 0-1 (mocap)
    width: int
    height: int
    fov_deg: float
    camera_height_m: float
    direction_deg: float        # 0 = side-on, positive recedes
    reverse: bool               # walks right to left
    occluder: bool
    occluded_share: float       # target share of frames hidden (0 without occluder)
    matte: str
    camera_given: bool
    n_frames: int
    fps: float
    noise: float
    phase: float

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["skeleton"] = self.skeleton.to_dict()
        return d


def _colour(rng, lo=0.04, hi=0.6):
    return tuple(float(c) for c in rng.uniform(lo, hi, 3))


def draw_spec(seed: int, index: int = 0, *, quick: bool = False, sources=("curves", "mocap"),
              n_frames: int | None = None) -> ShotSpec:
    """Draw the ``index``-th shot of the population of ``seed``.

    Parameters
    ----------
    seed, index : int
        The shot is a function of both alone (a ``numpy`` generator seeded
        with ``(seed, index)``), whatever else is drawn.
    quick : bool
        Small shots: 640x360 to 800x450, fewer frames (for fast tests).
    sources : sequence of {"curves", "mocap"}
        Motion sources to draw from (``("curves",)`` where the take is absent).
    n_frames : int, optional
        Frames per shot; default 64 (32 with ``quick``).
    """
    if int(seed) < 0 or int(index) < 0:
        raise ValueError(f"seed, index: expected non-negative integers, got {seed}, {index}")
    sources = tuple(sources)
    if not sources or set(sources) - {"curves", "mocap"}:
        raise ValueError(f"sources: expected some of 'curves', 'mocap', got {sources!r}")
    rng = np.random.default_rng([int(seed), int(index)])
    factors = {k: float(rng.uniform(1 - RATIO_SPREAD, 1 + RATIO_SPREAD)) for k in BASE_RATIOS}
    skel = Skeleton(height_m=float(rng.uniform(1.50, 1.95)), factors=factors,
                    girth=float(rng.uniform(0.85, 1.3)))
    clothing = CLOTHING_STYLES[int(rng.integers(len(CLOTHING_STYLES)))]
    hair = HAIR_STYLES[int(rng.integers(len(HAIR_STYLES)))]
    skin = tuple(float(c) for c in np.array((0.56, 0.36, 0.26)) * rng.uniform(0.35, 1.15))
    colours = {"shirt": _colour(rng), "trousers": _colour(rng, 0.03, 0.45),
               "shoes": _colour(rng, 0.03, 0.35), "skin": skin,
               "hair": _colour(rng, 0.02, 0.35)}
    if quick:
        w = int(rng.choice([640, 800]))
        frames = 32
    else:
        w = int(rng.choice([640, 800, 960, 1120, 1280]))
        frames = 64
    if n_frames is not None:
        frames = int(n_frames)
    occluder = bool(rng.random() < 0.3)
    return ShotSpec(
        index=int(index), seed=int(seed), skeleton=skel, clothing=clothing, hair=hair,
        colours=colours, source=sources[int(rng.integers(len(sources)))],
        mirrored=bool(rng.random() < 0.5), cadence_spm=float(rng.uniform(90, 125)),
        stride_gain=float(rng.uniform(0.8, 1.2)), knee_gain=float(rng.uniform(0.85, 1.15)),
        arm_swing=float(rng.uniform(0.5, 1.6)), elbow_mean_deg=float(rng.uniform(5, 50)),
        hip_abduction_deg=float(rng.uniform(2, 5)), hip_rotation_deg=float(rng.uniform(3, 8)),
        toe_out_deg=float(rng.uniform(4, 12)), pelvis_yaw_deg=float(rng.uniform(3, 7)),
        pelvis_list_deg=float(rng.uniform(2, 5)), trunk_lean_deg=float(rng.uniform(1, 6)),
        arm_abduction_deg=float(rng.uniform(4, 10)), arm_plane_deg=float(rng.uniform(5, 20)),
        mocap_start=float(rng.uniform(0, 1)),
        width=w, height=w * 9 // 16, fov_deg=float(rng.uniform(45, 65)),
        camera_height_m=float(rng.uniform(0.8, 2.0)),
        direction_deg=float(rng.uniform(0, 45)), reverse=bool(rng.random() < 0.5),
        occluder=occluder, occluded_share=float(rng.uniform(0.10, 0.30)) if occluder else 0.0,
        matte="stages" if rng.random() < 0.5 else "true",
        camera_given=bool(rng.random() < 0.7), n_frames=frames, fps=25.0,
        noise=float(rng.uniform(0.002, 0.008)), phase=float(rng.uniform(0, 1)))


def population_specs(n: int, *, seed: int = 0, quick: bool = False,
                     sources=("curves", "mocap"), n_frames: int | None = None) -> list:
    """The first ``n`` shots of the population of ``seed`` (:func:`draw_spec`)."""
    return [draw_spec(seed, i, quick=quick, sources=sources, n_frames=n_frames)
            for i in range(int(n))]


# --------------------------------------------------------------------------
# motion: limb directions per sample in the walk frame [forward, up, left]

_LIMBS = ("thigh_l", "thigh_r", "shank_l", "shank_r", "upper_arm_l", "upper_arm_r",
          "forearm_l", "forearm_r", "foot_l", "foot_r", "pelvis_lat", "trunk_up", "trunk_lat")


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _sag(theta_deg, side_deg=0.0, side=1.0):
    """Unit vectors at sagittal angle theta (from down, forward +), tilted sideways."""
    th = np.radians(theta_deg)
    a = np.radians(side_deg) * np.ones_like(th)
    return np.stack([np.sin(th) * np.cos(a), -np.cos(th) * np.cos(a), side * np.sin(a)],
                    axis=-1)


def _rotate(v, axis, angle_deg):
    """Rodrigues rotation of vectors v (M, 3) about unit axes (M, 3) by angles (M,)."""
    k = _unit(axis)
    a = np.radians(angle_deg)[..., None]
    return (v * np.cos(a) + np.cross(k, v) * np.sin(a)
            + k * np.sum(k * v, axis=-1, keepdims=True) * (1 - np.cos(a)))


def _yaw(v, angle_deg):
    up = np.zeros_like(v)
    up[..., 1] = 1.0
    return _rotate(v, up, np.broadcast_to(angle_deg, v.shape[:-1]))


def _sag_angle(v):
    return np.degrees(np.arctan2(v[..., 0], -v[..., 1]))


def _curve_directions(spec: ShotSpec, cycles_l: np.ndarray, rng) -> dict:
    """Limb directions of the analytic gait curves with the out-of-plane motion added."""
    coef = _motion._GAIT_COEF

    def curve(name, cycles, side):
        gain = float(rng.normal(1.0, 0.04))
        off = float(rng.normal(0.0, 1.0))
        dph = float(rng.normal(0.0, 0.01))
        mean = coef[name][0]
        v = _motion._eval_fourier(coef[name], cycles + dph)
        if name == "hip":
            v = mean + (v - mean) * spec.stride_gain
        if name == "knee":
            v = v * spec.knee_gain
        return mean + (v - mean) * gain + off

    out = {}
    for s, sign, cyc in (("l", 1.0, cycles_l), ("r", -1.0, cycles_l + 0.5)):
        hip = curve("hip", cyc, s)
        knee = np.maximum(curve("knee", cyc, s), 0.0)
        # adduction through stance (0-60 % of the cycle), abduction in swing
        abd = spec.hip_abduction_deg * np.cos(2 * np.pi * (cyc - 0.75)) + 1.0
        rot = spec.hip_rotation_deg * np.sin(2 * np.pi * (cyc - 0.1))
        thigh = _sag(hip, abd, sign)
        shank0 = _sag(hip - knee, abd, sign)
        shank = _rotate(shank0, thigh, sign * rot)
        foot = _yaw(np.tile([1.0, 0.0, 0.0], (len(cyc), 1)), sign * (spec.toe_out_deg + rot))
        sh = curve("shoulder", cyc, s)
        el = curve("elbow", cyc, s)
        up = _sag(sh, spec.arm_abduction_deg, sign)
        fore = _sag(sh + el, spec.arm_abduction_deg * 0.6, sign)
        # the arm swings in a plane turned inward about the vertical
        up = _yaw(up, sign * spec.arm_plane_deg)
        fore = _yaw(fore, sign * spec.arm_plane_deg)
        out.update({f"thigh_{s}": thigh, f"shank_{s}": shank, f"foot_{s}": foot,
                    f"upper_arm_{s}": up, f"forearm_{s}": fore})
    yaw = spec.pelvis_yaw_deg * np.cos(2 * np.pi * cycles_l)  # left hip ahead at left strike
    lst = spec.pelvis_list_deg * np.sin(2 * np.pi * (cycles_l - 0.1))
    lat = np.tile([0.0, 0.0, 1.0], (len(cycles_l), 1))
    lat = _rotate(lat, np.tile([1.0, 0.0, 0.0], (len(cycles_l), 1)), lst)
    out["pelvis_lat"] = _yaw(lat, yaw)
    tup = _sag(np.full(len(cycles_l), spec.trunk_lean_deg) + 180.0)  # pointing up, leaning fwd
    tup[:, 0] *= -1.0
    out["trunk_up"] = tup
    out["trunk_lat"] = _yaw(np.tile([0.0, 0.0, 1.0], (len(cycles_l), 1)), -0.6 * yaw)
    return out


_CMU = {"hip_l": "LeftUpLeg", "knee_l": "LeftLeg", "ankle_l": "LeftFoot", "toe_l": "LeftToeBase",
        "hip_r": "RightUpLeg", "knee_r": "RightLeg", "ankle_r": "RightFoot",
        "toe_r": "RightToeBase", "shoulder_l": "LeftArm", "elbow_l": "LeftForeArm",
        "wrist_l": "LeftHand", "shoulder_r": "RightArm", "elbow_r": "RightForeArm",
        "wrist_r": "RightHand", "root": "Hips", "neck": "Neck"}


def _mocap_take(path):
    """Limb directions of the take (F, 13*3) in its walk frame, its period and frame time."""
    bvh = _motion.read_bvh(path)
    missing = [v for v in _CMU.values() if v not in bvh.names]
    if missing:
        raise InputError(f"BVH skeleton lacks joint(s) {missing}; expected the CMU skeleton",
                         path=path)
    pos = bvh.trajectories()
    P = {k: np.asarray(pos[v], float) for k, v in _CMU.items()}
    root = P["root"].copy()
    root[:, 1] = 0.0
    f = root[-1] - root[0]
    f /= np.linalg.norm(f)
    u = np.array([0.0, 1.0, 0.0])
    left = np.cross(u, f)
    basis = np.stack([f, u, left])  # local = basis @ world

    def d(a, b):
        return _unit((P[b] - P[a]) @ basis.T)

    dirs = {}
    for s in "lr":
        dirs[f"thigh_{s}"] = d(f"hip_{s}", f"knee_{s}")
        dirs[f"shank_{s}"] = d(f"knee_{s}", f"ankle_{s}")
        foot = (P[f"toe_{s}"] - P[f"ankle_{s}"]) @ basis.T
        foot[:, 1] = 0.0
        dirs[f"foot_{s}"] = _unit(foot)
        dirs[f"upper_arm_{s}"] = d(f"shoulder_{s}", f"elbow_{s}")
        dirs[f"forearm_{s}"] = d(f"elbow_{s}", f"wrist_{s}")
    dirs["pelvis_lat"] = d("hip_r", "hip_l")
    mid_sh = 0.5 * (P["shoulder_l"] + P["shoulder_r"])
    mid_hip = 0.5 * (P["hip_l"] + P["hip_r"])
    dirs["trunk_up"] = _unit((mid_sh - mid_hip) @ basis.T)
    dirs["trunk_lat"] = d("shoulder_r", "shoulder_l")
    flat = np.concatenate([dirs[k] for k in _LIMBS], axis=1)
    hip_l = _sag_angle(dirs["thigh_l"])
    hip_r = _sag_angle(dirs["thigh_r"])
    period = _motion.dominant_period(hip_l - hip_r, min_samples=int(0.4 / bvh.frame_time))
    if not math.isfinite(period):
        raise InputError("no gait cycle found in the BVH take", path=path)
    return flat, period, bvh.frame_time


def _mocap_directions(spec: ShotSpec, m: int, dt_fine: float, path) -> tuple:
    flat, period, frame_time = _mocap_take(path)
    natural_spm = 2.0 * 60.0 / (period * frame_time)
    rate = spec.cadence_spm / natural_spm
    at, a0, P = _motion._loop_extension(flat, period)
    start = spec.mocap_start * (len(flat) - 1) * 0.5
    take_t = start + np.arange(m) * dt_fine * rate / frame_time
    v = at(take_t)
    dirs = {k: _unit(v[:, 3 * i:3 * i + 3]) for i, k in enumerate(_LIMBS)}
    if spec.mirrored:
        mir = {}
        for k, val in dirs.items():
            val = val.copy()
            val[:, 2] *= -1.0
            if k.endswith("_l"):
                mir[k[:-2] + "_r"] = val
            elif k.endswith("_r"):
                mir[k[:-2] + "_l"] = val
            elif k in ("pelvis_lat", "trunk_lat"):
                mir[k] = -val  # still points to the (new) left
            else:
                mir[k] = val
        dirs = mir
    return dirs, natural_spm


def _modify_arms(dirs, spec: ShotSpec):
    """Arm-swing amplitude about its mean and the elbow's mean flexion, both sources."""
    for s in "lr":
        up, fore = dirs[f"upper_arm_{s}"], dirs[f"forearm_{s}"]
        th_u = _sag_angle(up)
        el = _sag_angle(fore) - th_u
        new_u = th_u.mean() + (th_u - th_u.mean()) * spec.arm_swing
        new_el = np.maximum(el - el.mean() + spec.elbow_mean_deg, 0.0)
        dirs[f"upper_arm_{s}"] = _set_sag(up, new_u)
        dirs[f"forearm_{s}"] = _set_sag(fore, new_u + new_el)
    return dirs


def _set_sag(v, theta_deg):
    """Vectors with their sagittal angle replaced, the sideways part kept."""
    r = np.hypot(v[:, 0], v[:, 1])
    th = np.radians(theta_deg)
    return _unit(np.stack([r * np.sin(th), -r * np.cos(th), v[:, 2]], axis=1))


def _relative_joints(dirs, skel: Skeleton) -> dict:
    """Joints relative to the pelvis, walk-frame coordinates [forward, up, left]."""
    L = skel.lengths
    m = len(dirs["thigh_l"])
    up = np.tile([0.0, 1.0, 0.0], (m, 1))
    pelvis = np.zeros((m, 3))
    j = {"pelvis": pelvis}
    tu, tl = _unit(dirs["trunk_up"]), _unit(dirs["trunk_lat"])
    for s, sign in (("l", 1.0), ("r", -1.0)):
        hip = pelvis + sign * L["hip_half_width"] * dirs["pelvis_lat"]
        knee = hip + L["thigh"] * dirs[f"thigh_{s}"]
        ankle = knee + L["shank"] * dirs[f"shank_{s}"]
        toe = ankle - L["ankle_height"] * up + L["toe_forward"] * dirs[f"foot_{s}"]
        shoulder = pelvis + L["torso"] * tu + sign * L["shoulder_half_width"] * tl
        elbow = shoulder + L["upper_arm"] * dirs[f"upper_arm_{s}"]
        wrist = elbow + L["forearm"] * dirs[f"forearm_{s}"]
        j.update({f"hip_{s}": hip, f"knee_{s}": knee, f"ankle_{s}": ankle, f"toe_{s}": toe,
                  f"shoulder_{s}": shoulder, f"elbow_{s}": elbow, f"wrist_{s}": wrist})
    j["neck"] = 0.5 * (j["shoulder_l"] + j["shoulder_r"])
    j["head"] = j["neck"] + L["head_above_neck"] * tu
    return j


def _planted_path(rel, skel: Skeleton):
    """Pelvis path (M, 3) keeping the lower ankle fixed on the ground, and the stance legs."""
    al, ar = rel["ankle_l"], rel["ankle_r"]
    left = al[:, 1] <= ar[:, 1]
    stance_ank = np.where(left[:, None], al, ar)
    prev_ank = np.where(left[1:, None], al[:-1], ar[:-1])
    step = -(stance_ank[1:] - prev_ank)
    step[:, 1] = 0.0
    path = np.concatenate([np.zeros((1, 3)), np.cumsum(step, axis=0)])
    path[:, 1] = skel.lengths["ankle_height"] - stance_ank[:, 1]
    return path, left


def nine_angles(joints: dict, forward, *, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Shoulder, elbow, hip, knee angles (N, 8) of joints in the matcher's conventions.

    Each limb vector is projected onto the plane of ``forward`` and ``up``;
    hip and shoulder are the thigh and the upper arm from vertical (down),
    forward positive; knee = thigh - shank angle, elbow = forearm -
    upper-arm angle, both clipped at 0 (docs/tracks-schema.md, "Angles").
    Columns in :data:`walkswap.testing.motion.PARAM_NAMES` order without the
    position.
    """
    f = np.asarray(forward, float)
    u = np.asarray(up, float)

    def ang(a, b):
        v = joints[b] - joints[a]
        return np.degrees(np.arctan2(v @ f, -(v @ u)))

    out = {}
    for s in "lr":
        hip = ang(f"hip_{s}", f"knee_{s}")
        out[f"hip_{s}"] = hip
        out[f"knee_{s}"] = np.maximum(hip - ang(f"knee_{s}", f"ankle_{s}"), 0.0)
        sh = ang(f"shoulder_{s}", f"elbow_{s}")
        out[f"shoulder_{s}"] = sh
        out[f"elbow_{s}"] = np.maximum(ang(f"elbow_{s}", f"wrist_{s}") - sh, 0.0)
    return np.stack([out[n] for n in PARAM_NAMES[1:]], axis=1)


def frozen_mean_rmse(params) -> dict:
    """RMSE per joint group of the predictor that freezes each angle at its true mean.

    The baseline every matcher must beat by a clear factor: the RMS deviation
    of each true angle from its own mean over the shot, combined per group
    as :func:`walkswap.testing.scoring.score_motion` combines the errors.
    """
    from walkswap.testing.scoring import GROUPS

    p = np.asarray(params, float)
    d = p - p.mean(axis=0)
    return {g: float(np.sqrt(np.mean(d[:, cols] ** 2))) for g, cols in GROUPS.items()}


# --------------------------------------------------------------------------
# meshes of this skeleton

def _limb_mesh(length, r_top, r_mid, r_bot, *, over_top=0.0, over_bot=0.0, n=20):
    """A tapered limb from its proximal joint (y = 0) down to y = -length."""
    top = over_top
    rings = [(top + 0.0001, 0, 0, 0, 0), (top, r_top * 0.7, r_top * 0.75, 0, 0),
             (0.0, r_top, r_top * 1.05, 0, 0.0), (-0.4 * length, r_mid, r_mid * 1.05, 0, 0.0),
             (-length, r_bot, r_bot * 1.05, 0, 0.0),
             (-length - over_bot, r_bot * 0.75, r_bot * 0.8, 0, 0),
             (-length - over_bot - 0.0001, 0, 0, 0, 0)]
    rings = [rings[0]] + rings[1:-1] + [rings[-1]]
    return _syn._trimesh(*_syn._loft(np.asarray(rings, float), n))


def _walker_parts(spec: ShotSpec):
    """Rigid parts of this walker: name -> list of (trimesh, material key)."""
    import trimesh

    sk = spec.skeleton
    L = sk.lengths
    H = sk.height_m
    g = sk.girth
    r = lambda frac: frac * H * g  # noqa: E731
    loose = spec.clothing == "loose_trousers"
    skirt = spec.clothing == "skirt"
    long_sleeves = spec.clothing == "long_sleeves"
    legs = "skin" if skirt else "trousers"
    tr = 1.30 if loose else (1.0 if skirt else 1.06)
    # pelvis part: hips (and the skirt)
    hw = L["hip_half_width"] + r(0.045)
    hips = _syn._trimesh(*_syn._loft(np.array([
        (-0.09 * H, 0, 0, 0, -0.004 * H), (-0.085 * H, hw * 0.55, r(0.045), 0, -0.004 * H),
        (-0.06 * H, hw * 0.93, r(0.064), 0, -0.006 * H), (-0.02 * H, hw, r(0.070), 0, -0.01 * H),
        (0.03 * H, hw * 0.97, r(0.066), 0, -0.006 * H), (0.09 * H, hw * 0.88, r(0.058), 0, 0),
        (0.095 * H, 0, 0, 0, 0)]), 28))
    pelvis_parts = [(hips, "trousers")]
    if skirt:
        hem_y = -0.72 * L["thigh"]
        flare = hw + 0.20 * L["thigh"] + r(0.02)
        sk_mesh = _syn._trimesh(*_syn._loft(np.array([
            (0.05 * H, 0, 0, 0, 0), (0.045 * H, hw * 1.02, r(0.068), 0, 0),
            (-0.03 * H, hw * 1.08, r(0.076), 0, 0),
            (hem_y, flare, flare * 0.80, 0, 0), (hem_y - 0.002, 0, 0, 0, 0)]), 32))
        pelvis_parts.append((sk_mesh, "trousers"))
    # trunk part (pelvis origin, trunk frame): torso, neck, head, hair
    T = L["torso"]
    shw = L["shoulder_half_width"]
    torso = _syn._trimesh(*_syn._loft(np.array([
        (0.05 * H, 0, 0, 0, 0), (0.055 * H, hw * 0.92, r(0.060), 0, 0),
        (0.35 * T, r(0.085), r(0.060), 0, 0.006 * H), (0.62 * T, r(0.092), r(0.068), 0, 0.012 * H),
        (0.85 * T, max(shw * 0.92, r(0.09)), r(0.064), 0, 0.008 * H),
        (0.96 * T, shw * 0.86, r(0.054), 0, 0), (T + 0.012 * H, shw * 0.55, r(0.040), 0, 0),
        (T + 0.022 * H, r(0.034), r(0.030), 0, 0), (T + 0.024 * H, 0, 0, 0, 0)]), 28))
    Hn = L["head_above_neck"]
    head_c = T + Hn
    neck = _syn._trimesh(*_syn._loft(np.array([
        (T - 0.01 * H, 0, 0, 0, 0), (T - 0.005 * H, 0.034 * H, 0.034 * H, 0, 0),
        (head_c - 0.05 * H, 0.030 * H, 0.031 * H, 0, 0.003 * H),
        (head_c - 0.04 * H, 0.028 * H, 0.029 * H, 0, 0.004 * H),
        (head_c - 0.035 * H, 0, 0, 0, 0.004 * H)]), 16))
    hr = L["head_top"]
    head = _syn._trimesh(*_syn._loft(np.array([
        (head_c - 1.05 * hr, 0, 0, 0, 0.02 * H),
        (head_c - 0.98 * hr, 0.37 * hr, 0.37 * hr, 0, 0.026 * H),
        (head_c - 0.77 * hr, 0.62 * hr, 0.71 * hr, 0, 0.014 * H),
        (head_c - 0.38 * hr, 0.75 * hr, 0.88 * hr, 0, 0.005 * H),
        (head_c + 0.08 * hr, 0.80 * hr, 0.95 * hr, 0, 0),
        (head_c + 0.50 * hr, 0.75 * hr, 0.9 * hr, 0, -0.004 * H),
        (head_c + 0.80 * hr, 0.57 * hr, 0.68 * hr, 0, -0.006 * H),
        (head_c + 0.95 * hr, 0.29 * hr, 0.34 * hr, 0, -0.006 * H),
        (head_c + 1.0 * hr, 0, 0, 0, -0.006 * H)]), 24))
    nose = trimesh.creation.cone(radius=0.15 * hr, height=0.45 * hr, sections=10)
    nose.apply_translation([0.0, head_c - 0.12 * hr, 0.80 * hr])
    hair_low = {"short": -0.55, "long": -2.2, "bun": -0.6}[spec.hair]
    hair_rings = [(head_c + hair_low * hr, 0, 0, 0, -0.5 * hr),
                  (head_c + (hair_low + 0.05) * hr, 0.70 * hr, 0.70 * hr, 0, -0.35 * hr),
                  (head_c, 0.86 * hr, 1.02 * hr, 0, -0.19 * hr),
                  (head_c + 0.47 * hr, 0.84 * hr, 1.02 * hr, 0, -0.14 * hr),
                  (head_c + 0.81 * hr, 0.65 * hr, 0.81 * hr, 0, -0.14 * hr),
                  (head_c + 0.99 * hr, 0.33 * hr, 0.40 * hr, 0, -0.12 * hr),
                  (head_c + 1.04 * hr, 0, 0, 0, -0.12 * hr)]
    if spec.hair == "long":
        # the long hair hangs behind the neck, narrower below the head
        hair_rings[1] = (head_c + (hair_low + 0.05) * hr, 0.55 * hr, 0.35 * hr, 0, -0.75 * hr)
    hair = _syn._trimesh(*_syn._loft(np.array(hair_rings), 24))
    trunk_parts = [(torso, "shirt"), (neck, "skin"), (head, "skin"), (hair, "hair"),
                   (nose, "skin")]
    if spec.hair == "bun":
        bun = trimesh.creation.icosphere(subdivisions=2, radius=0.42 * hr)
        bun.apply_translation([0.0, head_c + 0.45 * hr, -1.05 * hr])
        trunk_parts.append((bun, "hair"))
    # limbs (local frame: y from the distal joint back to the proximal one)
    Lu, Lf = L["upper_arm"], L["forearm"]
    parts = {"pelvis": pelvis_parts, "trunk": trunk_parts}
    upper = _limb_mesh(Lu, r(0.031), r(0.027), r(0.022), over_top=r(0.03), over_bot=r(0.015))
    sleeve = _limb_mesh(0.45 * Lu, r(0.036), r(0.035), r(0.034), over_top=r(0.032),
                        over_bot=0.002)
    fore = _limb_mesh(Lf, r(0.022), r(0.023), r(0.016), over_top=r(0.012), over_bot=0.0)
    hand = _limb_mesh(0.085 * H, r(0.014), 0.013 * H, 0.010 * H, over_top=0.0, over_bot=0.01 * H)
    hand.apply_translation([0.0, -Lf, 0.003 * H])
    Lt, Ls = L["thigh"], L["shank"]
    thigh = _limb_mesh(Lt, r(0.058) * tr, r(0.054) * tr, r(0.043) * tr,
                       over_top=r(0.04), over_bot=r(0.03))
    flare = 1.25 if loose else 1.0
    shank = _limb_mesh(Ls, r(0.043) * tr, r(0.041) * tr, r(0.033) * tr * flare,
                       over_top=r(0.02), over_bot=0.0)
    shoe = _shoe_mesh(L)
    for s in "lr":
        if long_sleeves:
            parts[f"upper_arm_{s}"] = [(_limb_mesh(Lu, r(0.035), r(0.031), r(0.026),
                                                   over_top=r(0.032), over_bot=r(0.015)),
                                        "shirt")]
            parts[f"forearm_{s}"] = [(_limb_mesh(Lf * 0.97, r(0.027), r(0.026), r(0.021),
                                                 over_top=r(0.014)), "shirt"), (hand, "skin")]
        else:
            parts[f"upper_arm_{s}"] = [(sleeve, "shirt"), (upper, "skin")]
            parts[f"forearm_{s}"] = [(fore, "skin"), (hand, "skin")]
        parts[f"thigh_{s}"] = [(thigh, legs)]
        parts[f"shank_{s}"] = [(shank, legs)]
        parts[f"shoe_{s}"] = [(shoe, "shoes")]
    return parts


def _shoe_mesh(L):
    import trimesh

    ah, toe = L["ankle_height"], L["toe_forward"]
    sole = -ah + _syn._SOLE_LIFT_M
    pts = []
    for z, w, top in ((-0.33, 0.18, 1.28), (-0.24, 0.23, 1.41), (0.0, 0.25, 1.33),
                      (0.36, 0.26, 0.92), (0.68, 0.28, 0.67), (0.91, 0.25, 0.54),
                      (1.07, 0.15, 0.41), (1.15, 0.055, 0.28)):
        for a in np.linspace(0.0, np.pi, 9):
            x = w * toe * np.cos(a)
            pts.append((x, sole, z * toe))
            pts.append((x, sole + (0.35 * top + 0.65 * top * np.sin(a)) * ah, z * toe))
    hull = trimesh.convex.convex_hull(np.array(pts))
    return _syn._trimesh(hull.vertices, hull.faces)


def _frame(x, y):
    """Orthonormal columns (x', y, z) with y exact and x' the part of x normal to y."""
    y = y / np.linalg.norm(y)
    x = x - (x @ y) * y
    x = x / np.linalg.norm(x)
    return x, y, np.cross(x, y)


def _poses(J, local, walk, i):
    """4x4 world poses of the parts at sample i (J world joints, local directions)."""
    f, l = np.asarray(walk.forward, float), np.asarray(walk.left, float)
    basis = np.stack([f, WORLD_UP, l])  # rows: local axes in world

    def world(v):
        return v @ basis

    def pose(cols, origin):
        m = np.eye(4)
        m[:3, :3] = np.stack(cols, axis=1)
        m[:3, 3] = origin
        return m

    lat = world(local["pelvis_lat"][i])
    poses = {"pelvis": pose(_frame(lat, WORLD_UP), J["pelvis"][i])}
    poses["trunk"] = pose(_frame(world(local["trunk_lat"][i]), world(local["trunk_up"][i])),
                          J["pelvis"][i])
    for s in "lr":
        for part, a, b in (("upper_arm", "shoulder", "elbow"), ("forearm", "elbow", "wrist"),
                           ("thigh", "hip", "knee"), ("shank", "knee", "ankle")):
            pa, pb = J[f"{a}_{s}"][i], J[f"{b}_{s}"][i]
            poses[f"{part}_{s}"] = pose(_frame(lat, pa - pb), pa)
        fd = world(local[f"foot_{s}"][i])
        x = np.cross(WORLD_UP, fd)
        poses[f"shoe_{s}"] = pose((x / np.linalg.norm(x), WORLD_UP, fd / np.linalg.norm(fd)),
                                  J[f"ankle_{s}"][i])
    return poses


# --------------------------------------------------------------------------
# the shot

@dataclass(frozen=True, eq=False)
class PopulationShot:
    """A rendered population shot and its ground truth.

    Attributes
    ----------
    spec : ShotSpec
    shot : walkswap.testing.SyntheticShot
        The rendering (``render_frame``, ``true_matte``, ``plate``, ``write``)
        with this walker's truth (``params``, ``joints3d``, ``stance``,
        ``footholds``, ``setup``: the *true* camera set-up).
    period_frames : float
        True gait period (two steps) in frames.
    stride_m : float
        True mean advance per gait cycle.
    occluded_share : float
        Share of the frames whose pelvis the occluder hides (0 without one).
    """

    spec: ShotSpec
    shot: _syn.SyntheticShot
    period_frames: float
    stride_m: float
    occluded_share: float
    _cache: dict = field(default_factory=dict, repr=False)

    # truth passthrough
    @property
    def frame_numbers(self):
        return self.shot.frame_numbers

    @property
    def params(self) -> np.ndarray:
        """The nine parameters measured on the true skeleton (N, 9)."""
        return self.shot.params

    @property
    def joints3d(self) -> dict:
        return self.shot.joints3d

    @property
    def joints2d(self) -> dict:
        return self.shot.joints2d

    @property
    def stance(self):
        return self.shot.stance

    @property
    def footholds(self):
        return self.shot.footholds

    @property
    def setup(self) -> CameraSetup:
        """The true camera set-up (camera, walking line, stature, fps)."""
        return self.shot.setup

    @property
    def camera_given(self) -> bool:
        return self.spec.camera_given

    def true_mattes(self) -> np.ndarray:
        """(N, H, W) bool true mattes."""
        if "true" not in self._cache:
            self._cache["true"] = np.stack([self.shot.true_matte(f)
                                            for f in self.frame_numbers])
        return self._cache["true"]

    def input_mattes(self) -> np.ndarray:
        """The mattes the matcher gets: true, or from the real plate and matte stages."""
        if self.spec.matte == "true":
            return self.true_mattes()
        if "stages" not in self._cache:
            from walkswap.background import build_plate
            from walkswap.background.histogram import HistogramModeBackground
            from walkswap.matte import compute_matte

            frames = [(f, img.astype(np.float16)) for f, img in self.shot.frames()]
            plate = build_plate(HistogramModeBackground(),
                                lambda: ((f, im.astype(np.float32)) for f, im in frames))
            self._cache["stages"] = np.stack([compute_matte(im.astype(np.float32), plate)
                                              for _f, im in frames])
        return self._cache["stages"]

    def matcher_setup(self, mattes=None):
        """The set-up handed to the matcher and the notes of what was estimated.

        ``camera_given``: the true set-up.  Otherwise
        :func:`walkswap.camera.complete_setup` estimates camera, walking line
        and height from the mattes, as ``walkswap track`` without ``--camera``.
        """
        if self.spec.camera_given:
            return self.setup, []
        from walkswap.camera import complete_setup

        m = self.input_mattes() if mattes is None else mattes
        cam = self.setup.camera
        return complete_setup(None, m, width=cam.width, height=cam.height, fps=self.setup.fps)

    def truth_dict(self) -> dict:
        d = self.shot.truth_dict()
        d.update({"schema": "walkswap.population_truth", "spec": self.spec.to_dict(),
                  "period_frames": self.period_frames, "stride_m": self.stride_m,
                  "occluded_share": self.occluded_share,
                  "camera_given": self.spec.camera_given})
        return d

    def close(self) -> None:
        self.shot.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _make_camera(spec: ShotSpec, distance: float) -> Camera:
    w, h = spec.width, spec.height
    focal = 0.5 * w / math.tan(math.radians(spec.fov_deg) / 2)
    look_h = 0.5 * spec.skeleton.height_m + 0.1
    return Camera(width=w, height=h, focal_px=focal, principal=((w - 1) / 2.0, (h - 1) / 2.0),
                  position=(0.0, spec.camera_height_m, distance), look_at=(0.0, look_h, 0.0))


def population_shot(spec: ShotSpec, *, bvh_path=None, antialias: int = 2) -> PopulationShot:
    """Render one population shot with its ground truth.

    Parameters
    ----------
    spec : ShotSpec
        From :func:`draw_spec` (or :func:`population_specs`).
    bvh_path : str or os.PathLike, optional
        The CMU walk take for ``spec.source == "mocap"``; default
        :func:`walkswap.testing.default_mocap_path`.
    antialias : int
        Sub-samples per pixel along each axis.

    Raises
    ------
    InputError
        A mocap shot and the BVH file is missing or malformed.
    """
    rng = np.random.default_rng([spec.seed, spec.index, 1])
    n = int(spec.n_frames)
    m = (n - 1) * _OVERSAMPLE + 1
    dt = 1.0 / (spec.fps * _OVERSAMPLE)
    cycles_per_s = spec.cadence_spm / 120.0
    if spec.source == "curves":
        cycles = spec.phase + np.arange(m) * dt * cycles_per_s
        local = _curve_directions(spec, cycles, rng)
    elif spec.source == "mocap":
        path = Path(bvh_path) if bvh_path is not None else _syn.default_mocap_path()
        if not path.is_file():
            raise InputError("mocap take not found (source 'mocap' needs the CMU walk BVH)",
                             path=path)
        local, _ = _mocap_directions(spec, m, dt, path)
    else:
        raise ValueError(f"spec.source: expected 'curves' or 'mocap', got {spec.source!r}")
    local = _modify_arms(local, spec)
    rel = _relative_joints(local, spec.skeleton)
    path_local, left = _planted_path(rel, spec.skeleton)
    # turn the whole motion so that its net advance is along +forward
    adv = path_local[-1] - path_local[0]
    turn = math.degrees(math.atan2(adv[2], adv[0]))  # the yaw that brings adv onto +f
    local = {k: _yaw(v, np.full(len(v), turn)) for k, v in local.items()}
    rel = _relative_joints(local, spec.skeleton)
    path_local, left = _planted_path(rel, spec.skeleton)
    adv = path_local[-1] - path_local[0]
    lateral_mean = float(path_local[:, 2].mean())
    q_mid = 0.5 * (path_local[0, 0] + path_local[-1, 0])

    # world placement: camera first, then the walking line centred below its look-at point
    distance = 2.5
    for _ in range(60):
        cam = _make_camera(spec, distance)
        stage = _syn._stage_for(cam)
        th = math.radians(spec.direction_deg)
        direction = math.cos(th) * stage.x - math.sin(th) * stage.z
        if spec.reverse:
            direction = -direction
        walk0 = WalkLine(np.zeros(3), direction)
        f, l = walk0.forward, walk0.left
        origin = stage.origin - q_mid * f - lateral_mean * l
        walk = WalkLine(origin, direction)
        basis = np.stack([walk.forward, WORLD_UP, walk.left])
        J = {k: (v + path_local) @ basis + walk.origin for k, v in rel.items()}
        crown = J["head"] + spec.skeleton.lengths["head_top"] * WORLD_UP
        pts = np.concatenate([np.concatenate(list(J.values())), crown])
        uv = cam.project(pts)
        mx, my = 0.05 * cam.width, 0.05 * cam.height
        if (np.all(np.isfinite(uv)) and uv[:, 0].min() > mx and uv[:, 0].max() < cam.width - mx
                and uv[:, 1].min() > my and uv[:, 1].max() < cam.height - my):
            break
        distance *= 1.08
    else:
        raise ValueError(f"shot {spec.index}: no camera distance keeps the walker in frame")
    fine = slice(None, None, _OVERSAMPLE)
    joints = {k: np.ascontiguousarray(v[fine]) for k, v in J.items()}
    joints = {k: joints[k] for k in JOINT_NAMES}
    stance = tuple("left" if s else "right" for s in left[fine])
    angles = nine_angles(joints, walk.forward)
    q = (joints["pelvis"] - walk.origin) @ walk.forward
    params = np.concatenate([q[:, None], angles], axis=1)
    frames = tuple(range(1001, 1001 + n))
    footholds = _motion.footholds_from_joints(joints, stance, frames)
    # true period in frames: the curves run at the cadence, the take is time-scaled to it
    period = 120.0 / spec.cadence_spm * spec.fps
    stride = float(np.linalg.norm(adv[[0, 2]])) / ((m - 1) * dt * cycles_per_s)

    occ_spec, share = None, 0.0
    if spec.occluder:
        occ_spec, share = _occluder_for(spec, cam, joints, walk)
    stage = _syn._stage_for(cam)
    occ = _syn._occluder_spec(occ_spec, stage, cam, walk, q_mid) if occ_spec else None
    parts = _walker_parts(spec)
    colours = dict(spec.colours)
    poses = tuple(_poses({k: v[fine] for k, v in J.items()},
                         {k: v[fine] for k, v in local.items()}, walk, i) for i in range(n))
    renderer = _syn._Renderer(cam, stage, parts, colours, occ, antialias, poses)
    occ_mask = None if renderer.occluder_coverage is None else renderer.occluder_coverage >= 0.5
    setup = CameraSetup(camera=cam, walk=walk, height_m=float(spec.skeleton.height_m),
                        fps=float(spec.fps), estimated=False)
    shot = _syn.SyntheticShot(setup=setup, frame_numbers=frames, params=params,
                              joints3d=joints, stance=stance, footholds=footholds,
                              occluder_mask=occ_mask, noise=spec.noise, flicker=0.0,
                              seed=spec.seed * 1000 + spec.index, clothing=colours,
                              motion=spec.source, _renderer=renderer, _poses=poses,
                              _plate=renderer.plate)
    return PopulationShot(spec=spec, shot=shot, period_frames=float(period),
                          stride_m=stride, occluded_share=float(share))


def _occluder_for(spec: ShotSpec, cam: Camera, joints, walk):
    """A pillar hiding about ``spec.occluded_share`` of the frames; (spec dict, share)."""
    rng = np.random.default_rng([spec.seed, spec.index, 2])
    n = len(joints["pelvis"])
    k = int(np.clip(round(rng.uniform(0.35, 0.65) * (n - 1)), 0, n - 1))
    target = joints["pelvis"][k].copy()
    target[1] = 0.0
    c = cam.position.copy()
    c[1] = 0.0
    centre = c + rng.uniform(0.55, 0.75) * (target - c)
    stage = _syn._stage_for(cam)
    pel_u = cam.project(joints["pelvis"])[:, 0]
    h_pel = float(np.mean(joints["pelvis"][:, 1]))

    def share(width):
        corners = [centre + sx * width / 2 * stage.x + sz * width / 2 * stage.z
                   + h_pel * WORLD_UP for sx in (-1, 1) for sz in (-1, 1)]
        u = cam.project(np.array(corners))[:, 0]
        return float(np.mean((pel_u > u.min()) & (pel_u < u.max())))

    lo, hi = 0.02, 3.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if share(mid) < spec.occluded_share:
            lo = mid
        else:
            hi = mid
    width = hi
    return ({"center": [float(centre[0]), float(centre[2])], "shape": "box",
             "width_m": float(width), "depth_m": float(width), "height_m": 3.5},
            share(width))
