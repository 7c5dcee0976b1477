"""Ground-truth walking motion for synthetic shots: gait curves and BVH mocap.

Everything here is an implementation of ``docs/body-model.md`` that is
independent of :mod:`walkswap.body` on purpose: the synthetic shots are the
ground truth the matcher is tested against, so a bug in one implementation
is caught by the other.

Two motion sources give the nine parameters per frame (order
:data:`PARAM_NAMES`; metres and degrees):

- :func:`walking_curves`: analytic gait curves, Fourier series fitted to
  textbook normal-gait sagittal angles (hip, knee, shoulder, elbow), left and
  right half a cycle apart;
- :func:`mocap_motion`: the sagittal angles of a real motion-capture take
  read from a BVH file (:func:`read_bvh`).

In both the position ``q0`` is not an independent curve: it follows from the
stance-leg kinematics so that the planted foot does not slide (see
:func:`position_from_angles`).  The walker's speed is then the speed the
legs produce, a constant mean plus the small oscillation of real gait.
"""

from __future__ import annotations

import math
import os

import numpy as np

from walkswap.errors import InputError
from walkswap.tracks.bvh import read_bvh

__all__ = [
    "PARAM_NAMES", "JOINT_NAMES", "SEGMENTS",
    "walking_curves", "mocap_motion", "read_bvh",
    "position_from_angles", "forward_kinematics", "stance_from_params",
    "footholds_from_joints", "dominant_period",
]

PARAM_NAMES = ("position", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
               "hip_l", "hip_r", "knee_l", "knee_r")
JOINT_NAMES = ("pelvis", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r",
               "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r",
               "neck", "head", "toe_l", "toe_r")

#: Segment lengths and offsets as fractions of the walker's height H
#: (docs/body-model.md, Winter after Dempster).
SEGMENTS = {
    "hip_half_width": 0.050,
    "thigh": 0.245,
    "shank": 0.246,
    "ankle_height": 0.039,
    "toe_forward": 0.110,
    "shoulder_above_pelvis": 0.818 - 0.530,
    "shoulder_half_width": 0.1295,
    "upper_arm": 0.186,
    "forearm": 0.146,
    "head_above_neck": 0.117,
}

_UP = np.array([0.0, 1.0, 0.0])

# --------------------------------------------------------------------------
# Normal-gait sagittal angles, degrees, every 5 % of the gait cycle starting
# at the same-side heel strike (after Winter, "Biomechanics and motor control
# of human movement", and Perry, "Gait analysis", rounded).  Hip: thigh from
# vertical, flexion +25 at heel strike, peak extension -10 at 55 %.  Knee: a
# loading-response peak of 16 at 15 %, a mid-stance minimum of 9.5 (kept
# above the textbook 5 so the shank keeps rolling over the planted foot and
# the walker's speed varies by +-25 %, not +-50 %) and the swing peak of 62
# at 75 %.
# Shoulder: the arm swings against the same-side leg, back at the same-side
# heel strike.  Elbow: flexes more while the arm is forward.
_PCT = np.arange(0, 100, 5) / 100.0
_GAIT_TABLE = {
    "hip": [25, 24, 21, 17, 13, 9, 5, 1, -3, -6, -9, -10, -7, -1, 6, 13, 19, 24, 26, 26],
    "knee": [3, 8, 13.5, 16, 15.5, 14, 12, 10.5, 9.5, 10, 13, 21, 33, 47, 58, 62, 58, 45, 27, 10],
    "shoulder": [-16, -15, -13, -10, -6, -2, 2, 6, 10, 13, 14, 14, 12, 8, 3, -2, -7, -11,
                 -14, -16],
    "elbow": [12, 12, 13, 15, 17, 20, 23, 26, 29, 30, 30, 29, 27, 24, 21, 18, 15, 13, 12, 12],
}
_N_HARMONICS = 6


def _fit_fourier(values, n_harmonics=_N_HARMONICS):
    """Least-squares Fourier coefficients (a0, a1, b1, a2, b2, ...) of a periodic table."""
    x = 2.0 * np.pi * _PCT
    cols = [np.ones_like(x)]
    for k in range(1, n_harmonics + 1):
        cols += [np.cos(k * x), np.sin(k * x)]
    coef, *_ = np.linalg.lstsq(np.stack(cols, axis=1), np.asarray(values, float), rcond=None)
    return coef


_GAIT_COEF = {name: _fit_fourier(vals) for name, vals in _GAIT_TABLE.items()}


def _eval_fourier(coef, cycles):
    x = 2.0 * np.pi * np.asarray(cycles, float)
    out = np.full(x.shape, coef[0])
    for k in range(1, (len(coef) - 1) // 2 + 1):
        out += coef[2 * k - 1] * np.cos(k * x) + coef[2 * k] * np.sin(k * x)
    return out


def _check_positive(value, name):
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: expected a positive number, got {value!r}")
    return value


def _check_height(height_m):
    h = _check_positive(height_m, "height_m")
    if not 0.3 < h < 3.0:
        raise ValueError(f"height_m: {h} m is not a plausible body height")
    return h


# --------------------------------------------------------------------------
# kinematics (docs/body-model.md)

def _leg_offsets(hip_deg, knee_deg, height_m):
    """Forward and downward reach of a leg from its hip joint, metres."""
    h = np.radians(hip_deg)
    s = np.radians(np.asarray(hip_deg) - np.asarray(knee_deg))
    t, k = SEGMENTS["thigh"] * height_m, SEGMENTS["shank"] * height_m
    return t * np.sin(h) + k * np.sin(s), t * np.cos(h) + k * np.cos(s)


def position_from_angles(angles, *, height_m, q_start=0.0):
    """Body position along the walk that keeps the stance foot planted.

    The stance leg at each sample is the one reaching lower (the rule of
    docs/body-model.md).  While a leg stands, its ankle must not move over
    the ground, so ``q0 + forward_reach(stance leg)`` is constant; ``q0`` is
    accumulated sample by sample with the stance leg of the later sample.
    With this rule the stance ankle of *every* sample sits exactly on its
    foothold; sample finely (several samples per frame) so that the switch
    between the legs happens close to where the ankles are level.

    Parameters
    ----------
    angles : (M, 8) array_like
        Parameters q1..q8 in degrees (shoulders, elbows, hips, knees), on a
        regular time grid.
    height_m : float
        Body height H in metres.
    q_start : float
        Position at the first sample, metres.

    Returns
    -------
    (M,) ndarray
        Position q0 in metres.
    """
    a = np.asarray(angles, dtype=float)
    if a.ndim != 2 or a.shape[1] != 8:
        raise ValueError(f"angles: expected shape (M, 8), got {a.shape}")
    height_m = _check_height(height_m)
    fwd_l, down_l = _leg_offsets(a[:, 4], a[:, 6], height_m)
    fwd_r, down_r = _leg_offsets(a[:, 5], a[:, 7], height_m)
    left = down_l >= down_r
    fwd = np.where(left, fwd_l, fwd_r)
    fwd_prev = np.where(left[1:], fwd_l[:-1], fwd_r[:-1])
    steps = -(fwd[1:] - fwd_prev)
    return q_start + np.concatenate([[0.0], np.cumsum(steps)])


def stance_from_params(params, *, height_m) -> tuple:
    """Stance leg per frame, ``"left"`` or ``"right"`` (the lower ankle).

    Parameters
    ----------
    params : (N, 9) array_like
        The nine parameters per frame (metres, degrees).
    height_m : float
        Body height H in metres.
    """
    p = _check_params(params)
    height_m = _check_height(height_m)
    _, down_l = _leg_offsets(p[:, 5], p[:, 7], height_m)
    _, down_r = _leg_offsets(p[:, 6], p[:, 8], height_m)
    return tuple("left" if dl >= dr else "right" for dl, dr in zip(down_l, down_r))


def _check_params(params):
    p = np.asarray(params, dtype=float)
    if p.ndim != 2 or p.shape[1] != 9:
        raise ValueError(f"params: expected shape (N, 9), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("params: contains non-finite values")
    return p


def forward_kinematics(params, *, height_m, walk) -> dict:
    """World joint positions of the body model of docs/body-model.md.

    Parameters
    ----------
    params : (N, 9) array_like
        The nine parameters per frame (metres, degrees).
    height_m : float
        Body height H in metres.
    walk : walkswap.camera.WalkLine
        The walking line (``origin``, ``forward``, ``left``).

    Returns
    -------
    dict of str to (N, 3) ndarray
        World metres for every name in :data:`JOINT_NAMES` (the body-model
        joints plus ``toe_l`` and ``toe_r``).
    """
    p = _check_params(params)
    H = _check_height(height_m)
    f = np.asarray(walk.forward, float)
    l = np.asarray(walk.left, float)
    u = _UP
    seg = SEGMENTS

    def d(theta_deg):
        th = np.radians(theta_deg)[:, None]
        return -np.cos(th) * u + np.sin(th) * f

    _, down_l = _leg_offsets(p[:, 5], p[:, 7], H)
    _, down_r = _leg_offsets(p[:, 6], p[:, 8], H)
    y_pelvis = seg["ankle_height"] * H + np.maximum(down_l, down_r)
    pelvis = np.asarray(walk.origin, float) + p[:, :1] * f + y_pelvis[:, None] * u
    j = {"pelvis": pelvis}
    for side, sign, hip_i, knee_i, sh_i, el_i in (("l", 1.0, 5, 7, 1, 3),
                                                   ("r", -1.0, 6, 8, 2, 4)):
        hip = pelvis + sign * seg["hip_half_width"] * H * l
        knee = hip + seg["thigh"] * H * d(p[:, hip_i])
        ankle = knee + seg["shank"] * H * d(p[:, hip_i] - p[:, knee_i])
        toe = ankle - seg["ankle_height"] * H * u + seg["toe_forward"] * H * f
        shoulder = (pelvis + seg["shoulder_above_pelvis"] * H * u
                    + sign * seg["shoulder_half_width"] * H * l)
        elbow = shoulder + seg["upper_arm"] * H * d(p[:, sh_i])
        wrist = elbow + seg["forearm"] * H * d(p[:, sh_i] + p[:, el_i])
        j.update({f"hip_{side}": hip, f"knee_{side}": knee, f"ankle_{side}": ankle,
                  f"toe_{side}": toe, f"shoulder_{side}": shoulder,
                  f"elbow_{side}": elbow, f"wrist_{side}": wrist})
    j["neck"] = 0.5 * (j["shoulder_l"] + j["shoulder_r"])
    j["head"] = j["neck"] + seg["head_above_neck"] * H * u
    return {name: j[name] for name in JOINT_NAMES}


def footholds_from_joints(joints3d, stance, frame_numbers) -> list:
    """Stance intervals and their ground points.

    Parameters
    ----------
    joints3d : dict of str to (N, 3) ndarray
        Needs ``ankle_l`` and ``ankle_r`` (world metres).
    stance : sequence of str, length N
        ``"left"`` / ``"right"`` per frame.
    frame_numbers : sequence of int, length N

    Returns
    -------
    list of dict
        One per stance interval, in time order: ``foot`` (``"left"`` /
        ``"right"``), ``frame_on`` and ``frame_off`` (first and last frame of
        the interval, inclusive; the first and last interval are cut by the
        shot), ``position`` ([x, y, z] world metres, the stance ankle's mean
        position dropped onto the ground, y = 0).
    """
    frames = list(frame_numbers)
    if not (len(frames) == len(stance) == len(joints3d["ankle_l"])):
        raise ValueError("joints3d, stance and frame_numbers must have the same length")
    out = []
    start = 0
    for i in range(1, len(frames) + 1):
        if i == len(frames) or stance[i] != stance[start]:
            foot = stance[start]
            ankle = joints3d["ankle_l" if foot == "left" else "ankle_r"][start:i]
            pos = ankle.mean(axis=0)
            pos[1] = 0.0
            out.append({"foot": foot, "frame_on": int(frames[start]),
                        "frame_off": int(frames[i - 1]),
                        "position": [float(v) for v in pos]})
            start = i
    return out


def dominant_period(signal, *, min_samples=2) -> float:
    """Period of a roughly periodic signal in samples, from its autocorrelation.

    The first autocorrelation peak after the first zero crossing that is at
    least 80 % of the highest one (not a multiple of the period), refined by a
    parabola through the peak and its neighbours.

    Parameters
    ----------
    signal : (M,) array_like
    min_samples : int
        Shortest period considered.

    Returns
    -------
    float
        The period in samples; NaN where no period is found.
    """
    x = np.asarray(signal, float)
    x = x - x.mean()
    n = len(x)
    if n < 4 or not np.any(x):
        return float("nan")
    ac = np.correlate(x, x, mode="full")[n - 1:]
    ac /= np.arange(n, 0, -1)  # unbiased, so later lags are not penalised
    ac /= ac[0]
    below = np.nonzero(ac < 0)[0]
    if len(below) == 0:
        return float("nan")
    lo = max(int(below[0]), min_samples)
    hi = int(n * 0.75)
    if hi <= lo + 1:
        return float("nan")
    seg = ac[lo:hi]
    peaks = [i for i in range(1, len(seg) - 1) if seg[i] >= seg[i - 1] and seg[i] > seg[i + 1]]
    if not peaks:
        return float("nan")
    # the first strong peak: later multiples of the period score about as high
    best = max(seg[i] for i in peaks)
    k = lo + next(i for i in peaks if seg[i] >= 0.8 * best)
    if 0 < k < n - 1:
        a, b, c = ac[k - 1], ac[k], ac[k + 1]
        den = a - 2 * b + c
        if den < 0:
            return float(k + 0.5 * (a - c) / den)
    return float(k)


# --------------------------------------------------------------------------
# analytic gait curves

_OVERSAMPLE = 16


def _curve_angles(cycles_l, scale, rng):
    """Angles q1..q8 (degrees) at gait phases ``cycles_l`` of the left leg."""
    jitter = {}
    for name in _GAIT_COEF:
        for side in "lr":
            if rng is None:
                jitter[name, side] = (1.0, 0.0, 0.0)
            else:
                # per-side amplitude, offset and phase: real gait is never
                # exactly symmetric
                jitter[name, side] = (float(rng.normal(1.0, 0.05)),
                                      float(rng.normal(0.0, 1.0)),
                                      float(rng.normal(0.0, 0.01)))

    def curve(name, side, cycles):
        gain, offset, dphase = jitter[name, side]
        coef = _GAIT_COEF[name]
        mean = coef[0]
        values = _eval_fourier(coef, cycles + dphase)
        if name == "hip":
            values = mean + (values - mean) * scale
        return mean + (values - mean) * gain + offset

    cycles_r = cycles_l + 0.5
    out = np.stack([curve("shoulder", "l", cycles_l), curve("shoulder", "r", cycles_r),
                    curve("elbow", "l", cycles_l), curve("elbow", "r", cycles_r),
                    curve("hip", "l", cycles_l), curve("hip", "r", cycles_r),
                    curve("knee", "l", cycles_l), curve("knee", "r", cycles_r)], axis=1)
    out[:, [2, 3, 6, 7]] = np.maximum(out[:, [2, 3, 6, 7]], 0.0)
    return out


def walking_curves(n_frames, *, fps, cadence_spm=110.0, stride_m=None, height_m,
                   phase=0.0, rng=None) -> np.ndarray:
    """The nine parameters of a normal straight walk from analytic gait curves.

    The angles are six-harmonic Fourier series fitted to textbook sagittal
    gait angles (hip +25/-10 deg, knee with a 16 deg loading-response peak
    and a 62 deg swing peak, shoulders +-15 deg against the same-side leg,
    elbows 12-30 deg); the right side runs half a cycle behind the left.
    The position q0 follows from the planted stance foot
    (:func:`position_from_angles`, on a grid 16 times finer than the frames),
    starting at 0 in the first frame.

    Parameters
    ----------
    n_frames : int
        Number of frames N.
    fps : float
        Frame rate.
    cadence_spm : float
        Steps per minute (one gait cycle is two steps).
    stride_m : float, optional
        Stride length (distance per gait cycle, two steps) in metres.  The
        hip swing is scaled to reach it; by default the textbook angles give
        a stride of about 0.68 H (1.19 m, 1.09 m/s at 110 steps/min for
        H = 1.75 m).
    height_m : float
        Body height H in metres.
    phase : float
        Gait phase of the left leg at the first frame, in cycles (0 = left
        heel strike).
    rng : numpy.random.Generator, optional
        Draws a small left/right asymmetry (amplitude, offset, phase per
        curve); ``None`` gives the exact textbook curves.

    Returns
    -------
    (N, 9) ndarray
        Parameters in :data:`PARAM_NAMES` order, metres and degrees.
    """
    n = int(n_frames)
    if n < 1:
        raise ValueError(f"n_frames: expected at least 1, got {n_frames!r}")
    fps = _check_positive(fps, "fps")
    cadence = _check_positive(cadence_spm, "cadence_spm")
    height_m = _check_height(height_m)
    phase = float(phase)
    cycles_per_s = cadence / 120.0
    m = (n - 1) * _OVERSAMPLE + 1
    t = np.arange(m) / (fps * _OVERSAMPLE)
    cycles = phase + t * cycles_per_s

    def build(scale, gen):
        angles = _curve_angles(cycles, scale, gen)
        return angles, position_from_angles(angles, height_m=height_m)

    scale = 1.0
    if stride_m is not None:
        stride = _check_positive(stride_m, "stride_m")
        seed = None if rng is None else int(rng.integers(2**63))
        # the stride is the mean advance per cycle over four whole cycles,
        # with the same asymmetry draw for every trial scale
        m_probe = int(round(4 / cycles_per_s * fps * _OVERSAMPLE)) + 1
        cyc_probe = phase + np.arange(m_probe) / (fps * _OVERSAMPLE) * cycles_per_s

        def stride_probe(s):
            gen = None if seed is None else np.random.default_rng(seed)
            a = _curve_angles(cyc_probe, s, gen)
            q = position_from_angles(a, height_m=height_m)
            return (q[-1] - q[0]) / ((m_probe - 1) / (fps * _OVERSAMPLE) * cycles_per_s)

        from scipy.optimize import brentq

        lo, hi = 0.2, 2.5
        f_lo, f_hi = stride_probe(lo) - stride, stride_probe(hi) - stride
        if f_lo > 0 or f_hi < 0:
            raise ValueError(f"stride_m: {stride} m is outside what the gait curves can "
                             f"reach for height {height_m} m "
                             f"({stride_probe(lo):.2f} to {stride_probe(hi):.2f} m)")
        scale = brentq(lambda s: stride_probe(s) - stride, lo, hi, xtol=1e-4)
        rng = None if seed is None else np.random.default_rng(seed)
    angles, q = build(scale, rng)
    params = np.concatenate([q[:, None], angles], axis=1)
    return params[::_OVERSAMPLE].copy()


# --------------------------------------------------------------------------
# BVH: read with walkswap.tracks.bvh.read_bvh (one reader for the project)

# CMU skeleton joint names for the body-model joints
_CMU = {"hip_l": "LeftUpLeg", "knee_l": "LeftLeg", "ankle_l": "LeftFoot",
        "hip_r": "RightUpLeg", "knee_r": "RightLeg", "ankle_r": "RightFoot",
        "shoulder_l": "LeftArm", "elbow_l": "LeftForeArm", "wrist_l": "LeftHand",
        "shoulder_r": "RightArm", "elbow_r": "RightForeArm", "wrist_r": "RightHand",
        "root": "Hips"}


def _sagittal_angle(vec, f):
    """Angle from vertical (down), forward positive, of vectors (F, 3) in the f-up plane."""
    return np.degrees(np.arctan2(vec @ f, -(vec @ _UP)))


def _mocap_angles(bvh):
    """Sagittal angles q1..q8 (F, 8) degrees, root ground track, walk direction, leg length."""
    missing = [v for v in _CMU.values() if v not in bvh.names]
    if missing:
        raise InputError(f"BVH skeleton lacks joint(s) {missing}; expected the CMU skeleton")
    pos = bvh.trajectories()
    P = {k: pos[v] for k, v in _CMU.items()}
    root = P["root"].copy()
    root[:, 1] = 0.0
    f = root[-1] - root[0]
    if np.linalg.norm(f) < 1e-6:
        raise InputError("BVH take does not move: no walking direction")
    f /= np.linalg.norm(f)
    ang = {}
    for s in "lr":
        ang[f"hip_{s}"] = _sagittal_angle(P[f"knee_{s}"] - P[f"hip_{s}"], f)
        shank = _sagittal_angle(P[f"ankle_{s}"] - P[f"knee_{s}"], f)
        ang[f"knee_{s}"] = np.maximum(ang[f"hip_{s}"] - shank, 0.0)
        ang[f"shoulder_{s}"] = _sagittal_angle(P[f"elbow_{s}"] - P[f"shoulder_{s}"], f)
        fore = _sagittal_angle(P[f"wrist_{s}"] - P[f"elbow_{s}"], f)
        ang[f"elbow_{s}"] = np.maximum(fore - ang[f"shoulder_{s}"], 0.0)
    angles = np.stack([ang[n] for n in PARAM_NAMES[1:]], axis=1)
    idx = {n: bvh.names.index(v) for n, v in _CMU.items()}
    leg = 0.5 * sum(np.linalg.norm(bvh.offsets[idx[f"knee_{s}"]])
                    + np.linalg.norm(bvh.offsets[idx[f"ankle_{s}"]]) for s in "lr")
    return angles, root, f, leg


def _loop_extension(angles, period):
    """Angles extended by repeating one whole gait cycle, and the loop's start.

    The cycle ``[a, a + P)`` whose end pose matches its start pose best is
    chosen; the remaining mismatch is spread linearly over the cycle, so the
    repetition is continuous.  Returns a function of fractional sample time.
    """
    F = len(angles)
    P = int(round(period))
    best, a_best = np.inf, 0
    for a in range(0, F - P):
        d0 = angles[a + P] - angles[a]
        v0 = (angles[min(a + P + 1, F - 1)] - angles[a + P]) - (angles[a + 1] - angles[a])
        cost = float(np.sum(d0**2) + 4.0 * np.sum(v0**2))
        if cost < best:
            best, a_best = cost, a
    a = a_best
    ramp = np.arange(P)[:, None] / P
    loop = angles[a:a + P] - ramp * (angles[a + P] - angles[a])

    def at(times):
        times = np.asarray(times, float)
        idx = np.floor(times).astype(int)
        frac = (times - idx)[:, None]

        def sample(k):
            k = np.asarray(k)
            direct = np.clip(k, 0, F - 1)
            looped = a + np.mod(k - a, P)
            src = np.where((k < a + P)[:, None], angles[direct], loop[looped - a])
            return src

        return sample(idx) * (1 - frac) + sample(idx + 1) * frac

    return at, a, P


def mocap_motion(bvh_path, *, fps, height_m, n_frames=None, start_s=0.0, cadence_spm=None,
                 position="stance") -> np.ndarray:
    """The nine parameters of a real walk read from a BVH take (CMU skeleton).

    Joint positions come from the BVH's own forward kinematics; each limb
    vector (thigh, shank, upper arm, forearm) is projected onto the plane of
    the mean walking direction and up, and its angle from vertical (forward
    positive) gives the parameters: knee = hip - shank angle, elbow =
    forearm - upper-arm angle (both clipped at 0).  The angles are
    interpolated linearly to the shot's frame times.

    A take shorter than the request is extended by repeating one whole gait
    cycle (period from the autocorrelation of the hip angles; the cycle
    whose end matches its start best, with the small mismatch spread over
    the cycle), so long shots stay continuous and periodic.

    Parameters
    ----------
    bvh_path : str or os.PathLike
        BVH file with the CMU joint names (LeftUpLeg, LeftLeg, LeftFoot,
        LeftArm, LeftForeArm, LeftHand and the Right ones, Hips as root).
    fps : float
        Frame rate of the shot.
    height_m : float
        Body height H; the take is scaled so that its leg length (thigh +
        shank offsets) equals 0.491 H.
    n_frames : int, optional
        Number of frames; by default as many as the take covers.
    start_s : float
        Time in the take of the first frame, seconds.
    cadence_spm : float, optional
        Play the take faster or slower to this cadence (steps per minute);
        by default the take's own.
    position : {"stance", "root"}
        ``"stance"`` (default): q0 from the planted stance foot (as
        :func:`walking_curves`, the feet do not slide).  ``"root"``: the
        take's own root displacement along the walking direction, scaled to
        ``height_m`` (the feet slide by the differences between the take's
        skeleton and the body model).

    Returns
    -------
    (N, 9) ndarray
        Parameters in :data:`PARAM_NAMES` order, metres and degrees; q0 is 0
        at the first frame.
    """
    fps = _check_positive(fps, "fps")
    height_m = _check_height(height_m)
    start_s = float(start_s)
    if not (math.isfinite(start_s) and start_s >= 0):
        raise ValueError(f"start_s: expected a non-negative number, got {start_s!r}")
    if position not in ("stance", "root"):
        raise ValueError(f"position: expected 'stance' or 'root', got {position!r}")
    bvh = read_bvh(bvh_path)
    angles, root, f, leg_units = _mocap_angles(bvh)
    dt = bvh.frame_time
    period = dominant_period(angles[:, 4] - angles[:, 5], min_samples=int(0.4 / dt))
    if not math.isfinite(period):
        raise InputError("no gait cycle found in the BVH take", path=os.fspath(bvh_path))
    natural_spm = 2.0 * 60.0 / (period * dt)
    rate = 1.0 if cadence_spm is None else _check_positive(cadence_spm, "cadence_spm") / natural_spm
    duration = (bvh.n_frames - 1) * dt
    if n_frames is None:
        n = int(math.floor((duration - start_s) / rate * fps + 1e-9)) + 1
        if start_s > duration:
            raise ValueError(f"start_s: {start_s} s is past the end of the take ({duration:.2f} s)")
    else:
        n = int(n_frames)
        if n < 1:
            raise ValueError(f"n_frames: expected at least 1, got {n_frames!r}")
    at, _, _ = _loop_extension(angles, period)
    scale = (SEGMENTS["thigh"] + SEGMENTS["shank"]) * height_m / leg_units
    if position == "root":
        take_t = (start_s + np.arange(n) * rate / fps) / dt
        if take_t[-1] > bvh.n_frames - 1:
            raise ValueError("position='root' needs the take to cover the shot: "
                             f"{n} frames at {fps} fps exceed {duration:.2f} s")
        a = at(take_t)
        along = (root @ f) * scale
        q = np.interp(take_t, np.arange(bvh.n_frames), along)
        q = q - q[0]
    else:
        m = (n - 1) * _OVERSAMPLE + 1
        take_t = (start_s + np.arange(m) * rate / (fps * _OVERSAMPLE)) / dt
        a_fine = at(take_t)
        q = position_from_angles(a_fine, height_m=height_m)[::_OVERSAMPLE]
        a = a_fine[::_OVERSAMPLE]
    return np.concatenate([q[:, None], a], axis=1)
