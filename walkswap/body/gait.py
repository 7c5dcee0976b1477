"""Walking constraints and walking functions (docs/design.md §5–§6).

Gait phase
----------
``phase`` is the gait phase in radians, ``2π`` per gait cycle (two steps),
with phase 0 at a left heel strike (the left thigh near its most forward
angle).  The legs are half a cycle apart and each arm swings in anti-phase
to the leg of its own side, so (:func:`limb_phase`):

=========  ==============
limb       phase
=========  ==============
leg_l      phase
leg_r      phase + π
arm_l      phase + π
arm_r      phase
=========  ==============

Periodic functions are ``offset + amplitude·cos(limb phase + shift)`` plus
optional higher harmonics; fitted shifts absorb a subject's timing.

Step plans
----------
A :class:`StepPlan` is the ordered list of footholds: which foot (0 = left,
1 = right, alternating), where along the walking line the ankle stands, and
from which frame to which frame it is planted.  Left/right identity comes
from this order alone, never from the image.  The next foothold lands before
the previous one lifts off: double support, about 10 % of a cycle at each
heel strike.  :meth:`StepPlan.solve` turns a plan and the pelvis positions
into the four leg angles: stance legs by inverse kinematics to their planted
ankles, swing legs by inverse kinematics to the swing-foot trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from walkswap.body.kinematics import leg_ik, pelvis_height
from walkswap.body.model import BodyModel

__all__ = ["GaitPeriod", "estimate_gait_period", "limb_phase", "arm_swing",
           "elbow_function", "PeriodicFit", "fit_periodic", "min_jerk",
           "swing_foot_trajectory", "Foothold", "StepPlan", "LegSolution",
           "DEFAULT_CLEARANCE", "DEFAULT_STANCE_KNEE_DEG"]

#: Default swing-foot clearance: ankle rise above the straight line between
#: footholds at mid-swing, as a fraction of the body height.
DEFAULT_CLEARANCE = 0.05

#: Default knee flexion of the stance leg (degrees), which sets the pelvis
#: height over a planted foot.
DEFAULT_STANCE_KNEE_DEG = 10.0


# -- gait period ---------------------------------------------------------------
class GaitPeriod(NamedTuple):
    """Result of :func:`estimate_gait_period`.

    Attributes
    ----------
    cycle_frames : float
        Full gait cycle (two steps: left heel strike to left heel strike) in
        frames; NaN when no period was found.
    confidence : float
        Normalised autocorrelation at the detected period, in [0, 1]
        (0 when none was found).
    """

    cycle_frames: float
    confidence: float

    @property
    def step_frames(self) -> float:
        """One step (heel strike to the other foot's heel strike), frames."""
        return self.cycle_frames / 2.0


def _masked_autocorrelation(x, mask):
    """Normalised autocorrelation over the pairs of valid samples, lags 0..n−1."""
    n = x.size
    nfft = 1 << int(math.ceil(math.log2(max(2 * n, 2))))
    xm = np.where(mask, x, 0.0)
    m = mask.astype(float)

    def corr(a, b):
        # Σ_t a[t] b[t + τ]
        return np.fft.irfft(np.conj(np.fft.rfft(a, nfft)) * np.fft.rfft(b, nfft), nfft)[:n]

    num = corr(xm, xm)
    ea = corr(xm * xm, m)
    eb = corr(m, xm * xm)
    pairs = np.rint(corr(m, m))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = num / np.sqrt(ea * eb)
    return np.where((ea > 0) & (eb > 0), r, 0.0), pairs


def _parabolic_peak(r, i):
    y0, y1, y2 = r[i - 1], r[i], r[i + 1]
    den = y0 - 2.0 * y1 + y2
    if den >= 0:
        return float(i), float(y1)
    off = 0.5 * (y0 - y2) / den
    off = float(np.clip(off, -0.5, 0.5))
    return i + off, float(y1 - 0.25 * (y0 - y2) * off)


def estimate_gait_period(signal, *, fps: float, min_period_s: float = 0.7,
                         max_period_s: float = 1.6, signal_kind: str = "width",
                         min_pairs: int = 8) -> GaitPeriod:
    """Gait cycle of a periodic per-frame measure.

    Parameters
    ----------
    signal : (N,) array_like
        One value per consecutive frame, NaN where there is no person.
    fps : float
        Frames per second.
    min_period_s, max_period_s : float
        Plausible range of the full gait CYCLE (seconds).
    signal_kind : {"width", "cycle"}
        ``"width"``: the signal repeats once per STEP (two oscillations per
        cycle), like the silhouette width (legs apart ↔ together); the step
        period is searched in half the cycle range and doubled.
        ``"cycle"``: it repeats once per cycle, like one knee angle.
    min_pairs : int
        Lags supported by fewer valid sample pairs are not considered.

    Returns
    -------
    GaitPeriod
        ``(cycle_frames, confidence)``; ``.step_frames`` is half the cycle.

    Notes
    -----
    Normalised autocorrelation over the pairs of finite samples (NaN frames
    drop out, they are not filled), the smallest-lag peak within 60 % of the
    best one in range (so that a multiple of the period is not taken for
    it), parabolic refinement, then a least-squares fit through the peaks at
    the period's multiples.
    """
    x = np.asarray(signal, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"signal: expected shape (N,), got {x.shape}")
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive number, got {fps!r}")
    if not (0 < min_period_s < max_period_s):
        raise ValueError(f"min_period_s, max_period_s: expected 0 < min < max, got "
                         f"{min_period_s!r}, {max_period_s!r}")
    if signal_kind not in ("width", "cycle"):
        raise ValueError(f"signal_kind: expected 'width' or 'cycle', got {signal_kind!r}")
    none = GaitPeriod(float("nan"), 0.0)
    mask = np.isfinite(x)
    if np.count_nonzero(mask) < 2 * min_pairs:
        return none
    x = np.where(mask, x - np.mean(x[mask]), 0.0)
    if not np.any(np.abs(x[mask]) > 0):
        return none
    r, pairs = _masked_autocorrelation(x, mask)
    per = 2.0 if signal_kind == "width" else 1.0
    lo = max(int(math.floor(min_period_s * fps / per)), 1)
    hi = int(math.ceil(max_period_s * fps / per))
    usable = np.nonzero(pairs >= min_pairs)[0]
    if usable.size == 0:
        return none
    hi = min(hi, int(usable.max()) - 1, x.size - 2)
    if hi <= lo:
        return none
    lags = np.arange(max(lo, 1), hi + 1)
    peaks = lags[(r[lags] >= r[lags - 1]) & (r[lags] >= r[lags + 1])
                 & (pairs[lags] >= min_pairs) & (r[lags] > 0)]
    if peaks.size == 0:
        return none
    best = r[peaks].max()
    first = int(peaks[np.nonzero(r[peaks] >= 0.6 * best)[0][0]])
    t0, r0 = _parabolic_peak(r, first)
    # refine with the peaks at multiples of the period
    num, den = t0, 1.0
    k = 2
    while True:
        centre = k * t0
        half = max(int(round(t0 / 4.0)), 1)
        a, b = int(round(centre)) - half, int(round(centre)) + half
        if b + 1 >= x.size or pairs[min(b + 1, x.size - 1)] < min_pairs:
            break
        window = np.arange(max(a, 1), b + 1)
        j = int(window[np.argmax(r[window])])
        if r[j] < 0.5 * r0 or not (r[j] >= r[j - 1] and r[j] >= r[j + 1]):
            break
        tj, _ = _parabolic_peak(r, j)
        num += k * tj
        den += k * k
        k += 1
    period = num / den
    return GaitPeriod(float(period * per), float(np.clip(r0, 0.0, 1.0)))


# -- periodic walking functions --------------------------------------------------
def limb_phase(phase, *, limb: str):
    """Phase of one limb from the gait phase (table in the module docstring).

    Parameters
    ----------
    phase : array_like
        Gait phase (radians).
    limb : {"leg_l", "leg_r", "arm_l", "arm_r"}
    """
    shifts = {"leg_l": 0.0, "leg_r": math.pi, "arm_l": math.pi, "arm_r": 0.0}
    if limb not in shifts:
        raise ValueError(f"limb: expected one of {sorted(shifts)}, got {limb!r}")
    return np.asarray(phase, dtype=float) + shifts[limb]


def _harmonic_sum(phase, harmonics):
    if harmonics is None:
        return 0.0
    h = np.asarray(harmonics, dtype=float)
    if h.ndim == 1 and h.size == 2:
        h = h[None]
    if h.ndim != 2 or h.shape[1] != 2:
        raise ValueError(f"harmonics: expected (cos_deg, sin_deg) pairs for harmonics "
                         f"2, 3, ..., got {harmonics!r}")
    total = 0.0
    for k, (c, s) in enumerate(h, start=2):
        total = total + c * np.cos(k * phase) + s * np.sin(k * phase)
    return total


def arm_swing(phase, *, amplitude_deg: float, offset_deg: float, phase_shift: float = 0.0,
              harmonics=None) -> np.ndarray:
    """Shoulder angle of the arm swing (degrees).

    ``offset + amplitude·cos(φ) + Σ_k (c_k cos kφ + s_k sin kφ)`` with
    ``φ = phase + phase_shift``.

    Parameters
    ----------
    phase : (N,) array_like
        The arm's phase (radians), ``limb_phase(gait_phase, limb="arm_l")``:
        anti-phase to the same-side leg.
    amplitude_deg, offset_deg : float
        First-harmonic amplitude and mean angle (degrees, forward positive).
    phase_shift : float
        Added to ``phase`` (radians).
    harmonics : sequence of (cos_deg, sin_deg), optional
        Coefficients of harmonics 2, 3, ... (degrees).

    Returns
    -------
    (N,) ndarray
        Smooth, ``2π``-periodic in ``phase``.
    """
    phi = np.asarray(phase, dtype=float) + phase_shift
    return offset_deg + amplitude_deg * np.cos(phi) + _harmonic_sum(phi, harmonics)


def elbow_function(phase, *, mean_deg: float, amplitude_deg: float, phase_shift: float = 0.0,
                   harmonics=None) -> np.ndarray:
    """Elbow flexion over the gait (degrees, ≥ 0).

    ``mean + amplitude·cos(phase + phase_shift)`` plus optional harmonics;
    the elbow flexes most as the arm swings forward, so pass the same arm
    phase as to :func:`arm_swing`.

    Raises
    ------
    ValueError
        If the function could become negative (``mean_deg`` smaller than the
        sum of the absolute amplitudes).
    """
    h = 0.0
    if harmonics is not None:
        pairs = np.asarray(harmonics, dtype=float).reshape(-1, 2)
        h = float(np.sum(np.hypot(pairs[:, 0], pairs[:, 1])))
    if mean_deg < abs(amplitude_deg) + h - 1e-12:
        raise ValueError(f"mean_deg: {mean_deg!r} is smaller than the swing "
                         f"{abs(amplitude_deg) + h:g}; elbow flexion must stay ≥ 0")
    phi = np.asarray(phase, dtype=float) + phase_shift
    return mean_deg + amplitude_deg * np.cos(phi) + _harmonic_sum(phi, harmonics)


@dataclass(frozen=True, eq=False)
class PeriodicFit:
    """A fitted periodic function ``offset + Σ_k (a_k cos kφ + b_k sin kφ)``.

    Attributes
    ----------
    offset : float
    coefficients : (H, 2) ndarray
        ``(a_k, b_k)`` for k = 1..H.
    residual_rms : float
        RMS of the fit residual over the finite samples.
    """

    offset: float
    coefficients: np.ndarray
    residual_rms: float

    @property
    def amplitude(self) -> float:
        """First-harmonic amplitude."""
        return float(np.hypot(*self.coefficients[0]))

    @property
    def phase_shift(self) -> float:
        """Shift ``s`` with first harmonic ``amplitude·cos(φ + s)`` (radians)."""
        a, b = self.coefficients[0]
        return float(math.atan2(-b, a))

    def arm_swing_kwargs(self) -> dict:
        """Keyword arguments reproducing this fit with :func:`arm_swing`."""
        s = self.phase_shift
        harm = []
        for k, (a, b) in enumerate(self.coefficients[1:], start=2):
            # a cos kφ + b sin kφ with φ = ψ − s, ψ = phase + s
            c, sn = math.cos(k * s), math.sin(k * s)
            harm.append((a * c - b * sn, a * sn + b * c))
        return {"amplitude_deg": self.amplitude, "offset_deg": self.offset,
                "phase_shift": s, "harmonics": harm or None}

    def __call__(self, phase) -> np.ndarray:
        phi = np.asarray(phase, dtype=float)
        out = np.full(phi.shape, self.offset)
        for k, (a, b) in enumerate(self.coefficients, start=1):
            out = out + a * np.cos(k * phi) + b * np.sin(k * phi)
        return out


def fit_periodic(phase, values, *, harmonics: int = 1) -> PeriodicFit:
    """Least-squares periodic fit of ``values`` against ``phase``; NaNs skipped.

    Parameters
    ----------
    phase, values : (N,) array_like
    harmonics : int
        Number of harmonics (1 or more).
    """
    phi = np.asarray(phase, dtype=float)
    v = np.asarray(values, dtype=float)
    if phi.shape != v.shape or phi.ndim != 1:
        raise ValueError(f"phase, values: expected two (N,) arrays, got {phi.shape}, {v.shape}")
    if int(harmonics) < 1:
        raise ValueError(f"harmonics: expected ≥ 1, got {harmonics!r}")
    ok = np.isfinite(phi) & np.isfinite(v)
    nh = int(harmonics)
    if np.count_nonzero(ok) < 2 * nh + 1:
        raise ValueError(f"values: {np.count_nonzero(ok)} finite samples cannot fit "
                         f"{nh} harmonic(s)")
    cols = [np.ones(np.count_nonzero(ok))]
    for k in range(1, nh + 1):
        cols += [np.cos(k * phi[ok]), np.sin(k * phi[ok])]
    a = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(a, v[ok], rcond=None)
    res = v[ok] - a @ coef
    return PeriodicFit(offset=float(coef[0]), coefficients=coef[1:].reshape(nh, 2),
                       residual_rms=float(np.sqrt(np.mean(res * res))))


# -- swing foot --------------------------------------------------------------------
def min_jerk(t) -> np.ndarray:
    """Minimum-jerk profile ``10t³ − 15t⁴ + 6t⁵`` (0→1, zero velocity and
    acceleration at both ends)."""
    t = np.asarray(t, dtype=float)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def _swing(t, start, end, clearance):
    s = min_jerk(t)
    bump = 16.0 * (t * (1.0 - t)) ** 2
    fwd = start[..., 0] + (end[..., 0] - start[..., 0]) * s
    up = start[..., 1] + (end[..., 1] - start[..., 1]) * s + clearance * bump
    return np.stack([fwd, up], axis=-1)


def swing_foot_trajectory(t, start, end, *, clearance_m: float) -> np.ndarray:
    """Ankle path of a swing foot between two footholds, sagittal coordinates.

    Parameters
    ----------
    t : (M,) array_like
        Normalised swing time in [0, 1] (0 = toe-off, 1 = heel strike).
    start, end : (2,) or (M, 2) array_like
        Ankle (forward, height) at lift-off and at landing (m).
    clearance_m : float
        Rise above the straight start–end line at mid-swing (m, ≥ 0).

    Returns
    -------
    (M, 2) ndarray
        Forward position along the minimum-jerk profile; height along the same
        profile plus ``clearance·16 t²(1 − t)²``.  Position, velocity (and the
        forward acceleration) are zero-velocity at both ends, so the foot
        leaves and lands without a jump.
    """
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1:
        raise ValueError(f"t: expected shape (M,), got {tt.shape}")
    if np.any(~np.isfinite(tt)) or np.any((tt < 0) | (tt > 1)):
        raise ValueError("t: expected values in [0, 1]")
    a = np.asarray(start, dtype=float)
    b = np.asarray(end, dtype=float)
    for name, v in (("start", a), ("end", b)):
        if v.shape not in ((2,), (tt.size, 2)):
            raise ValueError(f"{name}: expected shape (2,) or ({tt.size}, 2), got {v.shape}")
    if not (math.isfinite(clearance_m) and clearance_m >= 0):
        raise ValueError(f"clearance_m: expected a non-negative number, got {clearance_m!r}")
    return _swing(tt, a, b, clearance_m)


# -- step plans --------------------------------------------------------------------
@dataclass(frozen=True)
class Foothold:
    """One planted foot.

    Attributes
    ----------
    foot : int
        0 = left, 1 = right.
    position : float
        Forward position of the planted ankle along the walking line (m).
    frame_on, frame_off : float
        Heel strike and lift-off (plate frame numbers, may be fractional).
    """

    foot: int
    position: float
    frame_on: float
    frame_off: float

    def __post_init__(self):
        if self.foot not in (0, 1):
            raise ValueError(f"foot: expected 0 (left) or 1 (right), got {self.foot!r}")
        for name in ("position", "frame_on", "frame_off"):
            v = getattr(self, name)
            if not math.isfinite(float(v)):
                raise ValueError(f"{name}: expected a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.frame_off < self.frame_on:
            raise ValueError(f"frame_off: {self.frame_off} is before frame_on {self.frame_on}")


class LegSolution(NamedTuple):
    """Result of :meth:`StepPlan.solve` for N frames.

    Attributes
    ----------
    angles : (N, 4) ndarray
        ``hip_l, hip_r, knee_l, knee_r`` in degrees (parameters q5..q8).
    pelvis_height : (N,) ndarray
        Pelvis height the plan asked for (m); forward kinematics of the angles
        reproduces it wherever a foot could reach the floor.
    stance : (N,) ndarray of int
        Stance leg by the pelvis height rule (0 = left, 1 = right).
    planted : (N, 2) bool ndarray
        Whether each foot (left, right) is planted at the frame.
    reachable : (N, 2) bool ndarray
        False where a leg could not reach its ankle target (it is then fully
        extended towards it): typically the end of a swing, where the real
        leg is straight too.
    shortfall : (N, 2) ndarray
        How far (m) the target lies beyond the extended leg (0 if reached).
    """

    angles: np.ndarray
    pelvis_height: np.ndarray
    stance: np.ndarray
    planted: np.ndarray
    reachable: np.ndarray
    shortfall: np.ndarray


@dataclass(frozen=True, eq=False)
class StepPlan:
    """Footholds in walking order.

    Parameters
    ----------
    footholds : sequence of Foothold
        At least two, alternating feet, increasing ``frame_on``; a foot lands
        again only after it lifted off.
    """

    footholds: tuple

    def __post_init__(self):
        fh = tuple(self.footholds)
        if len(fh) < 2:
            raise ValueError(f"footholds: expected at least 2, got {len(fh)}")
        for i, h in enumerate(fh):
            if not isinstance(h, Foothold):
                raise TypeError(f"footholds[{i}]: expected a Foothold, got {type(h).__name__}")
        for i in range(1, len(fh)):
            if fh[i].foot == fh[i - 1].foot:
                raise ValueError(f"footholds[{i}]: feet must alternate (left/right identity "
                                 "follows from the step order)")
            if not fh[i].frame_on > fh[i - 1].frame_on:
                raise ValueError(f"footholds[{i}]: frame_on must increase")
            if i >= 2 and not fh[i].frame_on > fh[i - 2].frame_off:
                raise ValueError(f"footholds[{i}]: foot {fh[i].foot} lands at frame "
                                 f"{fh[i].frame_on} before it lifted off at "
                                 f"{fh[i - 2].frame_off}")
        object.__setattr__(self, "footholds", fh)

    @classmethod
    def regular(cls, *, first_foot: int, first_position: float, step_length: float,
                first_frame_on: float, cycle_frames: float, n_steps: int,
                double_support: float = 0.1) -> "StepPlan":
        """Evenly spaced steps.

        Parameters
        ----------
        first_foot : int
            0 = left, 1 = right.
        first_position : float
            Forward position of the first foothold (m).
        step_length : float
            Distance between consecutive footholds (m; half a stride).
        first_frame_on : float
        cycle_frames : float
            Gait cycle (two steps) in frames.
        n_steps : int
            Number of footholds (≥ 2).
        double_support : float
            Fraction of the cycle both feet are down after each heel strike
            (so each foot stands for ``0.5 + double_support`` of a cycle).
        """
        if not (cycle_frames > 0):
            raise ValueError(f"cycle_frames: expected a positive number, got {cycle_frames!r}")
        if not (0.0 <= double_support < 0.5):
            raise ValueError(f"double_support: expected 0 <= fraction < 0.5, got "
                             f"{double_support!r}")
        step = cycle_frames / 2.0
        stance = (0.5 + double_support) * cycle_frames
        return cls(tuple(
            Foothold(foot=(first_foot + i) % 2, position=first_position + i * step_length,
                     frame_on=first_frame_on + i * step,
                     frame_off=first_frame_on + i * step + stance)
            for i in range(int(n_steps))))

    def to_dict(self) -> list:
        """JSON-ready list of ``{foot, position_m, frame_on, frame_off}``."""
        return [{"foot": "left" if h.foot == 0 else "right", "position_m": h.position,
                 "frame_on": h.frame_on, "frame_off": h.frame_off} for h in self.footholds]

    @classmethod
    def from_dict(cls, items) -> "StepPlan":
        """Inverse of :meth:`to_dict`."""
        names = {"left": 0, "right": 1}
        out = []
        for i, d in enumerate(items):
            try:
                out.append(Foothold(foot=names[d["foot"]], position=d["position_m"],
                                    frame_on=d["frame_on"], frame_off=d["frame_off"]))
            except (KeyError, TypeError) as exc:
                raise ValueError(f"footholds[{i}]: expected foot ('left'/'right'), "
                                 f"position_m, frame_on, frame_off ({exc})") from None
        return cls(tuple(out))

    # -- solving -------------------------------------------------------------------
    def _extended(self):
        """The plan with two extrapolated footholds at each end, so that
        frames just outside it still see walking feet."""
        fh = self.footholds
        pos = np.array([h.position for h in fh])
        on = np.array([h.frame_on for h in fh])
        stand = float(np.mean([h.frame_off - h.frame_on for h in fh]))
        step = float(np.mean(np.diff(pos)))
        dt = float(np.mean(np.diff(on)))
        # a foot must lift off before it lands again
        stand = min(stand, 2.0 * dt - 1e-6)
        before = [Foothold(foot=(fh[0].foot + j) % 2, position=fh[0].position - j * step,
                           frame_on=fh[0].frame_on - j * dt,
                           frame_off=fh[0].frame_on - j * dt + stand) for j in (2, 1)]
        after = [Foothold(foot=(fh[-1].foot + j) % 2, position=fh[-1].position + j * step,
                          frame_on=fh[-1].frame_on + j * dt,
                          frame_off=fh[-1].frame_on + j * dt + stand) for j in (1, 2)]
        return before + list(fh) + after

    def _foot_states(self, frames):
        """Per foot, at each frame: the current and next foothold and the
        phase (support, swing, or holding beyond the extended plan)."""
        ext = self._extended()
        states = []
        for foot in (0, 1):
            hs = [h for h in ext if h.foot == foot]
            on = np.array([h.frame_on for h in hs])
            off = np.array([h.frame_off for h in hs])
            x = np.array([h.position for h in hs])
            n = len(hs)
            idx = np.searchsorted(on, frames, side="right") - 1
            i = np.clip(idx, 0, n - 1)
            j = np.clip(idx + 1, 0, n - 1)
            hold = (idx < 0) | ((idx == n - 1) & (frames > off[n - 1]))
            support = ~hold & (frames <= off[i])
            swing = ~hold & ~support
            span = on[j] - off[i]
            with np.errstate(invalid="ignore", divide="ignore"):
                tau = np.clip((frames - off[i]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
            states.append({"support": support, "swing": swing, "hold": hold,
                           "x": np.where(idx < 0, x[0], x[i]), "x_next": x[j],
                           "on": on[i], "off": off[i], "on_next": on[j], "tau": tau})
        return states

    def solve(self, body: BodyModel, pelvis_positions, frames, *,
              stance_knee_deg: float = DEFAULT_STANCE_KNEE_DEG,
              clearance_m: float | None = None) -> LegSolution:
        """Leg angles from the plan and the pelvis positions.

        Parameters
        ----------
        body : BodyModel
        pelvis_positions : (N,) array_like
            Parameter q0 per frame (m along the walking line).
        frames : (N,) array_like
            Frame numbers (the plan's numbering), increasing.
        stance_knee_deg : float
            Knee flexion of a lone stance leg; with the hip's forward offset
            from the planted ankle it sets the pelvis height (the pelvis
            vaults over the stance foot on an arc).
        clearance_m : float, optional
            Swing-foot clearance (m); default ``DEFAULT_CLEARANCE · H``.

        Returns
        -------
        LegSolution

        Notes
        -----
        - Single support: pelvis height ``ankle_height + sqrt(D0² − dx²)``,
          D0 the hip–ankle distance at ``stance_knee_deg``, dx the hip's
          forward offset from the planted ankle.
        - Late single support: the height bends smoothly (minimum jerk, over
          the swing) from the stance arc to the arc the landing leg needs at
          its heel strike; double support follows the leading leg's arc.  So
          the height is continuous across heel strikes and lift-offs and the
          landing leg reaches its foothold.
        - A planted leg farther than D0 from its ankle rolls the foot over
          the toe (``toe_forward`` ahead of the ankle, on the floor): the
          heel rises just enough to keep the hip–ankle distance at D0.  The
          swing starts where that roll left the ankle at lift-off and ends
          flat on the next foothold, so the ankle path is continuous.
        - Frames outside the plan see two extrapolated footholds at each
          end; beyond those a foot stays at its last foothold without bearing
          weight.
        """
        if not isinstance(body, BodyModel):
            raise TypeError(f"body: expected a BodyModel, got {type(body).__name__}")
        q0 = np.asarray(pelvis_positions, dtype=float)
        fr = np.asarray(frames, dtype=float)
        if q0.ndim != 1 or fr.shape != q0.shape:
            raise ValueError(f"pelvis_positions, frames: expected two (N,) arrays, got "
                             f"{q0.shape} and {fr.shape}")
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(fr))):
            raise ValueError("pelvis_positions, frames: expected finite values")
        if fr.size > 1 and not np.all(np.diff(fr) > 0):
            raise ValueError("frames: expected increasing frame numbers")
        if not (0.0 <= stance_knee_deg < 90.0):
            raise ValueError(f"stance_knee_deg: expected 0 to 90, got {stance_knee_deg!r}")
        clearance = DEFAULT_CLEARANCE * body.height_m if clearance_m is None else clearance_m
        if not (math.isfinite(clearance) and clearance >= 0):
            raise ValueError(f"clearance_m: expected a non-negative number, got {clearance_m!r}")
        l1, l2 = body.thigh_length, body.shank_length
        kappa = math.radians(stance_knee_deg)
        reach = math.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(kappa))
        ground = body.ankle_height

        def arc_height(q, x):
            dx = q - x
            return ground + np.sqrt(np.maximum(reach * reach - dx * dx, 0.0))

        def q_at(frm):
            # the pelvis track, extended linearly for extrapolated footholds
            if fr.size == 1:
                return np.full(np.shape(frm), q0[0])
            inside = np.interp(frm, fr, q0)
            lo = q0[0] + (frm - fr[0]) * (q0[1] - q0[0]) / (fr[1] - fr[0])
            hi = q0[-1] + (frm - fr[-1]) * (q0[-1] - q0[-2]) / (fr[-1] - fr[-2])
            return np.where(frm < fr[0], lo, np.where(frm > fr[-1], hi, inside))

        def pelvis_at(q, frm, st):
            sup_l, sup_r = st[0]["support"], st[1]["support"]
            height = np.full(q.shape, np.nan)
            # double support: the leading (last landed) leg's arc
            lead_l = st[0]["on"] > st[1]["on"]
            both = sup_l & sup_r
            height = np.where(both, arc_height(q, np.where(lead_l, st[0]["x"], st[1]["x"])),
                              height)
            # single support: the stance arc, bent smoothly towards the arc the
            # landing leg will need at its heel strike
            for s, o, only in ((st[0], st[1], sup_l & ~sup_r), (st[1], st[0], sup_r & ~sup_l)):
                if not np.any(only):
                    continue
                t_a, t_b = o["off"], o["on_next"]
                q_b = q_at(t_b)
                gap = arc_height(q_b, s["x"]) - arc_height(q_b, o["x_next"])
                span = t_b - t_a
                with np.errstate(invalid="ignore", divide="ignore"):
                    ramp = min_jerk(np.clip((frm - t_a) / np.where(span > 0, span, 1.0),
                                            0.0, 1.0))
                height = np.where(only, arc_height(q, s["x"]) - gap * ramp, height)
            return height

        def planted_ankle(hip, x):
            """Ankle of a foot planted at x, rolled over the toe if the hip is
            farther than D0 from the flat-foot ankle."""
            flat = np.stack([x, np.full(x.shape, ground)], axis=-1)
            toe = np.stack([x + body.toe_forward, np.zeros(x.shape)], axis=-1)
            r_f = math.hypot(body.toe_forward, ground)
            d_flat = np.linalg.norm(hip - flat, axis=-1)
            # circle (toe, r_f) ∩ circle (hip, D0): the lower intersection
            v = hip - toe
            d = np.maximum(np.linalg.norm(v, axis=-1), 1e-12)
            a = (r_f * r_f - reach * reach + d * d) / (2.0 * d)
            hh = np.sqrt(np.maximum(r_f * r_f - a * a, 0.0))
            e = v / d[:, None]
            perp = np.stack([e[:, 1], -e[:, 0]], axis=-1)
            base = toe + a[:, None] * e
            cand = np.stack([base + hh[:, None] * perp, base - hh[:, None] * perp], axis=1)
            # the heel rolls up and forward over the toe: the point behind the toe,
            # above the floor, nearest the flat position
            dist_flat = np.linalg.norm(cand - flat[:, None], axis=-1)
            pick = np.argmin(np.where(cand[..., 1] >= ground - 1e-9, dist_flat, np.inf), axis=1)
            rolled = cand[np.arange(len(x)), pick]
            # out of reach even on the toe: the heel points straight at the hip
            far = np.abs(a) > r_f
            rolled = np.where(far[:, None], toe + r_f * e, rolled)
            return np.where((d_flat > reach)[:, None], rolled, flat)

        st = self._foot_states(fr)
        height = pelvis_at(q0, fr, st)
        gap = ~np.isfinite(height)
        if np.all(gap):
            height = np.full(q0.shape, ground + reach)
        elif np.any(gap):
            height[gap] = np.interp(fr[gap], fr[~gap], height[~gap])
        hip = np.stack([q0, height], axis=-1)

        targets = []
        for foot in (0, 1):
            s = st[foot]
            target = planted_ankle(hip, s["x"])
            sw = s["swing"]
            if np.any(sw):
                # where the rolled foot left the floor: hip and pelvis at lift-off
                off = s["off"][sw]
                q_off = q_at(off)
                st_off = self._foot_states(off)
                h_off = pelvis_at(q_off, off, st_off)
                h_off = np.where(np.isfinite(h_off), h_off, np.interp(off, fr, height))
                start = planted_ankle(np.stack([q_off, h_off], axis=-1), s["x"][sw])
                end = np.stack([s["x_next"][sw], np.full(off.shape, ground)], axis=-1)
                target[sw] = _swing(s["tau"][sw], start, end, clearance)
            targets.append(target)
        ik_l = leg_ik(body, hip, targets[0])
        ik_r = leg_ik(body, hip, targets[1])
        angles = np.stack([ik_l.hip, ik_r.hip, ik_l.knee, ik_r.knee], axis=1)
        _h, stance = pelvis_height(body, angles[:, 0:2], angles[:, 2:4])
        planted = np.stack([~st[0]["swing"], ~st[1]["swing"]], axis=1)
        reachable = np.stack([ik_l.reachable, ik_r.reachable], axis=1)
        shortfall = np.stack([np.linalg.norm(t - hip, axis=-1) - (l1 + l2) for t in targets],
                             axis=1)
        return LegSolution(angles=angles, pelvis_height=height, stance=stance.astype(int),
                           planted=planted, reachable=reachable,
                           shortfall=np.maximum(shortfall, 0.0))

    def leg_angles(self, body: BodyModel, pelvis_positions, frames, **kwargs) -> np.ndarray:
        """``(N, 4)`` ``hip_l, hip_r, knee_l, knee_r`` (degrees); see :meth:`solve`."""
        return self.solve(body, pelvis_positions, frames, **kwargs).angles
