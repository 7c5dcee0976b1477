"""Annealed particle filter matcher (Deutscher & Reid's layered annealing).

Per frame, a weighted set of ``particles`` poses (nine parameters each,
metres / degrees in :data:`walkswap.body.PARAM_NAMES` order) is propagated
from the previous frame's set and refined in ``layers`` annealing layers:

1. **Propagation.**  The previous frame's final weighted set is resampled
   (systematic resampling) and each particle moves by the damped velocity of
   the estimate, ``velocity * (x̂[t-1] − x̂[t-2])`` (0 until two frames are
   fitted), plus Gaussian noise of standard deviation ``noise * σ`` with the
   per-parameter ``σ`` of :data:`PROPAGATION_SIGMA` (position in metres,
   angles in degrees).
2. **Annealing layers** ``m = 1 … layers``.  Each particle gets the energy
   ``E = (4|S∩M| − |S| − |M|) / |S|`` (the built-in matchers' E_model,
   normalised by the matte area) plus the optional walking prior below, and
   the weight ``w ∝ exp(β_m · E)``.  ``β_m`` is found by bisection so that
   the particle survival rate ``(Σw)² / (M Σw²)`` equals ``alpha``; β
   therefore grows layer by layer as the set concentrates.  Between layers
   the set is resampled by its weights and diffused with noise
   ``noise * σ * alpha ** (m / 2)`` (the covariance shrinks by the survival
   rate, as in Deutscher & Reid).
3. **Output.**  ``output="mean"`` (default): the weighted mean of the final
   layer's particles; ``output="best"``: its highest-energy particle.  The
   score is the silhouette IoU ``|S∩M| / |S∪M|`` of that output pose.

Walking prior (``walking_prior=True``, default):

- knee and elbow flexions are hard-clipped at 0 (never bent backwards); all
  parameters are clipped to the same ranges as the built-in ``global``
  matcher in any case, so this part is always on;
- a temporal-consistency term is added to E:
  ``− prior_weight · mean_j ((θ_j − θ̂_j) / prior_sigma_deg)²`` over the four
  leg angles ``j`` (hip_l, hip_r, knee_l, knee_r), where ``θ̂`` is the
  constant-velocity prediction of the previous estimate,
  ``x̂[t-1] + velocity · (x̂[t-1] − x̂[t-2])``.  A swap of the legs at a
  crossing reverses both hips' velocities, which this term penalises, so each
  leg keeps its identity through the crossing even where the silhouette
  cannot tell the legs apart.  It is off in a track's first frame.

Frames whose matte area (at the processing scale) is below ``min_area_frac``
times the median area (and below 10 px) are ``"no person"``: NaN parameters,
score 0; the filter restarts after them.  The first frame of a track starts
from a standing pose slid along the walking line onto the matte (a 1-D
search, as the ``global`` matcher does) with the limbs of :data:`NEUTRAL_POSE`,
spread by :data:`INITIAL_SPREAD`, and anneals with twice the layers.
"""

from __future__ import annotations

import numpy as np

from walkswap.body.gait import estimate_gait_period
from walkswap.body.model import PARAM_NAMES, BodyModel
from walkswap.match.base import (API_VERSION, MatchProblem, MatchResult, frame_score,
                                 per_frame_result, processing_mattes, slide_onto_matte)
from walkswap.options import Option, validate_options

__all__ = ["AnnealedParticleFilter", "PROPAGATION_SIGMA", "INITIAL_SPREAD", "NEUTRAL_POSE"]

#: Frame-to-frame propagation noise per parameter (m / deg).
PROPAGATION_SIGMA = np.array([0.04, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 12.0, 12.0])
#: Spread of the first frame's particle cloud per parameter (m / deg).
INITIAL_SPREAD = np.array([0.12, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 25.0, 25.0])
#: Limbs of the first frame's starting pose (deg): arms hanging with a slight
#: elbow bend, legs together with a slight knee bend.
NEUTRAL_POSE = np.array([0.0, 0.0, 0.0, 15.0, 15.0, 0.0, 0.0, 10.0, 10.0])
_LOWER = np.array([-np.inf, -90.0, -90.0, 0.0, 0.0, -60.0, -60.0, 0.0, 0.0])
_UPPER = np.array([np.inf, 90.0, 90.0, 150.0, 150.0, 80.0, 80.0, 130.0, 130.0])
_LEGS = np.array([5, 6, 7, 8])


class AnnealedParticleFilter:
    """Annealed particle filter over the nine parameters (see the module docstring)."""

    name = "annealing"
    api_version = API_VERSION
    options = {
        "particles": Option(200, int, "particles per frame", min=4, max=100000),
        "layers": Option(6, int, "annealing layers per frame", min=1, max=100),
        "alpha": Option(0.5, float, "particle survival rate per layer", min=0.05, max=0.95),
        "noise": Option(1.0, float, "scale of the propagation noise", min=0.01, max=10.0),
        "velocity": Option(0.5, float, "damping of the constant-velocity prediction "
                           "(0: none)", min=0.0, max=1.0),
        "walking_prior": Option(True, bool, "leg temporal-consistency term "
                                "(keeps leg identities through crossings)"),
        "prior_weight": Option(0.1, float, "weight of the temporal-consistency term "
                               "(energy units)", min=0.0, max=100.0),
        "prior_sigma_deg": Option(20.0, float, "leg-angle deviation from the prediction "
                                  "that costs prior_weight (deg)", min=0.1, max=180.0),
        "output": Option("mean", str, "per-frame estimate: weighted mean of the final "
                         "layer or its best particle", choices=("mean", "best")),
        "target_height_px": Option(110, int, "walker height in processing pixels",
                                   min=40, max=600),
        "seed": Option(0, int, "random seed"),
        "min_area_frac": Option(0.25, float, "matte area below this fraction of the "
                                "median is 'no person'", min=0.0, max=1.0),
    }

    def __init__(self, **options):
        self.config = validate_options(self.options, options, plugin=self.name)

    def fit(self, problem: MatchProblem, *, progress=None) -> MatchResult:
        """Fit every frame of ``problem``.

        Parameters
        ----------
        problem : MatchProblem
        progress : callable, optional
            Called as ``progress(done, total)`` in frames.

        Returns
        -------
        MatchResult
            ``params`` (N, 9) in m / deg (NaN for "no person" frames),
            ``scores`` (N,) IoU in [0, 1], ``evaluations`` silhouettes drawn.
        """
        cfg = self.config
        rng = np.random.default_rng(cfg["seed"])
        setup = problem.setup
        body = BodyModel(setup.height_m)
        n = len(problem.frames)
        raster, small, empty = processing_mattes(problem,
                                                 target_height_px=cfg["target_height_px"],
                                                 min_area_frac=cfg["min_area_frac"])
        params = np.full((n, 9), np.nan)
        scores = np.zeros(n)
        reasons = [None] * n
        m_count, layers, alpha = cfg["particles"], cfg["layers"], cfg["alpha"]
        sigma = PROPAGATION_SIGMA * cfg["noise"]
        particles = weights = None
        history: list[np.ndarray] = []          # estimates of the current track
        for i in range(n):
            if empty[i]:
                reasons[i] = "no person"
                particles = weights = None
                history = []
                if progress is not None:
                    progress(i + 1, n)
                continue
            matte = small[i]
            pred = None
            if particles is None:
                start = self._initial(raster, matte)
                x = start + rng.normal(size=(m_count, 9)) * INITIAL_SPREAD
                x[0] = start
                base, n_layers = INITIAL_SPREAD, 2 * layers
            else:
                vel = (cfg["velocity"] * (history[-1] - history[-2])
                       if len(history) >= 2 else np.zeros(9))
                x = particles[_systematic(weights, m_count, rng)] + vel
                x = x + rng.normal(size=x.shape) * sigma
                base, n_layers = sigma, layers
                if cfg["walking_prior"]:
                    pred = history[-1] + vel
            x = np.clip(x, _LOWER, _UPPER)
            for layer in range(n_layers):
                e = self._energy(raster, x, matte)
                if pred is not None and cfg["prior_weight"] > 0:
                    d = (x[:, _LEGS] - pred[_LEGS]) / cfg["prior_sigma_deg"]
                    e = e - cfg["prior_weight"] * np.mean(d * d, axis=1)
                w = _weights(e, alpha)
                if layer == n_layers - 1:
                    break
                x = x[_systematic(w, m_count, rng)]
                x = x + rng.normal(size=x.shape) * base * alpha ** ((layer + 1) / 2)
                x = np.clip(x, _LOWER, _UPPER)
            est = w @ x if cfg["output"] == "mean" else x[int(np.argmax(e))]
            est = np.clip(est, _LOWER, _UPPER)
            particles, weights = x, w
            history.append(est)
            params[i] = est
            scores[i] = frame_score(raster, est, matte)
            if progress is not None:
                progress(i + 1, n)
        return per_frame_result(params, scores, reasons, body=body, raster=raster,
                                period_frames=_period(params, setup))

    @staticmethod
    def _energy(raster, cand, matte):
        """Normalised E_model ``(4|S∩M| − |S| − |M|) / |S|`` per candidate, (K,)."""
        counts = raster.score(cand, matte).astype(float)
        a, s, m = counts[:, 0], counts[:, 1], counts[:, 2]
        return (4 * a - s - m) / np.maximum(s, 1.0)

    @staticmethod
    def _initial(raster, matte):
        """A neutral walking pose slid along the walking line onto the matte, (9,)."""
        start = NEUTRAL_POSE.copy()
        start[0] = slide_onto_matte(raster, matte)
        return start


def _weights(e, alpha):
    """Normalised weights ``exp(β e)`` with survival rate ``alpha``, (K,)."""
    e = np.asarray(e, float) - np.max(e)
    k = len(e)

    def survival(beta):
        w = np.exp(beta * e)
        return w.sum() ** 2 / (k * np.dot(w, w))

    lo, hi = 0.0, 1.0
    # survival falls monotonically from 1 (β = 0) towards 1/k; grow hi past alpha
    while survival(hi) > alpha and hi < 1e12:
        lo, hi = hi, hi * 4.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if survival(mid) > alpha:
            lo = mid
        else:
            hi = mid
    w = np.exp(hi * e)
    return w / w.sum()


def _systematic(w, k, rng):
    """Systematic resampling: k indices drawn by the weights ``w``."""
    c = np.cumsum(w)
    c[-1] = 1.0
    return np.searchsorted(c, (rng.random() + np.arange(k)) / k)


def _period(params, setup):
    """Gait cycle (frames) from the hips' difference, or None when not found."""
    sig = params[:, 5] - params[:, 6]
    if np.count_nonzero(np.isfinite(sig)) < 16:
        return None
    got = estimate_gait_period(sig, fps=float(setup.fps), signal_kind="cycle")
    if not np.isfinite(got.cycle_frames) or got.confidence < 0.3:
        return None
    return float(got.cycle_frames)


assert len(PARAM_NAMES) == 9
