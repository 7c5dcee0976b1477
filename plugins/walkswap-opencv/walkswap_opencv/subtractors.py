"""OpenCV's background subtractors as walkswap background models.

Five of OpenCV's subtractors can give a background image and are wrapped
here: ``mog2`` and ``knn`` from OpenCV's main modules, and ``gsoc``, ``cnt``
and ``lsbp`` from the contrib module ``cv2.bgsegm``.  Two others are left
out on purpose: ``bgsegm.MOG`` cannot return a background image
(``getBackgroundImage`` is not implemented for it), and ``bgsegm.GMG``
returns none (an empty image), so neither can make a clean plate.

How a model runs
----------------
Every model sees the shot once (``passes = 1``): each frame is converted from
walkswap's (H, W, 3) float32 scene-linear RGB to the 8-bit sRGB BGR image
OpenCV's subtractors are tuned for (their thresholds are in 8-bit code
values), handed to ``apply``, and after the last frame the subtractor's
``getBackgroundImage`` is decoded back to scene-linear RGB.  Consequences:

* the plate is quantised to 8-bit sRGB steps, and values outside [0, 1]
  (HDR highlights, negatives from a grade) are clipped; NaN pixels of a
  damaged frame count as black, +inf as white;
* OpenCV's background image is only meaningful once the subtractor has seen
  enough frames: MOG2 and KNN learn over ``history`` frames, GSOC and LSBP
  replace their samples slowly, CNT needs ``minPixelStability`` stable frames
  per pixel.  On a short shot, prefer walkswap's ``histogram-mode``.

Learning rate
-------------
``apply(frame, learningRate)`` means something different to each
subtractor, and some ignore it, so the ``learning_rate`` option (-1 =
automatic, OpenCV's default) is checked per model:

========  ==============================================================
``mog2``  -1: ``1 / min(2 n, history)`` after ``n`` frames.  A rate in
          [0, 1) is the weight of each new frame; 0 freezes the model after
          the first frame (the plate is then the first frame, walker
          included).  1 is refused: it re-initialises the model on every
          frame.
``knn``   -1: as MOG2.  A rate in (0, 1) sets how often samples are
          refreshed.  0 is refused because KNN does not honour it (it keeps
          learning; the refresh intervals come from ``log(1 - rate)``), and
          1 because it re-initialises the model on every frame.
``gsoc``  -1: 0.1 (OpenCV uses 0.1 for anything outside [0, 1]).  A rate in
          [0, 1] blends the matched sample's colour towards the frame and
          drives the moving average of the threshold.  0 does *not* freeze
          the model: samples are still replaced (``replaceRate``,
          ``propagationRate``, blinking suppression).
``cnt``   -1: the full ``maxPixelStability`` credit.  A rate in (0, 1)
          scales ``maxPixelStability``; 0 turns the stability history off
          (as ``useHistory=false``); 1 is refused (re-initialises every
          frame).
``lsbp``  no ``learning_rate`` option: LSBP ignores the rate entirely (its
          update speed follows ``Tlower`` .. ``Tupper``).
========  ==============================================================

The foreground mask
-------------------
Each model also has :meth:`~_SubtractorBackground.foreground`, which runs
one frame through the subtractor and returns its own foreground mask (MOG2's
and KNN's shadows, value 127, count as background).  OpenCV has no
read-only ``apply`` (only MOG2 could freeze with a rate of 0), so computing
a mask also learns the frame, exactly as :meth:`update` does.
"""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np

from walkswap.errors import PluginError, SequenceError
from walkswap.options import Option, validate_options

try:  # walkswap's exact (and fast) 8-bit encoder, where this walkswap has it
    from walkswap.io.color import linear_to_srgb_codes as _linear_to_srgb_codes
except ImportError:  # pragma: no cover - older walkswap
    _linear_to_srgb_codes = None
from walkswap.io.color import linear_to_srgb, srgb_to_linear

__all__ = ["MOG2Background", "KNNBackground", "GSOCBackground", "CNTBackground",
           "LSBPBackground", "CONTRIB_MISSING"]

#: The message (after "plugin 'NAME': ") when cv2.bgsegm is not importable.
CONTRIB_MISSING = ("OpenCV's contrib module (cv2.bgsegm) is missing: "
                   "pip install opencv-contrib-python-headless")

_SRGB8_TO_LINEAR = srgb_to_linear(np.arange(256, dtype=np.float64) / 255.0).astype(np.float32)


def _encode_bgr8(frame: np.ndarray) -> np.ndarray:
    """(H, W, 3) linear RGB -> (H, W, 3) uint8 sRGB BGR, C-contiguous for OpenCV."""
    if _linear_to_srgb_codes is not None:
        codes = _linear_to_srgb_codes(frame, 8)
    else:  # pragma: no cover - older walkswap
        v = np.clip(np.nan_to_num(frame, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
        codes = np.rint(linear_to_srgb(v.astype(np.float64)) * 255.0).astype(np.uint8)
    return np.ascontiguousarray(codes[..., ::-1])


def _decode_bgr8(codes: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 sRGB BGR (or (H, W) grey) -> (H, W, 3) float32 linear RGB."""
    codes = np.asarray(codes)
    if codes.ndim == 2:
        codes = np.repeat(codes[..., None], 3, axis=2)
    return _SRGB8_TO_LINEAR[codes[..., ::-1]]


def _opencv_message(exc: Exception) -> str:
    # cv2.error text spans lines and starts with the source path; the
    # assertion itself is the useful part.
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    for ln in lines:
        if "error:" in ln:
            return ln.split("error:", 1)[1].strip()
    return lines[-1] if lines else type(exc).__name__


def _learning_rate_option(help_text: str) -> Option:
    return Option(-1.0, float, help_text, min=-1.0, max=1.0)


class _SubtractorBackground:
    """Shared machinery: options, colour conversion, frame checks, the mask.

    Subclasses give ``name``, ``options``, :meth:`_create` (the OpenCV
    object(s)) and, if they take a learning rate, :meth:`_rate_problem`.
    """

    name: ClassVar[str] = ""
    api_version: ClassVar[int] = 1
    options: ClassVar[dict] = {}
    passes = 1
    _contrib: ClassVar[bool] = False

    def __init__(self, **options) -> None:
        self.config = validate_options(self.options, options, plugin=self.name)
        if "learning_rate" in self.config:
            rate = self.config["learning_rate"]
            problem = None if rate == -1.0 else self._rate_problem(rate)
            if problem is not None:
                raise PluginError(f"option 'learning_rate': {problem}, got {rate!r}",
                                  plugin=self.name)
        self._check_config()
        if self._contrib and not hasattr(cv2, "bgsegm"):
            raise PluginError(CONTRIB_MISSING, plugin=self.name)
        try:
            self._subtractors = self._create()
        except cv2.error as exc:
            raise PluginError(f"OpenCV refused the options: {_opencv_message(exc)}",
                              plugin=self.name) from None
        self._shape = None
        self._frames = 0

    # -- per model --------------------------------------------------------
    def _create(self) -> list:
        raise NotImplementedError

    def _rate_problem(self, rate: float) -> str | None:
        """Why ``rate`` (not -1) is refused, or None."""
        return None

    def _check_config(self) -> None:
        """Cross-option rules OpenCV would only assert on."""

    def _apply(self, bgr: np.ndarray) -> np.ndarray:
        """Feed one uint8 BGR frame; OpenCV's (H, W) uint8 mask."""
        rate = self.config.get("learning_rate", -1.0)
        return self._subtractors[0].apply(bgr, learningRate=rate)

    def _background_codes(self) -> np.ndarray:
        return self._subtractors[0].getBackgroundImage()

    # -- the protocol -----------------------------------------------------
    def _check_frame(self, frame) -> np.ndarray:
        arr = np.asarray(frame)
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise SequenceError(f"expected an (H, W, 3) frame, got shape {arr.shape}",
                                plugin=self.name)
        if not np.issubdtype(arr.dtype, np.floating):
            raise SequenceError(f"expected float32 scene-linear pixels, got dtype {arr.dtype}",
                                plugin=self.name)
        # OpenCV silently restarts its model on a new size; a shot has one size.
        if self._shape is not None and arr.shape != self._shape:
            raise SequenceError(f"frame size {arr.shape[1]}x{arr.shape[0]} differs from the "
                                f"first frame's {self._shape[1]}x{self._shape[0]}",
                                plugin=self.name)
        return arr

    def foreground(self, frame: np.ndarray) -> np.ndarray:
        """Run one frame through the subtractor and return its foreground mask.

        The frame is learned, as by :meth:`update` (OpenCV has no read-only
        ``apply``); call it on the frames in shot order.

        Parameters
        ----------
        frame : (H, W, 3) ndarray of float32
            Scene-linear RGB, the size of the shot's first frame.

        Returns
        -------
        (H, W) ndarray of bool
            True where the subtractor sees foreground.  Shadows (MOG2 and
            KNN with ``detectShadows``, mask value 127) count as background.
        """
        arr = self._check_frame(frame)
        mask = self._apply(_encode_bgr8(arr))
        self._shape = arr.shape
        self._frames += 1
        return np.asarray(mask) == 255

    def update(self, frame: np.ndarray) -> None:
        """Learn one (H, W, 3) float32 scene-linear frame (frames in shot order)."""
        self.foreground(frame)

    def background(self) -> np.ndarray:
        """The subtractor's background image as an (H, W, 3) float32 linear plate."""
        if self._frames == 0:
            raise PluginError("background() called before any frame", plugin=self.name)
        try:
            codes = self._background_codes()
        except cv2.error as exc:
            raise PluginError(f"OpenCV gave no background image: {_opencv_message(exc)}",
                              plugin=self.name) from None
        if codes is None or np.size(codes) == 0:
            raise PluginError("OpenCV gave an empty background image", plugin=self.name)
        return _decode_bgr8(codes)


class MOG2Background(_SubtractorBackground):
    """OpenCV's MOG2: a per-pixel mixture of Gaussians (Zivkovic 2004/2006).

    The options are ``cv2.createBackgroundSubtractorMOG2``'s and its setters',
    with OpenCV's defaults.  ``history`` (500) is the number of frames the
    model averages over, so on a shot shorter than that every frame weighs in
    about equally and the walker fades into the plate only where they
    linger.  ``varThreshold`` and the shadow options shape the mask
    (:meth:`foreground`) rather than the plate.

    ``learning_rate``: -1 (default) is automatic, ``1 / min(2 n, history)``
    after n frames; a rate in [0, 1) weighs each new frame; 0 freezes the
    model after the first frame; 1 is refused (OpenCV would re-initialise the
    model on every frame).
    """

    name: ClassVar[str] = "mog2"
    options: ClassVar[dict] = {
        "history": Option(500, int, "frames the model learns over", min=1),
        "varThreshold": Option(16.0, float, "squared Mahalanobis distance that makes a pixel "
                               "foreground (mask only)", min=0.0),
        "detectShadows": Option(True, bool, "mark shadows (counted as background in the mask)"),
        "nMixtures": Option(5, int, "Gaussians per pixel", min=1, max=255),
        "backgroundRatio": Option(0.9, float, "weight share of the components that are "
                                  "background", min=0.0, max=1.0),
        "varThresholdGen": Option(9.0, float, "squared distance for a sample to update an "
                                  "existing component", min=0.0),
        "varInit": Option(15.0, float, "initial variance of a new component", min=0.0),
        "varMin": Option(4.0, float, "smallest variance", min=0.0),
        "varMax": Option(75.0, float, "largest variance", min=0.0),
        "complexityReductionThreshold": Option(0.05, float, "prior that prunes components "
                                               "(CT in the paper)", min=0.0),
        "shadowThreshold": Option(0.5, float, "how much darker than the background a shadow "
                                  "may be", min=0.0, max=1.0),
        "learning_rate": _learning_rate_option(
            "-1: automatic (1/min(2n, history)); 0..<1: weight of a new frame, 0 freezes"),
    }

    def _rate_problem(self, rate):
        if not 0.0 <= rate < 1.0:
            return ("MOG2 takes -1 (automatic) or a rate in [0, 1); "
                    "1 re-initialises the model on every frame")
        return None

    def _check_config(self):
        c = self.config
        if not c["varMin"] <= c["varInit"] <= c["varMax"]:
            raise PluginError(f"options 'varMin' <= 'varInit' <= 'varMax' expected, got "
                              f"{c['varMin']}, {c['varInit']}, {c['varMax']}", plugin=self.name)

    def _create(self):
        c = self.config
        sub = cv2.createBackgroundSubtractorMOG2(history=c["history"],
                                                 varThreshold=c["varThreshold"],
                                                 detectShadows=c["detectShadows"])
        sub.setNMixtures(c["nMixtures"])
        sub.setBackgroundRatio(c["backgroundRatio"])
        sub.setVarThresholdGen(c["varThresholdGen"])
        sub.setVarInit(c["varInit"])
        sub.setVarMin(c["varMin"])
        sub.setVarMax(c["varMax"])
        sub.setComplexityReductionThreshold(c["complexityReductionThreshold"])
        sub.setShadowThreshold(c["shadowThreshold"])
        return [sub]


class KNNBackground(_SubtractorBackground):
    """OpenCV's KNN: per-pixel sample sets, a k-nearest-neighbours vote (Zivkovic 2006).

    The options are ``cv2.createBackgroundSubtractorKNN``'s and its setters',
    with OpenCV's defaults.  ``dist2Threshold`` and the shadow options shape
    the mask (:meth:`foreground`) rather than the plate.

    ``learning_rate``: -1 (default) is automatic, as MOG2's; a rate in
    (0, 1) sets how often the short, mid and long sample sets are refreshed.
    0 is refused because KNN does not honour it (it keeps learning at an
    undefined speed) and 1 because OpenCV re-initialises the model on every
    frame at 1 (the plate would be black).
    """

    name: ClassVar[str] = "knn"
    options: ClassVar[dict] = {
        "history": Option(500, int, "frames the model learns over", min=1),
        "dist2Threshold": Option(400.0, float, "squared distance (8-bit codes) that makes a "
                                 "sample a neighbour (mask only)", min=0.0),
        "detectShadows": Option(True, bool, "mark shadows (counted as background in the mask)"),
        "kNNSamples": Option(2, int, "neighbours needed for background", min=1),
        "NSamples": Option(7, int, "samples kept per pixel and set", min=1),
        "shadowThreshold": Option(0.5, float, "how much darker than the background a shadow "
                                  "may be", min=0.0, max=1.0),
        "learning_rate": _learning_rate_option(
            "-1: automatic (1/min(2n, history)); 0<..<1: sample refresh rate (0 and 1 refused)"),
    }

    def _rate_problem(self, rate):
        if not 0.0 < rate < 1.0:
            return ("KNN takes -1 (automatic) or a rate in (0, 1): OpenCV's KNN ignores 0 "
                    "and re-initialises its model at 1")
        return None

    def _check_config(self):
        if self.config["kNNSamples"] > self.config["NSamples"]:
            raise PluginError(f"option 'kNNSamples' ({self.config['kNNSamples']}) must not "
                              f"exceed 'NSamples' ({self.config['NSamples']})", plugin=self.name)

    def _create(self):
        c = self.config
        sub = cv2.createBackgroundSubtractorKNN(history=c["history"],
                                                dist2Threshold=c["dist2Threshold"],
                                                detectShadows=c["detectShadows"])
        sub.setkNNSamples(c["kNNSamples"])
        sub.setNSamples(c["NSamples"])
        sub.setShadowThreshold(c["shadowThreshold"])
        return [sub]


_MC_HELP = "camera motion compensation: 0 none, 1 Lucas-Kanade (walkswap assumes a fixed camera)"
_NOISE_BG = "strength of the mask's noise removal for background points"
_NOISE_FG = "strength of the mask's noise removal for foreground points"


class GSOCBackground(_SubtractorBackground):
    """OpenCV contrib's GSOC (``cv2.bgsegm``): per-pixel colour samples with hit counts.

    The options are ``cv2.bgsegm.createBackgroundSubtractorGSOC``'s, with
    OpenCV's defaults (the misspelling ``Supression`` is OpenCV's).  The
    background image is the mean of each pixel's samples that have at least
    ``hitsThreshold`` hits, so it changes slowly: a sample of the walker
    replaces an old one with probability ``replaceRate`` per frame.

    ``learning_rate``: -1 (default) is OpenCV's automatic 0.1; a rate in
    [0, 1] blends the matched sample towards the frame and drives the
    threshold's moving average.  0 does not freeze the model (samples are
    still replaced).

    Raises :class:`~walkswap.errors.PluginError` at construction when
    ``cv2.bgsegm`` is missing.
    """

    name: ClassVar[str] = "gsoc"
    _contrib = True
    options: ClassVar[dict] = {
        "mc": Option(0, int, _MC_HELP, choices=(0, 1)),
        "nSamples": Option(20, int, "samples per pixel", min=2, max=1023),
        "replaceRate": Option(0.003, float, "probability of replacing an old sample "
                              "(how fast the model updates)", min=0.0, max=1.0),
        "propagationRate": Option(0.01, float, "probability of propagating a sample to the "
                                  "neighbours", min=0.0, max=1.0),
        "hitsThreshold": Option(32, int, "hits before a sample counts as background", min=0),
        "alpha": Option(0.01, float, "scale of the threshold", min=0.0),
        "beta": Option(0.0022, float, "bias of the threshold", min=0.0),
        "blinkingSupressionDecay": Option(0.1, float, "decay of the blinking suppression, "
                                          "0 < d < 1", min=0.0, max=1.0),
        "blinkingSupressionMultiplier": Option(0.1, float, "multiplier of the blinking "
                                               "suppression", min=0.0),
        "noiseRemovalThresholdFacBG": Option(0.0004, float, _NOISE_BG, min=0.0, max=0.5),
        "noiseRemovalThresholdFacFG": Option(0.0008, float, _NOISE_FG, min=0.0, max=0.5),
        "learning_rate": _learning_rate_option(
            "-1: automatic (0.1); 0..1: blend of the matched sample (0 does not freeze)"),
    }

    def _rate_problem(self, rate):
        if not 0.0 <= rate <= 1.0:
            return "GSOC takes -1 (automatic, 0.1) or a rate in [0, 1]"
        return None

    def _check_config(self):
        c = self.config
        if not 0.0 < c["blinkingSupressionDecay"] < 1.0:
            raise PluginError("option 'blinkingSupressionDecay': must be strictly between 0 "
                              f"and 1, got {c['blinkingSupressionDecay']!r}", plugin=self.name)
        for key in ("noiseRemovalThresholdFacBG", "noiseRemovalThresholdFacFG"):
            if not c[key] < 0.5:
                raise PluginError(f"option {key!r}: must be < 0.5, got {c[key]!r}",
                                  plugin=self.name)

    def _create(self):
        c = self.config
        return [cv2.bgsegm.createBackgroundSubtractorGSOC(
            mc=c["mc"], nSamples=c["nSamples"], replaceRate=c["replaceRate"],
            propagationRate=c["propagationRate"], hitsThreshold=c["hitsThreshold"],
            alpha=c["alpha"], beta=c["beta"],
            blinkingSupressionDecay=c["blinkingSupressionDecay"],
            blinkingSupressionMultiplier=c["blinkingSupressionMultiplier"],
            noiseRemovalThresholdFacBG=c["noiseRemovalThresholdFacBG"],
            noiseRemovalThresholdFacFG=c["noiseRemovalThresholdFacFG"])]


class LSBPBackground(_SubtractorBackground):
    """OpenCV contrib's LSBP (``cv2.bgsegm``): colour samples with local SVD binary patterns.

    The options are ``cv2.bgsegm.createBackgroundSubtractorLSBP``'s, with
    OpenCV's defaults (Guo et al. 2016).  A background pixel replaces one of
    its samples with probability ``1/T`` per frame, where ``T`` moves
    between ``Tlower`` and ``Tupper``, so the background image follows the
    shot slowly.

    There is no ``learning_rate`` option: OpenCV's LSBP accepts the argument
    and ignores it.

    Raises :class:`~walkswap.errors.PluginError` at construction when
    ``cv2.bgsegm`` is missing.
    """

    name: ClassVar[str] = "lsbp"
    _contrib = True
    options: ClassVar[dict] = {
        "mc": Option(0, int, _MC_HELP, choices=(0, 1)),
        "nSamples": Option(20, int, "samples per pixel", min=2, max=1023),
        "LSBPRadius": Option(16, int, "radius of the LSBP descriptor (pixels)", min=1),
        "Tlower": Option(2.0, float, "lower bound of the update period T", min=0.0),
        "Tupper": Option(32.0, float, "upper bound of the update period T", min=0.0),
        "Tinc": Option(1.0, float, "increase of T on foreground", min=0.0),
        "Tdec": Option(0.05, float, "decrease of T on background", min=0.0),
        "Rscale": Option(10.0, float, "scale of the distance threshold", min=0.0),
        "Rincdec": Option(0.005, float, "step of the distance threshold", min=0.0),
        "noiseRemovalThresholdFacBG": Option(0.0004, float, _NOISE_BG, min=0.0, max=0.5),
        "noiseRemovalThresholdFacFG": Option(0.0008, float, _NOISE_FG, min=0.0, max=0.5),
        "LSBPthreshold": Option(8, int, "Hamming distance for matching LSBP strings",
                                min=0, max=32),
        "minCount": Option(2, int, "matching samples needed for background", min=1),
    }

    def _check_config(self):
        c = self.config
        if not 0.0 < c["Tlower"] < c["Tupper"]:
            raise PluginError(f"options 'Tlower' and 'Tupper': need 0 < Tlower < Tupper, got "
                              f"{c['Tlower']} and {c['Tupper']}", plugin=self.name)
        for key in ("noiseRemovalThresholdFacBG", "noiseRemovalThresholdFacFG"):
            if not c[key] < 0.5:
                raise PluginError(f"option {key!r}: must be < 0.5, got {c[key]!r}",
                                  plugin=self.name)

    def _create(self):
        c = self.config
        return [cv2.bgsegm.createBackgroundSubtractorLSBP(
            mc=c["mc"], nSamples=c["nSamples"], LSBPRadius=c["LSBPRadius"],
            Tlower=c["Tlower"], Tupper=c["Tupper"], Tinc=c["Tinc"], Tdec=c["Tdec"],
            Rscale=c["Rscale"], Rincdec=c["Rincdec"],
            noiseRemovalThresholdFacBG=c["noiseRemovalThresholdFacBG"],
            noiseRemovalThresholdFacFG=c["noiseRemovalThresholdFacFG"],
            LSBPthreshold=c["LSBPthreshold"], minCount=c["minCount"])]

    def _apply(self, bgr):
        # The rate is ignored by OpenCV; -1 says so.
        return self._subtractors[0].apply(bgr, learningRate=-1.0)


class CNTBackground(_SubtractorBackground):
    """OpenCV contrib's CNT (``cv2.bgsegm``): counts how long each pixel stays stable.

    The options are ``cv2.bgsegm.createBackgroundSubtractorCNT``'s, with
    OpenCV's defaults, plus ``per_channel``.  OpenCV's CNT works on one
    channel (it turns a colour frame grey), which gives a grey plate; with
    ``per_channel`` (the default) one CNT runs on each of the B, G and R
    channels, which gives a colour plate, and a pixel is foreground where any
    channel is.  A pixel's background value is its last value that stayed
    within a small threshold for ``minPixelStability`` frames.

    ``learning_rate``: -1 (default) gives a stable pixel the full
    ``maxPixelStability`` credit; a rate in (0, 1) scales that credit; 0
    turns the history off (as ``useHistory=false``); 1 is refused (OpenCV
    would re-initialise the model on every frame).

    Raises :class:`~walkswap.errors.PluginError` at construction when
    ``cv2.bgsegm`` is missing.
    """

    name: ClassVar[str] = "cnt"
    _contrib = True
    options: ClassVar[dict] = {
        "minPixelStability": Option(15, int, "frames a value must stay to count as stable",
                                    min=1),
        "useHistory": Option(True, bool, "give long-stable pixels extra credit"),
        "maxPixelStability": Option(900, int, "largest credit for a long-stable pixel (frames)",
                                    min=1),
        "isParallel": Option(True, bool, "let OpenCV run rows in parallel"),
        "per_channel": Option(True, bool, "one CNT per colour channel (colour plate); false: "
                              "OpenCV's grey CNT (grey plate)"),
        "learning_rate": _learning_rate_option(
            "-1: full maxPixelStability; 0<..<1: scales it; 0: no history (1 refused)"),
    }

    def _rate_problem(self, rate):
        if not 0.0 <= rate < 1.0:
            return ("CNT takes -1 (automatic) or a rate in [0, 1); "
                    "1 re-initialises the model on every frame")
        return None

    def _create(self):
        c = self.config
        n = 3 if c["per_channel"] else 1
        return [cv2.bgsegm.createBackgroundSubtractorCNT(
            minPixelStability=c["minPixelStability"], useHistory=c["useHistory"],
            maxPixelStability=c["maxPixelStability"], isParallel=c["isParallel"])
            for _ in range(n)]

    def _apply(self, bgr):
        rate = self.config["learning_rate"]
        if len(self._subtractors) == 1:
            grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
            return self._subtractors[0].apply(grey, learningRate=rate)
        masks = [sub.apply(np.ascontiguousarray(bgr[..., k]), learningRate=rate)
                 for k, sub in enumerate(self._subtractors)]
        return np.maximum.reduce(masks)

    def _background_codes(self):
        planes = [np.asarray(sub.getBackgroundImage()) for sub in self._subtractors]
        if len(planes) == 1:
            return planes[0]
        return np.dstack([p if p.ndim == 2 else p[..., 0] for p in planes])
