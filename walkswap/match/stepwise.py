"""Stepwise model matching (Kusachi 1997, thesis §3.6; docs/design.md §6).

The full search space — nine parameters in each of N frames — is split into
partial search spaces searched one after another, in the order in which the
parameters determine each other:

1. **Body position** ``q0`` per frame, from the torso and head against the
   matte (1-D searches), smoothed over the sequence into a near
   constant-speed curve; the **gait period** from the oscillation of the
   legs' silhouette width.
2. **Legs**: footholds and step timing.  Planted feet show in the matte as
   ground contact that stays put; the footholds found there (regularised
   to a constant step length) are refined against the silhouette.  Given
   the pelvis position and a planted foot, the stance leg follows by
   two-link inverse kinematics; the swing foot follows the swing-foot
   position function from its last foothold to its next.  Left and right
   follow from the alternation of the footholds, never from the image, so
   the legs crossing cannot swap them.  The pelvis's within-step speed
   change (a harmonic at the step frequency) is fitted with the legs.
   2a. **Body**: the trunk's lean (and, optionally, the proportions) over
   the whole sequence with that leg plan; then step 2 again for that body.
3. **Shoulders**: amplitude, offset and lag of the periodic arm swing, tied
   to the gait phase (anti-phase to the leg of the same side), fitted over
   the whole sequence; then each side's own amplitude and offset.
4. **Elbows**: mean flexion and swing amplitude (shared and per side), lag
   and a second harmonic, likewise; then shoulders and elbows once more
   jointly, because the silhouette trades one against the other.
5. **Local refinement** (optional): per frame, the stance knee, the swing
   leg and each arm (hip/knee and shoulder/elbow searched jointly) within
   small ranges, with the full energy (matching term plus the smoothness
   term of docs/design.md §4), the planted foot kept on its foothold; then each
   elbow's path over the sequence: the exact optimum of the same two terms
   over all flexions, by dynamic programming, pulled towards the elbow
   walking function (which decides where the forearm is hidden).

Every step counts its silhouette evaluations (:attr:`MatchResult.evaluations`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from walkswap.body.gait import estimate_gait_period, min_jerk
from walkswap.body.kinematics import leg_ik
from walkswap.body.model import PARAM_NAMES, BodyModel
from walkswap.body.raster import SilhouetteRasterizer
from walkswap.match.base import API_VERSION, MatchProblem, MatchResult
from walkswap.options import Option, validate_options
from walkswap.match.smooth import best_path, cutoff_to_lambda, robust_whittaker, whittaker

__all__ = ["StepwiseMatcher", "LegPlan", "plan_legs"]

P = {name: i for i, name in enumerate(PARAM_NAMES)}
LEFT, RIGHT = 0, 1
#: Smallest elbow flexion of a walking arm (deg).
ELBOW_MIN_DEG = 8.0
#: Elbow flexions tried per frame by the refinement's whole-sequence elbow
#: paths (degrees): walking elbows stay within the minimum and about 90°.
ELBOW_PATH_VALUES = np.arange(ELBOW_MIN_DEG, 88.0 + 1e-9, 4.0)
#: Pull of the elbow paths towards the elbow walking function (step 4):
#: energy (units of the matte's area) per squared degree away from it, per
#: frame (30° off costs 0.027).  Where the forearm shows, the energy changes
#: by about 0.05-0.1 over the flexions and outweighs it; where the forearm
#: lies inside the torso's silhouette the energy is flat and the pull
#: decides (docs/matching.md).
ELBOW_PATH_PULL = 3.0e-5
FOOT_NAMES = ("left", "right")
#: The proportions step 2a fits (walkswap.body.model.PROPORTION_NAMES).
FITTED_PROPORTIONS = ("leg", "thigh_share", "torso", "shoulder_width", "hip_width", "arm",
                      "upper_arm_share")
#: Where between the pelvis (0) and the shoulder line (1) the position step's
#: upright torso-and-head fit pins a leaning trunk.
LEAN_POSITION_SHARE = 0.6


# -- the leg plan: footholds, timing, swing-foot position function -------------

@dataclass
class LegPlan:
    """Footholds and contact times of a walk (sagittal coordinates).

    Attributes
    ----------
    positions : (K,) ndarray
        Forward position of each foothold's ankle along the walking line (m).
    feet : (K,) ndarray of int
        0 (left) or 1 (right), alternating.
    t_on : (K,) ndarray
        Frame (fractional, plate numbering) at which each foot lands.
    clearance : float
        Peak height of the swing ankle above its planted height (m).
    peak : float
        When in the swing (0..1) the ankle is highest.
    warp : float
        Time warp of the forward travel: ``progress = min_jerk(s ** warp)``;
        above 1 the foot leaves slowly and arrives fast.
    lift : float
        Shape of the lift: the height follows ``sin(...) ** lift`` on each
        side of the peak; 2 leaves and lands gently, 1 steeply.
    """

    positions: np.ndarray
    feet: np.ndarray
    t_on: np.ndarray
    clearance: float
    peak: float = 0.35
    warp: float = 1.0
    lift: float = 2.0

    def stance_index(self, t) -> np.ndarray:
        """Index of the foothold in stance at frames ``t`` (N,)."""
        return np.clip(np.searchsorted(self.t_on, t, side="right") - 1, 0,
                       len(self.t_on) - 2)

    def footholds(self, frames) -> list[dict]:
        """Footholds as dicts for the tracks file (frames inside the shot)."""
        out = []
        f0, f1 = int(frames[0]), int(frames[-1])
        for k in range(len(self.positions)):
            on = self.t_on[k]
            off = self.t_on[k + 1] if k + 1 < len(self.t_on) else np.inf
            if off < f0 or on > f1:
                continue
            out.append({"foot": FOOT_NAMES[int(self.feet[k])],
                        "frame_on": int(max(math.ceil(on), f0)),
                        "frame_off": int(min(math.floor(off), f1)) if np.isfinite(off) else f1,
                        "position": float(self.positions[k])})
        return out


def swing_ankle(plan: LegPlan, t, ankle_h: float) -> tuple[np.ndarray, np.ndarray]:
    """Sagittal position (forward, height) of the swing ankle at frames ``t``.

    The swing foot of stance interval k travels from foothold k−1 to
    foothold k+1 while foot k is planted: minimum-jerk along the line (with
    the plan's time warp), and a lift that rises after toe-off and lowers
    onto the next foothold, highest at the plan's ``peak`` of the swing.
    """
    k = plan.stance_index(t)
    t0, t1 = plan.t_on[k], plan.t_on[k + 1]
    s = np.clip((t - t0) / np.maximum(t1 - t0, 1e-6), 0.0, 1.0)
    prev = plan.positions[np.maximum(k - 1, 0)]
    nxt = plan.positions[k + 1]
    fwd = prev + (nxt - prev) * min_jerk(s ** plan.warp)
    # lift: a skewed bump, 0 at both ends, 1 at s = peak
    a = float(np.clip(plan.peak, 0.1, 0.9))
    u = np.where(s < a, s / a, (1 - s) / (1 - a))
    bump = np.sin(0.5 * np.pi * np.clip(u, 0, 1)) ** plan.lift
    return fwd, ankle_h + plan.clearance * bump


def plan_legs(body: BodyModel, plan: LegPlan, t, q0, *, stance_knee,
              swing_offset=None) -> tuple[np.ndarray, np.ndarray]:
    """Hip and knee angles of both legs from the plan (degrees).

    Parameters
    ----------
    body : BodyModel
    plan : LegPlan
    t : (N,) frames
    q0 : (N,) pelvis position along the line (m)
    stance_knee : (N,) knee flexion of the stance leg (deg)
    swing_offset : (N, 2), optional
        Per-frame correction of the swing leg's hip and knee angles (deg),
        added after the inverse kinematics to the swing-foot position
        function.  Angle offsets keep the search well conditioned where the
        foot function asks for a nearly straight leg.  A correction that
        would put the swing foot below the planted one is not applied.

    Returns
    -------
    legs : (N, 4) ndarray
        ``hip_l, hip_r, knee_l, knee_r`` in degrees.
    stance_foot : (N,) ndarray of int
        0 left / 1 right.
    """
    t = np.asarray(t, dtype=float)
    q0 = np.asarray(q0, dtype=float)
    k = plan.stance_index(t)
    foot = plan.feet[k]
    ankle_h = body.ankle_height
    a, b = body.thigh_length, body.shank_length
    phi = np.radians(np.clip(stance_knee, 0.0, 90.0))
    reach = np.sqrt(a * a + b * b + 2 * a * b * np.cos(phi))
    dx = plan.positions[k] - q0
    dx = np.clip(dx, -0.98 * reach, 0.98 * reach)
    alpha = np.arcsin(dx / reach)
    gamma = np.arccos(np.clip((a * a + reach * reach - b * b) / (2 * a * reach), -1, 1))
    hip_s = np.degrees(alpha + gamma)
    knee_s = np.degrees(phi)
    y_pelvis = ankle_h + reach * np.cos(alpha)
    fwd, up = swing_ankle(plan, t, ankle_h)
    # The swing foot never goes below the planted one (pelvis-height rule).
    up = np.maximum(up, ankle_h + 1e-4)
    ik = leg_ik(body, np.stack([q0, y_pelvis], -1), np.stack([fwd, up], -1))
    hip_w, knee_w = ik.hip, ik.knee
    if swing_offset is not None:
        h2 = hip_w + swing_offset[:, 0]
        k2 = np.maximum(knee_w + swing_offset[:, 1], 0.0)
        extent = a * np.cos(np.radians(h2)) + b * np.cos(np.radians(h2 - k2))
        ok = extent < y_pelvis - ankle_h - 1e-4
        hip_w = np.where(ok, h2, hip_w)
        knee_w = np.where(ok, k2, knee_w)
    legs = np.empty((len(t), 4))
    is_left = foot == LEFT
    legs[:, 0] = np.where(is_left, hip_s, hip_w)
    legs[:, 1] = np.where(is_left, hip_w, hip_s)
    legs[:, 2] = np.where(is_left, knee_s, knee_w)
    legs[:, 3] = np.where(is_left, knee_w, knee_s)
    return legs, foot


def gait_phase(plan: LegPlan, t) -> np.ndarray:
    """Gait phase (radians) at frames ``t``: 0 at each left heel strike."""
    k = plan.stance_index(t)
    t0, t1 = plan.t_on[k], plan.t_on[k + 1]
    s = np.clip((t - t0) / np.maximum(t1 - t0, 1e-6), 0.0, 1.0)
    half = np.where(plan.feet[k] == LEFT, 0.0, np.pi)
    return half + np.pi * s


def stance_knee_template(plan: LegPlan, t, amplitude: float, base: float,
                         late: float = 0.0) -> np.ndarray:
    """Stance-knee flexion (deg) over the single-support phase.

    ``base`` plus a loading-response bump of ``amplitude`` early in stance
    (highest at 35 %), plus a rise of ``late`` towards push-off.
    """
    k = plan.stance_index(t)
    t0, t1 = plan.t_on[k], plan.t_on[k + 1]
    s = np.clip((t - t0) / np.maximum(t1 - t0, 1e-6), 0.0, 1.0)
    a = 0.35
    u = np.where(s < a, s / a, (1 - s) / (1 - a))
    return base + amplitude * np.sin(0.5 * np.pi * u) ** 2 + late * s ** 3


# -- the matcher ------------------------------------------------------------------

@dataclass
class _State:
    """Everything the steps share."""

    frames: np.ndarray                 # (N,) int
    t: np.ndarray                      # (N,) float frames
    small: np.ndarray                  # (N, h, w) bool mattes at processing scale
    valid: np.ndarray                  # (N,) bool frames with a person to fit
    out: np.ndarray                    # (N,) bool frames given a pose (valid + bridged)
    reasons: list                      # (N,) str | None
    raster: SilhouetteRasterizer
    body: BodyModel
    fps: float
    params: np.ndarray = None          # (N, 9) current estimate
    q0: np.ndarray = None
    q0_position: np.ndarray = None     # q0 of the position step (upright trunk)
    cycle: float = None                # gait cycle, frames
    plan: LegPlan = None
    stance_knee: np.ndarray = None
    swing_offset: np.ndarray = None
    stance_foot: np.ndarray = None
    step_len: float = None
    arm_shoulder: tuple = None
    arm_elbow: tuple = None
    walk_shape: dict = None
    notes: list = field(default_factory=list)


class StepwiseMatcher:
    """The stepwise model matcher (default).

    Options are validated on construction; see :attr:`options`.
    """

    name = "stepwise"
    api_version = API_VERSION
    options = {
        "target_height_px": Option(110, int, "walker height in processing pixels "
                                   "(sets the processing scale)", min=40, max=600),
        "position_cutoff_s": Option(1.5, float, "smoothing of the body position: "
                                    "shortest period kept (s)", min=0.04, max=10.0),
        "refine": Option(True, bool, "run the local refinement step (step 5)"),
        "refine_sweeps": Option(2, int, "sweeps of the local refinement", min=0, max=10),
        "w_model": Option(1.0, float, "weight W_m of the matching term (only W_s/W_m matters)",
                          min=1e-6),
        "w_spline": Option(0.02, float, "weight W_s of the smoothness term", min=0.0),
        "prior": Option(0.3, float, "pull of the refinement towards the walking functions",
                        min=0.0),
        "min_area_frac": Option(0.25, float, "a frame whose matte is smaller than this "
                                "fraction of the median matte area has 'no person'",
                                min=0.0, max=1.0),
        "edge_area_frac": Option(0.1, float, "a matte touching the image border is the "
                                 "walker entering or leaving from this fraction of the "
                                 "median matte area on (below it: 'person mostly outside "
                                 "the frame')", min=0.0, max=1.0),
        "bridge_s": Option(1.0, float, "interpolate through gaps (occlusion) up to this long (s)",
                           min=0.0, max=10.0),
        "body": Option(True, bool, "fit the walker's trunk lean (step 2a)"),
        "proportions": Option(False, bool, "step 2a also fits the walker's proportions "
                              "(docs/body-model.md; off: they hurt the arms, docs/matching.md)"),
        "body_prior": Option(0.3, float, "pull of the proportions towards the standard model "
                             "(IoU per squared log-factor)", min=0.0),
    }

    def __init__(self, **options):
        self.config = validate_options(self.options, options, plugin=self.name)

    # The steps are methods so that a subclass can replace one of them.
    def fit(self, problem: MatchProblem, *, progress=None) -> MatchResult:
        st = self._prepare(problem)
        steps = [self._step_position, self._step_legs]
        if self.config["body"]:
            steps.append(self._step_body)
        steps += [self._step_shape, self._step_shoulders, self._step_elbows]
        if self.config["refine"] and self.config["refine_sweeps"] > 0:
            steps.append(self._step_refine)
        evals = []
        for done, step in enumerate(steps, 1):
            if st.valid.sum() >= 3:
                before = st.raster.evaluations
                step(st)
                evals.append((step.__name__.removeprefix("_step_"),
                              st.raster.evaluations - before))
            if progress is not None:
                progress(done, len(steps))
        return self._result(st, evals)

    # -- step 0 ---------------------------------------------------------------
    def _prepare(self, problem: MatchProblem) -> _State:
        setup = problem.setup
        body = BodyModel(setup.height_m)
        cam = setup.camera
        mattes = problem.mattes
        n = len(problem.frames)
        area = mattes.reshape(n, -1).sum(axis=1)
        # processing scale from the walker's pixel height
        heights = []
        for i in np.flatnonzero(area > 0)[:: max(1, n // 40)]:
            rows = np.flatnonzero(mattes[i].any(axis=1))
            heights.append(rows[-1] - rows[0] + 1)
        px_h = float(np.median(heights)) if heights else cam.height / 2
        scale = float(np.clip(self.config["target_height_px"] / max(px_h, 1.0), 0.05, 1.0))
        raster = SilhouetteRasterizer(cam, body, setup.walk, scale=scale)
        small = np.stack([raster.downscale_matte(m) for m in mattes]) if n else \
            np.zeros((0,) + raster.shape, bool)
        reasons = [None] * n
        crowded = _keep_one_person(small)
        sarea = small.reshape(n, -1).sum(axis=1)
        med = np.median(sarea[sarea > 0]) if np.any(sarea > 0) else 0
        valid = np.zeros(n, bool)
        h, w = raster.shape
        for i in range(n):
            m = small[i]
            # The image border is not the walker's outline: a walker entering
            # or leaving shows only part of the body, which the energy (the
            # model counted inside the picture only) fits as it is.
            at_edge = bool(m[:, 0].any() or m[:, -1].any() or m[0].any() or m[-1].any())
            frac = self.config["edge_area_frac"] if at_edge else self.config["min_area_frac"]
            if sarea[i] < max(10, frac * med):
                reasons[i] = "person mostly outside the frame" if at_edge and sarea[i] >= 10 \
                    else "no person"
                continue
            valid[i] = True
            if crowded[i]:
                reasons[i] = "more than one person in the matte: fitted the largest"
        # A short run of frames without enough person inside the walk (the
        # walker behind a pillar) is bridged: the whole-sequence model
        # interpolates it from the frames around it.
        out = valid.copy()
        vi = np.flatnonzero(valid)
        max_gap = self.config["bridge_s"] * float(setup.fps)
        if vi.size >= 2:
            for a, b in zip(vi[:-1], vi[1:]):
                if 1 < b - a <= max_gap + 1:
                    out[a + 1:b] = True
                    for i in range(a + 1, b):
                        reasons[i] = "occluded: interpolated from the neighbouring frames"
        st = _State(frames=problem.frames, t=problem.frames.astype(float), small=small,
                    valid=valid, reasons=reasons, raster=raster, body=body,
                    fps=float(setup.fps), out=out)
        st.params = np.zeros((n, 9))
        st.params[~out] = np.nan
        return st

    # -- evaluation helpers ----------------------------------------------------
    def _energies(self, st: _State, cand: np.ndarray, idx: np.ndarray, *, parts=None):
        """E_model / |S| of candidates ``cand`` (C, len(idx), 9) at frames ``idx``."""
        c, n = cand.shape[:2]
        which = np.broadcast_to(np.asarray(idx)[None, :], (c, n)).reshape(-1)
        counts = st.raster.score_frames(cand.reshape(c * n, 9), which, st.small, parts=parts)
        a, s, m = counts[:, 0], counts[:, 1], counts[:, 2]
        return ((4 * a - s - m) / np.maximum(s, 1)).reshape(c, n)

    # -- step 1: position and gait period ---------------------------------------
    def _step_position(self, st: _State) -> None:
        body, walk, cam = st.body, st.raster.walk, st.raster.camera
        idx = np.flatnonzero(st.valid)
        # Initial guess: the column centroid of the torso band.
        u_c = np.full(len(st.t), np.nan)
        for i in idx:
            m = st.small[i]
            rows = np.flatnonzero(m.any(axis=1))
            top, bot = rows[0], rows[-1]
            band = m[top + int(0.2 * (bot - top)):top + int(0.45 * (bot - top)) + 1]
            xs = np.nonzero(band)[1]
            u_c[i] = xs.mean() if xs.size else np.nan
        grid = np.linspace(-30.0, 30.0, 6001)
        torso_mid = 0.5 * (body.hip_height + body.shoulder_height)
        pts = walk.point_at(grid) + np.array([0.0, torso_mid, 0.0])
        uv = cam.project(pts)
        ok = np.isfinite(uv[:, 0]) & (cam.depth(pts) > 0.3)
        ug, qg = uv[ok, 0], grid[ok]
        order = np.argsort(ug)
        q_init = np.interp(u_c, ug[order], qg[order])
        base = np.zeros(9)
        # A standing pose: the torso and head do not depend on the limbs.
        q_meas = np.full(len(st.t), np.nan)
        for span, step in ((0.36, 0.06), (0.06, 0.015)):
            offs = np.arange(-span, span + 1e-9, step)
            cand = np.tile(base, (len(offs), len(idx), 1))
            centre = np.where(np.isfinite(q_meas[idx]), q_meas[idx], q_init[idx])
            cand[:, :, 0] = centre[None, :] + offs[:, None]
            e = self._energies(st, cand, idx, parts=("torso", "head"))
            best = np.argmax(e, axis=0)
            q_meas[idx] = cand[best, np.arange(len(idx)), 0]
        # Smooth, near constant-speed curve; frames without a person are
        # bridged by the smoother but stay unfitted.
        lam = cutoff_to_lambda(self.config["position_cutoff_s"] * st.fps)
        q_s, _ = robust_whittaker(q_meas, lam=lam)
        st.q0 = q_s
        st.q0_position = q_s.copy()
        # Gait period from the legs' silhouette width.
        spread = np.full(len(st.t), np.nan)
        for i in idx:
            m = st.small[i]
            rows = np.flatnonzero(m.any(axis=1))
            top, bot = rows[0], rows[-1]
            legs = m[top + int(0.75 * (bot - top)):bot + 1]
            cols = np.flatnonzero(legs.any(axis=0))
            if cols.size:
                spread[i] = (cols[-1] - cols[0] + 1) / max(bot - top + 1, 1)
        try:
            cycle, conf = estimate_gait_period(spread, fps=st.fps)
        except Exception:  # too short or aperiodic: a typical cadence
            cycle, conf = 1.1 * st.fps, 0.0
        if not np.isfinite(cycle) or conf < 0.1:
            st.notes.append("gait period uncertain; assumed a typical cadence")
            cycle = 1.1 * st.fps if not np.isfinite(cycle) else cycle
        st.cycle = float(cycle)
        st.params[:, 0] = np.where(st.out, q_s, np.nan)
        # The walking functions assume walking: flag where the walker stands.
        q_fast, _ = robust_whittaker(q_meas, lam=cutoff_to_lambda(0.4 * st.fps))
        speed = np.abs(np.gradient(q_fast)) * st.fps if len(q_s) > 1 else np.zeros(len(q_s))
        for i in np.flatnonzero(st.valid & (speed < 0.15)):
            if st.reasons[i] is None:
                st.reasons[i] = "walker not walking (standing still): pose approximate"

    # -- step 2: legs ----------------------------------------------------------
    def _contact_evidence(self, st: _State):
        """Histogram over forward position of the matte's ground contact.

        The lowest matte pixel of each column is unprojected to the floor.
        A planted foot lands near the walking line; a raised foot or a knee
        unprojects behind it (farther from the camera), so a depth window
        around the line keeps the contacts.  Planted feet then show as peaks
        that persist over the frames of their stance.
        """
        cam, walk = st.raster.camera, st.raster.walk
        edges = np.arange(-30.0, 30.0 + 1e-9, 0.01)
        hist = np.zeros(len(edges) - 1)
        away = -1.0 if (cam.position - walk.origin) @ walk.left > 0 else 1.0
        for i in np.flatnonzero(st.valid):
            m = st.small[i]
            cols = np.flatnonzero(m.any(axis=0))
            if cols.size == 0:
                continue
            low = m.shape[0] - 1 - np.argmax(m[::-1, cols], axis=0)
            px = np.stack([cols.astype(float), low + 0.5], -1)
            g = cam.unproject_to_plane(px, 0.0)
            rel = g - walk.origin
            depth = away * (rel @ walk.left)      # + farther from the camera
            fwd = rel @ walk.forward
            # the ground footprint of one pixel row widens the window
            g2 = cam.unproject_to_plane(px + [0.0, -1.0], 0.0)
            steps = np.linalg.norm(g2 - g, axis=1)
            steps = steps[np.isfinite(steps)]
            # (rows above the horizon do not meet the floor)
            row_fp = float(np.median(steps)) if steps.size else np.nan
            tol = max(0.08, 1.2 * row_fp) if np.isfinite(row_fp) else 0.12
            ok = np.isfinite(fwd) & (depth > -0.25) & (depth < tol)
            if ok.any():
                hist += np.histogram(fwd[ok], bins=edges)[0]
        return edges[:-1] + 0.005, hist

    def _step_legs(self, st: _State) -> None:
        body = st.body
        idx = np.flatnonzero(st.valid)
        t = st.t
        v = np.polyfit(t[idx], st.q0[idx], 1)[0]          # m per frame
        step_len = abs(v) * st.cycle / 2.0
        if step_len < 0.05:
            st.notes.append("the walker barely moves; legs fitted as standing")
            step_len = 0.3
        bins, hist = self._contact_evidence(st)
        # Smooth the evidence over a few cm and take peaks a step apart.
        from walkswap.match.peaks import find_peaks, gaussian_smooth

        hs = gaussian_smooth(hist.astype(float), sigma=4)
        peaks = find_peaks(hs, distance=max(1, int(0.6 * step_len / 0.01)),
                           height=0.15 * hs.max() if hs.max() > 0 else None)
        q_lo, q_hi = np.nanmin(st.q0[idx]), np.nanmax(st.q0[idx])
        sole = bins[peaks] if peaks.size else np.array([])
        # ankle sits behind the sole's centre
        ankle = sole - 0.03 * body.height_m
        ankle = ankle[(ankle > q_lo - step_len) & (ankle < q_hi + step_len)]
        # Regularise to a constant step length: index each foothold.
        if ankle.size >= 2:
            k_idx = np.round((ankle - ankle[0]) / step_len).astype(int)
            fit = np.polyfit(k_idx, ankle, 1)
            step_len = float(fit[0])
            phase0 = float(fit[1])
        else:
            phase0 = float(q_lo)
        k_first = int(math.floor((q_lo - phase0) / step_len)) - 1
        k_last = int(math.ceil((q_hi - phase0) / step_len)) + 2
        ks = np.arange(k_first, k_last + 1)
        pos = phase0 + ks * step_len
        # Keep the measured footholds where the evidence saw them.
        for a in ankle:
            j = np.argmin(np.abs(pos - a))
            if abs(pos[j] - a) < 0.3 * step_len:
                pos[j] = a
        if v < 0:
            pos = pos[::-1]
        st.step_len = step_len
        # contact times: the swing foot lands when the pelvis is past the
        # midpoint of the two footholds by e (searched)
        best = None
        clearance0 = 0.08 * body.height_m
        for first in (LEFT, RIGHT):
            for e in np.arange(-0.15, 0.151, 0.05) * step_len:
                plan = self._make_plan(st, pos, first, e, clearance0)
                if plan is None:
                    continue
                score = self._plan_energy(st, plan, idx, None)
                if best is None or score > best[0]:
                    best = (score, first, e)
        if best is None:
            from walkswap.errors import MatchError

            raise MatchError("cannot plan the walker's steps: the body's position along the "
                             "walking line does not advance steadily (more than one walker "
                             "in the matte, or the camera estimate is far off; a camera "
                             "file helps)")
        _, first, e = best
        # refine each foothold position against the silhouette
        plan = self._make_plan(st, pos, first, e, clearance0)
        for sweep in range(1):
            for k in range(1, len(plan.positions) - 1):
                t_lo, t_hi = plan.t_on[k - 1], plan.t_on[k + 2] if k + 2 < len(plan.t_on) \
                    else plan.t_on[-1]
                sel = idx[(t[idx] >= t_lo) & (t[idx] <= t_hi)]
                if sel.size == 0:
                    continue
                offs = np.arange(-0.12, 0.121, 0.03)
                scores = []
                for o in offs:
                    pos2 = plan.positions.copy()
                    pos2[k] += o
                    p2 = self._make_plan(st, pos2, first, e, clearance0, feet=plan.feet)
                    scores.append(self._plan_energy(st, p2, sel, None) if p2 else -np.inf)
                plan.positions[k] += offs[int(np.argmax(scores))]
                plan = self._make_plan(st, plan.positions, first, e, clearance0,
                                       feet=plan.feet)
        # The walking functions' shape, whole sequence, one parameter at a
        # time: swing-foot clearance, peak time and time warp, stance knee.
        H = body.height_m
        shape = {"clearance": clearance0, "peak": 0.35, "warp": 1.0, "amp": 8.0,
                 "late": 0.0, "base": 5.0, "lift": 2.0, "qc": 0.0, "qs": 0.0}
        rounds = [("clearance", (0.05 * H, 0.08 * H, 0.11 * H)), ("peak", (0.25, 0.35, 0.45)),
                  ("lift", (1.0, 1.5, 2.0)),
                  ("warp", (0.8, 1.0, 1.25)), ("base", (0.0, 5.0, 10.0, 15.0)),
                  ("amp", (0.0, 6.0, 12.0, 18.0)), ("late", (0.0, 10.0, 20.0)),
                  ("clearance", (-0.015 * H, 0.0, 0.015 * H)), ("peak", (-0.05, 0.0, 0.05)),
                  ("warp", (-0.1, 0.0, 0.1)), ("base", (-2.5, 0.0, 2.5)),
                  ("amp", (-3.0, 0.0, 3.0)),
                  ("qc", (-0.02, -0.01, 0.0, 0.01, 0.02)), ("qs", (-0.02, -0.01, 0.0, 0.01, 0.02)),
                  ("qc", (-0.005, 0.0, 0.005)), ("qs", (-0.005, 0.0, 0.005))]
        for i_round, (name, values) in enumerate(rounds):
            relative = 7 <= i_round < 12 or i_round >= 14
            cands, shapes = [], []
            for v in values:
                trial = dict(shape)
                trial[name] = shape[name] + v if relative else v
                shapes.append(trial)
                cands.append(self._shape_params(st, plan, trial)[idx])
            e = self._energies(st, np.stack(cands), idx,
                               parts=("torso", "head", "leg_l", "leg_r")).sum(axis=1)
            shape = shapes[int(np.argmax(e))]
        plan.clearance, plan.peak, plan.warp = shape["clearance"], shape["peak"], shape["warp"]
        plan.lift = shape["lift"]
        st.q0 = st.q0 + self._step_oscillation(plan, st.t, shape)
        st.plan = plan
        st.walk_shape = shape
        st.stance_knee = stance_knee_template(plan, t, shape["amp"], shape["base"],
                                              shape["late"])
        st.swing_offset = np.zeros((len(t), 2))
        self._apply_legs(st)

    def _shape_params(self, st, plan, shape):
        trial = LegPlan(plan.positions, plan.feet, plan.t_on, shape["clearance"],
                        shape["peak"], shape["warp"], shape["lift"])
        sk = stance_knee_template(trial, st.t, shape["amp"], shape["base"], shape["late"])
        q0 = st.q0 + self._step_oscillation(trial, st.t, shape)
        p, _ = self._legs_params(st, trial, sk, q0=q0)
        return p

    @staticmethod
    def _step_oscillation(plan, t, shape):
        """The pelvis's forward speed varies within each step (fastest in
        double support): a harmonic at the step frequency, tied to the gait
        phase, on top of the smooth position curve of step 1 (m)."""
        ph = 2.0 * gait_phase(plan, t)
        return shape["qc"] * np.cos(ph) + shape["qs"] * np.sin(ph)

    def _make_plan(self, st, pos, first, e, clearance, feet=None):
        """Contact times from the smoothed pelvis curve."""
        idx = np.flatnonzero(st.valid)
        q, t = st.q0[idx], st.t[idx]
        sign = 1.0 if q[-1] >= q[0] else -1.0
        qq = sign * q
        order = np.argsort(qq)
        qq, tt = qq[order], t[order]
        if feet is None:
            feet = (first + np.arange(len(pos))) % 2
        # landing of foothold k: pelvis at midpoint of k-1 and k, plus e
        mids = np.empty(len(pos))
        mids[1:] = 0.5 * (pos[1:] + pos[:-1]) + sign * e
        mids[0] = pos[0] - sign * (0.5 * abs(pos[1] - pos[0]) - e) if len(pos) > 1 else pos[0]
        speed = np.polyfit(tt, qq, 1)[0]
        t_on = np.interp(sign * mids, qq, tt, left=np.nan, right=np.nan)
        # extrapolate outside the observed pelvis range at constant speed
        lo = np.isnan(t_on) & (sign * mids < qq[0])
        hi = np.isnan(t_on) & (sign * mids > qq[-1])
        t_on[lo] = tt[0] - (qq[0] - sign * mids[lo]) / max(speed, 1e-6)
        t_on[hi] = tt[-1] + (sign * mids[hi] - qq[-1]) / max(speed, 1e-6)
        if np.any(np.diff(t_on) <= 0):
            return None
        return LegPlan(positions=np.asarray(pos, float).copy(), feet=np.asarray(feet),
                       t_on=t_on, clearance=float(clearance))

    def _legs_params(self, st, plan, stance_knee, swing_offset=None, base=None, q0=None):
        q0 = st.q0 if q0 is None else q0
        legs, foot = plan_legs(st.body, plan, st.t, q0, stance_knee=stance_knee,
                               swing_offset=swing_offset)
        p = (st.params if base is None else base).copy()
        p[:, 0] = q0
        p[:, [P["hip_l"], P["hip_r"], P["knee_l"], P["knee_r"]]] = legs
        return p, foot

    def _plan_energy(self, st, plan, idx, knee):
        if knee is None:
            sk = np.full(len(st.t), 8.0)
        else:
            sk = stance_knee_template(plan, st.t, knee[0], knee[1])
        p, _ = self._legs_params(st, plan, sk)
        e = self._energies(st, p[idx][None], idx, parts=("torso", "head", "leg_l", "leg_r"))
        return float(e.sum())

    def _apply_legs(self, st):
        p, foot = self._legs_params(st, st.plan, st.stance_knee, st.swing_offset)
        p[~st.out] = np.nan
        keep = ~np.isnan(p[:, 0])
        st.params[keep] = np.where(np.isnan(st.params[keep]), 0.0, st.params[keep])
        st.params[:, [0, 5, 6, 7, 8]] = p[:, [0, 5, 6, 7, 8]]
        st.stance_foot = foot

    # -- step 2b: body girth -------------------------------------------------------
    def _step_shape(self, st: _State) -> None:
        """Scale of the primitives' radii (clothing, build), whole sequence.

        Not a pose parameter: the standard model's girths come from
        anthropometric tables, but a walker in a coat is wider.  Searched once
        the pose of torso and legs is known.  Chosen by the silhouette IoU
        rather than E_model: E_model counts overlap twice and so prefers a
        model somewhat fatter than the walker, which would then bias every
        later step.
        """
        idx = np.flatnonzero(st.valid)
        p = np.where(np.isfinite(st.params), st.params, 0.0)[idx]
        best = (None, 1.0)
        for grid in ((0.9, 1.05, 1.2, 1.35, 1.5), (-0.05, 0.05)):
            values = grid if grid[0] > 0 else [best[1] + d for d in grid]
            for g in values:
                self._set_girth(st, g)
                counts = st.raster.score_frames(p, idx, st.small)
                a, s_, m = counts[:, 0], counts[:, 1], counts[:, 2]
                e = float(np.mean(a / np.maximum(s_ + m - a, 1)))
                if best[0] is None or e > best[0]:
                    best = (e, g)
        self._set_girth(st, best[1])
        st.notes.append(f"body girth {best[1]:.2f} x standard")

    def _set_girth(self, st: _State, girth: float) -> None:
        if abs(st.body.girth - girth) < 1e-9:
            return
        old = st.raster
        st.body = BodyModel(st.body.height_m, girth=float(np.clip(girth, 0.5, 2.0)),
                            proportions=st.body.proportions, lean_deg=st.body.lean_deg)
        st.raster = SilhouetteRasterizer(old.full_camera, st.body, old.walk, scale=old.scale)
        st.raster.evaluations = old.evaluations

    def _set_body(self, st: _State, body: BodyModel) -> None:
        old = st.raster
        st.body = body
        st.raster = SilhouetteRasterizer(old.full_camera, body, old.walk, scale=old.scale)
        st.raster.evaluations = old.evaluations

    # -- step 2a: the walker's proportions ---------------------------------------
    def _step_body(self, st: _State) -> None:
        """The walker's trunk lean and, optionally, proportions (docs/body-model.md,
        "Proportions and trunk lean fitted per shot"), whole sequence.

        With the first leg plan in place, the trunk's lean is tried on a
        small grid (−9° to 9°, then ±1.5°): the position step fitted an
        upright torso and head, so a leaning trunk keeps them there with the
        pelvis moved back by :data:`LEAN_POSITION_SHARE` × the shear, and
        the legs are re-posed from the moved pelvis by the plan's inverse
        kinematics (the planted feet stay on their footholds).  With the
        ``proportions`` option each factor of :data:`FITTED_PROPORTIONS` is
        then tried in turn (±4 %, ±8 %, then ±2 %).  Candidates are scored
        by the mean silhouette IoU over up to 24 frames (as the girth: the
        matching term prefers a bigger body) minus a pull towards the
        standard model (``body_prior`` × the summed squared log-factors);
        candidates outside the anthropometric bounds are not tried.  The
        leg plan is then fitted again for the new body.
        """
        from walkswap.body.model import PROPORTION_NAMES, proportions_problem

        idx = np.flatnonzero(st.valid)
        if idx.size > 24:
            idx = idx[np.round(np.linspace(0, idx.size - 1, 24)).astype(int)]
        reg = self.config["body_prior"]
        fit_props = self.config["proportions"]

        start = body0 = st.body
        q0_legs = st.q0.copy()

        def score_body(body, props):
            self._set_body(st, body)
            p, _ = self._legs_params(st, st.plan, st.stance_knee, st.swing_offset)
            p = np.where(np.isfinite(p), p, 0.0)
            counts = st.raster.score_frames(p[idx], idx, st.small)
            a, s_, m = counts[:, 0], counts[:, 1], counts[:, 2]
            iou = float(np.mean(a / np.maximum(s_ + m - a, 1)))
            return iou - reg * sum(math.log(v) ** 2 for v in props.values())

        def score_lean(lean):
            # The position step placed an upright trunk on the torso and head:
            # a leaning one keeps them there with the pelvis moved back.
            body = start.with_lean(lean)
            st.q0 = q0_legs - LEAN_POSITION_SHARE * body.torso_shear
            try:
                return score_body(body, {})
            finally:
                st.q0 = q0_legs

        lean, best = 0.0, score_lean(0.0)
        for values in ((-9.0, -6.0, -3.0, 3.0, 6.0, 9.0), (-1.5, 1.5)):
            centre = lean
            for v in values:
                trial = centre + v
                e = score_lean(trial)
                if e > best:
                    best, lean = e, trial
        start = start.with_lean(lean)
        dq = -LEAN_POSITION_SHARE * start.torso_shear
        st.q0 = q0_legs + dq
        props = {k: 1.0 for k in PROPORTION_NAMES}
        best = score_body(start, props)
        for offsets in ((-0.08, -0.04, 0.04, 0.08), (-0.02, 0.02)) if fit_props else ():
            for name in FITTED_PROPORTIONS:
                centre = dict(props)
                for o in offsets:
                    trial = dict(centre)
                    trial[name] = centre[name] + o
                    if proportions_problem(trial) is not None:
                        continue
                    e = score_body(start.with_proportions(trial), trial)
                    if e > best:
                        best, props = e, trial
        self._set_body(st, start.with_proportions(props))
        shown = ", ".join(f"{k} {v:.2f}" for k, v in props.items() if abs(v - 1.0) > 1e-9)
        st.notes.append(f"trunk lean {lean:+.1f}°" + (
            f"; body proportions: {shown or 'standard'}" if fit_props else ""))
        if st.body == body0:
            # upright and standard: the first leg plan stands
            st.q0 = q0_legs
            self._apply_legs(st)
            return
        # the leg plan again, for this body, from the position step's curve
        # moved to the leaning trunk's pelvis
        st.q0 = st.q0_position + dq
        self._step_legs(st)

    # -- steps 3 and 4: arms ----------------------------------------------------
    def _arm_params(self, st, phase, sh, el):
        """Arm angles from the gait phase: (amp, offset, lag) and (mean, amp)."""
        amp, off, lag = sh[:3]
        # Arms are seldom symmetric: each side's amplitude and offset may
        # differ from the mean by (d_amp, d_off).
        d_amp, d_off = sh[3:5] if len(sh) > 3 else (0.0, 0.0)
        # The left arm swings back while the left leg swings forward: the
        # left hip is most forward at phase 0, so the left arm is most back.
        c = np.cos(phase - np.radians(lag))
        s_l = off + d_off - (amp + d_amp) * c
        s_r = off - d_off + (amp - d_amp) * c
        e_mean, e_amp = el[:2]
        de_mean, de_amp = el[2:4] if len(el) > 2 else (0.0, 0.0)
        # The elbow may lead or lag the shoulder (e_lag), and its flexion is
        # peaked rather than sinusoidal (second harmonic h2, in phase with
        # the swing so that positive h2 sharpens both ends).
        e_lag, h2 = el[4:6] if len(el) > 4 else (0.0, 0.0)
        ce = np.cos(phase - np.radians(lag + e_lag))
        c2 = np.cos(2.0 * (phase - np.radians(lag + e_lag)))
        e_l = e_mean + de_mean - (e_amp + de_amp) * ce + h2 * c2
        e_r = e_mean - de_mean + (e_amp - de_amp) * ce + h2 * c2
        return s_l, s_r, np.maximum(e_l, 0), np.maximum(e_r, 0)

    def _arm_search(self, st, grid_sh, grid_el):
        idx = np.flatnonzero(st.valid)
        phase = gait_phase(st.plan, st.t)
        cands = []
        for sh in grid_sh:
            for el in grid_el:
                p = st.params.copy()
                s_l, s_r, e_l, e_r = self._arm_params(st, phase, sh, el)
                p[:, P["shoulder_l"]], p[:, P["shoulder_r"]] = s_l, s_r
                p[:, P["elbow_l"]], p[:, P["elbow_r"]] = e_l, e_r
                cands.append(p[idx])
        e = self._energies(st, np.stack(cands), idx).sum(axis=1)
        return int(np.argmax(e))

    def _step_shoulders(self, st: _State) -> None:
        """Shoulder walking function: amplitude, lag and offset shared by both
        arms, then each side's own amplitude and offset (arms are seldom
        symmetric), all over the whole sequence."""
        el = (20.0, 6.0, 0.0, 0.0, 0.0, 0.0)
        sh = (15.0, 0.0, 0.0, 0.0, 0.0)
        for k, values, relative in ((0, (0.0, 8.0, 16.0, 24.0, 32.0), False),
                                    (2, (-30.0, -15.0, 0.0, 15.0, 30.0), False),
                                    (1, (-12.0, -8.0, -4.0, 0.0, 4.0, 8.0), False),
                                    (0, (-4.0, 0.0, 4.0), True),
                                    (3, (-8.0, -4.0, 0.0, 4.0, 8.0), False),
                                    (4, (-8.0, -4.0, 0.0, 4.0, 8.0), False),
                                    (3, (-2.0, 0.0, 2.0), True),
                                    (4, (-2.0, 0.0, 2.0), True)):
            grid = [_with(sh, k, sh[k] + v if relative else v) for v in values]
            grid = [g for g in grid if g[0] - abs(g[3]) >= 0.0] or [sh]
            sh = grid[self._arm_search(st, grid, [el])]
        st.arm_shoulder = sh
        st.arm_elbow = el
        self._apply_arms(st)

    def _step_elbows(self, st: _State) -> None:
        """Elbow walking function, then one more joint round of shoulders and
        elbows.

        Elbow: mean flexion and swing (searched jointly: a larger swing needs
        a larger mean to stay above the minimum flexion), each side's own
        mean and swing, the elbow's lag behind the shoulder and a second
        harmonic (walking elbows flex in a peak, not a sine).  A forward
        shoulder with a straighter elbow and a vertical upper arm with a bent
        one put the hand in about the same place: the silhouette energy has
        a ridge there, so shoulder and elbow are searched once more in pairs
        that move along it.
        """
        sh = st.arm_shoulder
        el = st.arm_elbow
        # Walking arms are never locked straight: the elbow's swing stays
        # above a minimum flexion (Winter's gait data: about 10° at the back
        # of the swing), which the silhouette alone cannot tell from 0°.
        phase = np.linspace(0.0, 2.0 * np.pi, 73)

        def ok(s, e):
            _, _, e_l, e_r = self._arm_params(st, phase, s, e)
            return min(e_l.min(), e_r.min()) >= ELBOW_MIN_DEG - 1e-9 and s[0] >= abs(s[3])

        def search_el(grid):
            grid = [g for g in grid if ok(sh, g)]
            return grid[self._arm_search(st, [sh], grid)] if grid else el

        def search_sh(grid):
            grid = [g for g in grid if ok(g, el)]
            return grid[self._arm_search(st, grid, [el])] if grid else sh

        el = search_el([(m, a) + el[2:] for m in (12.0, 20.0, 28.0, 36.0, 44.0, 52.0)
                        for a in (0.0, 6.0, 12.0, 18.0, 24.0, 30.0)])
        el = search_el([(el[0] + dm, el[1] + da) + el[2:] for dm in (-4.0, 0.0, 4.0)
                        for da in (-3.0, 0.0, 3.0)])
        el = search_el([el[:2] + (dm, da) + el[4:] for dm in (-12.0, -6.0, 0.0, 6.0, 12.0)
                        for da in (-8.0, -4.0, 0.0, 4.0, 8.0)])
        # Along the ridge: the shoulder functions, then the elbow functions
        # once more.
        # One arm at a time (the two arms' silhouettes hardly interact):
        # that arm's amplitude and offset on a 3 x 3 grid, the shared and
        # per-side parameters moving together so the other arm stays put.
        for side in (1.0, -1.0):
            sh = search_sh([(sh[0] + u, sh[1] + v, sh[2], sh[3] + side * u, sh[4] + side * v)
                            for u in (-4.0, 0.0, 4.0) for v in (-4.0, 0.0, 4.0)])
        for side in (1.0, -1.0):
            el = search_el([(el[0] + u, el[1] + v, el[2] + side * u, el[3] + side * v) + el[4:]
                            for u in (-6.0, 0.0, 6.0) for v in (-6.0, 0.0, 6.0)])
        el = search_el([_with(el, 4, v) for v in (-30.0, -15.0, 0.0, 15.0, 30.0)])
        el = search_el([_with(el, 5, v) for v in (-10.0, -5.0, 0.0, 5.0, 10.0)])
        st.arm_shoulder = sh
        st.arm_elbow = el
        self._apply_arms(st)

    def _apply_arms(self, st):
        phase = gait_phase(st.plan, st.t)
        s_l, s_r, e_l, e_r = self._arm_params(st, phase, st.arm_shoulder, st.arm_elbow)
        v = st.out
        st.params[v, P["shoulder_l"]], st.params[v, P["shoulder_r"]] = s_l[v], s_r[v]
        st.params[v, P["elbow_l"]], st.params[v, P["elbow_r"]] = e_l[v], e_r[v]

    # -- step 5: local refinement ----------------------------------------------
    def _step_refine(self, st: _State) -> None:
        """Per-frame corrections of the walking functions, then smoothing.

        Variables in turn: the body position, the stance knee (the stance hip
        follows by IK, so the planted foot stays put), the swing leg's hip and
        knee jointly, and each arm's shoulder and elbow jointly (a 5 x 5 grid
        of offsets: both pairs have a ridge in the energy along which one
        angle trades against the other).  Every frame tries the offsets
        against its matte (the matching term); a 1-D variable's best offset
        is refined by a parabola through its neighbours' scores; the
        per-frame values are then smoothed over the sequence by the Whittaker
        smoother — data fit plus ``W_s`` times the second-difference energy of
        docs/design.md §4 — and pulled towards the walking functions of steps 2–4
        (weight ``prior``), so frames where the silhouette says nothing
        (a limb hidden behind the torso) keep the walking functions' values.
        """
        idx = np.flatnonzero(st.valid)
        n = len(st.t)
        w = st.valid.astype(float)
        # Only W_s / W_m matters: the matching term is per-frame data fit.
        lam = (self.config["w_spline"] / max(self.config["w_model"], 1e-9)
               * cutoff_to_lambda(0.25 * st.fps) / 0.02)
        # The swing leg folds and unfolds within a few frames at lift-off and
        # landing: its corrections are smoothed with a shorter cutoff.
        lam_swing = lam * (cutoff_to_lambda(0.12 * st.fps) / cutoff_to_lambda(0.25 * st.fps))
        rho = self.config["prior"]
        arm_cols = [P["shoulder_l"], P["shoulder_r"], P["elbow_l"], P["elbow_r"]]
        # (hip or shoulder step, knee or elbow step, grid half-width)
        steps = [("q0", 0.015), ("knee", 4.0), ("swing", (4.0, 8.0, 2)),
                 ("arm_l", (4.0, 8.0, 2)), ("arm_r", (4.0, 8.0, 2))]
        prior = {"q0": st.q0.copy(), "knee": st.stance_knee.copy()}
        prior.update({c: st.params[:, c].copy() for c in arm_cols})
        mult = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
        # The swing leg's hip and knee are searched jointly: near full
        # extension the energy has a narrow ridge along "thigh forward, knee
        # bent" (the foot stays where it is), which one-at-a-time offsets
        # step across instead of along.
        grids = {r: [g.ravel() for g in np.meshgrid(np.arange(-r, r + 1.0),
                                                    np.arange(-r, r + 1.0), indexing="ij")]
                 for r in (1, 2)}
        # The leg variables change legs at every foot landing: smooth them
        # within each single-support interval only.
        segments = st.plan.stance_index(st.t)
        col = np.arange(len(idx))
        for sweep in range(self.config["refine_sweeps"]):
            shrink = 0.5 ** sweep
            for var, step in steps:
                if isinstance(step, tuple):
                    g_h, g_k = grids[int(step[2])]
                    offs = np.stack([g_h * step[0], g_k * step[1]], -1) * shrink
                else:
                    offs = mult * step * shrink
                cands = []
                for o in offs:
                    sk, so, q0 = st.stance_knee, st.swing_offset, st.q0
                    if var == "knee":
                        sk = np.clip(st.stance_knee + o, 0.0, 70.0)
                    elif var == "swing":
                        so = st.swing_offset + o
                    elif var == "q0":
                        q0 = st.q0 + o
                    p, _ = self._legs_params(st, st.plan, sk, so, q0=q0)
                    if var in ("arm_l", "arm_r"):
                        side = var[-1]
                        p[:, P[f"shoulder_{side}"]] += o[0]
                        p[:, P[f"elbow_{side}"]] += o[1]
                    cands.append(p)
                cands = np.stack(cands)
                for c in (P["elbow_l"], P["elbow_r"]):
                    cands[:, :, c] = np.maximum(cands[:, :, c], ELBOW_MIN_DEG)
                e = self._energies(st, cands[:, idx], idx)          # (C, len(idx))
                best = np.argmax(e, axis=0)
                if var == "swing":
                    for k, lam_k in ((0, lam_swing), (1, lam_swing)):
                        full = np.zeros(n)
                        full[idx] = offs[best, k]
                        st.swing_offset[:, k] += _smooth_by_segment(full, w, segments,
                                                                    lam=lam_k, rho=rho,
                                                                    prior=np.zeros(n))
                    self._apply_legs(st)
                    continue
                if var in ("arm_l", "arm_r"):
                    side = var[-1]
                    for k, c in enumerate((P[f"shoulder_{side}"], P[f"elbow_{side}"])):
                        raw = np.where(st.valid, st.params[:, c] + np.bincount(
                            idx, offs[best, k], minlength=n), np.nan)
                        sm = whittaker(raw, w, lam=lam, prior=prior[c], rho=rho)
                        if k == 1:
                            sm = np.maximum(sm, ELBOW_MIN_DEG)
                        st.params[:, c] = np.where(st.out, sm, np.nan)
                    self._apply_legs(st)
                    continue
                # parabolic refinement between the neighbours of the best offset
                j = np.clip(best, 1, len(offs) - 2)
                e0, e1, e2 = e[j - 1, col], e[j, col], e[j + 1, col]
                den = e0 - 2 * e1 + e2
                frac = np.where(den < 0, 0.5 * (e0 - e2) / np.where(den < 0, den, -1.0), 0.0)
                chosen = np.where(best == j, offs[j] + np.clip(frac, -1, 1) * step * shrink,
                                  offs[best])
                full = np.zeros(n)
                full[idx] = chosen
                if var == "q0":
                    st.q0 = whittaker(st.q0 + full, w, lam=lam, prior=prior["q0"], rho=rho)
                elif var == "knee":
                    raw = np.clip(st.stance_knee + full, 0.0, 70.0)
                    st.stance_knee = np.clip(_smooth_by_segment(raw, w, segments, lam=lam,
                                                                prior=prior["knee"], rho=rho),
                                             0.0, 70.0)
                else:
                    raw = np.where(st.valid, st.params[:, var] + full, np.nan)
                    sm = whittaker(raw, w, lam=lam, prior=prior[var], rho=rho)
                    if var in (P["elbow_l"], P["elbow_r"]):
                        sm = np.maximum(sm, ELBOW_MIN_DEG)
                    st.params[:, var] = np.where(st.out, sm, np.nan)
                self._apply_legs(st)
        self._elbow_paths(st, lam, walk={c: prior[c] for c in (P["elbow_l"], P["elbow_r"])})

    def _elbow_paths(self, st: _State, lam: float, walk: dict | None = None) -> None:
        """Each elbow's flexion over the sequence as one best path.

        The elbow is the worst-determined angle: where the forearm lies
        inside the torso's silhouette the energy is flat over tens of
        degrees, and where it shows, the best flexion can be far from the
        walking function (real arms flex in a peak when they swing forward).
        Local offsets cannot reach it, so with everything else fitted each
        elbow is scored at every value of :data:`ELBOW_PATH_VALUES` in every
        frame, and :func:`walkswap.match.smooth.best_path` picks the path
        that maximises the summed energy minus the second-difference
        roughness (docs/design.md §4's two terms, weight from ``w_spline`` /
        ``w_model``): it follows the silhouette where the forearm shows and
        bridges the flat frames smoothly.  The grid's 4° steps are then
        smoothed out by the refinement's smoother.
        """
        idx = np.flatnonzero(st.valid)
        n = len(st.t)
        if idx.size < 3:
            return
        vals = ELBOW_PATH_VALUES
        # One unit of energy is the matte's area; per squared degree of
        # second difference at 25 fps the roughness weighs
        # 0.01 * w_spline / w_model, scaled so that the same angular
        # acceleration costs the same at any frame rate.
        weight = (0.01 * self.config["w_spline"] / max(self.config["w_model"], 1e-9)
                  * (st.fps / 25.0) ** 4)
        # runs of consecutive fitted frames (a path does not cross a gap)
        runs = np.split(np.arange(idx.size), np.flatnonzero(np.diff(idx) > 1) + 1)
        w = st.valid.astype(float)
        for side in ("l", "r"):
            c = P[f"elbow_{side}"]
            cand = np.repeat(st.params[None, idx], len(vals), axis=0)
            cand[:, :, c] = vals[:, None]
            e = self._energies(st, cand, idx)                       # (V, len(idx))
            if walk is not None and ELBOW_PATH_PULL > 0:
                e = e - ELBOW_PATH_PULL * (vals[:, None] - walk[c][idx][None, :]) ** 2
            path = np.empty(idx.size)
            for run in runs:
                path[run] = best_path(e[:, run], vals, weight=weight)
            full = np.full(n, np.nan)
            full[idx] = path
            sm = np.maximum(whittaker(full, w, lam=lam), ELBOW_MIN_DEG)
            st.params[:, c] = np.where(st.out, sm, np.nan)

    # -- result -------------------------------------------------------------------
    def _result(self, st: _State, evals) -> MatchResult:
        n = len(st.t)
        scores = np.zeros(n)
        idx = np.flatnonzero(st.out & np.all(np.isfinite(st.params), axis=1))
        for i in idx:
            a, s, m = st.raster.score(st.params[i][None], st.small[i])[0]
            union = s + m - a
            scores[i] = a / union if union else 0.0
        params = st.params.copy()
        params[~st.out] = np.nan
        foot = st.stance_foot if st.stance_foot is not None else np.zeros(n, int)
        stance = tuple(FOOT_NAMES[int(f)] if st.out[i] else None for i, f in enumerate(foot))
        gait = {"period_frames": st.cycle,
                "footholds": st.plan.footholds(st.frames) if st.plan is not None else []}
        fitted = int(st.out.sum())
        summary = {"frames": n, "fitted": fitted,
                   "interpolated": int((st.out & ~st.valid).sum()),
                   "mean_score": float(scores[st.out].mean()) if fitted else 0.0,
                   "evaluations_by_step": dict(evals),
                   "processing_scale": st.raster.scale,
                   "girth": st.body.girth,
                   "proportions": st.body.proportions_dict(),
                   "lean_deg": st.body.lean_deg,
                   "notes": list(st.notes)}
        if fitted < 3:
            summary["notes"].append("fewer than 3 frames with a person: nothing fitted")
            params[:] = np.nan
            scores[:] = 0.0
        return MatchResult(params=params, scores=scores, reasons=tuple(st.reasons),
                           stance=stance, gait=gait,
                           evaluations=int(st.raster.evaluations), summary=summary)


def _with(values: tuple, k: int, v: float) -> tuple:
    """``values`` with element ``k`` replaced by ``v``."""
    return values[:k] + (float(v),) + values[k + 1:]


def _keep_one_person(mattes) -> np.ndarray:
    """Keep the largest person of each matte (in place); flag frames with several.

    Pieces of one walker (split by a pillar, a limb cut off by the matte)
    lie within the walker's own width of each other; a blob farther away
    that is at least a third of the largest is another person.

    Returns
    -------
    (N,) bool ndarray
        Frames that had more than one person.
    """
    import cv2

    crowded = np.zeros(len(mattes), bool)
    for i, m in enumerate(mattes):
        if not m.any():
            continue
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m.view(np.uint8), connectivity=8)
        if n <= 2:
            continue
        areas = stats[1:, cv2.CC_STAT_AREA]
        big = 1 + int(np.argmax(areas))
        x0 = stats[big, cv2.CC_STAT_LEFT]
        x1 = x0 + stats[big, cv2.CC_STAT_WIDTH]
        reach = max(stats[big, cv2.CC_STAT_WIDTH], 0.3 * stats[big, cv2.CC_STAT_HEIGHT])
        keep = np.zeros(n, bool)
        keep[big] = True
        for j in range(1, n):
            if j == big:
                continue
            a0 = stats[j, cv2.CC_STAT_LEFT]
            a1 = a0 + stats[j, cv2.CC_STAT_WIDTH]
            gap = max(a0 - x1, x0 - a1, 0)
            if gap <= reach:
                keep[j] = True
            elif areas[j - 1] >= areas[big - 1] / 3:
                crowded[i] = True
        m[...] = keep[labels]
    return crowded


def _smooth_by_segment(z, w, segments, *, lam, prior=None, rho=0.0):
    """Whittaker smoothing of ``z`` within runs of equal ``segments`` labels."""
    out = np.asarray(z, dtype=float).copy()
    seg = np.asarray(segments)
    edges = np.flatnonzero(np.diff(seg)) + 1
    for lo, hi in zip(np.r_[0, edges], np.r_[edges, len(seg)]):
        sl = slice(lo, hi)
        if np.sum(w[sl]) > 0:
            out[sl] = whittaker(out[sl], w[sl], lam=lam,
                                prior=None if prior is None else prior[sl], rho=rho)
    return out
