"""Occluder masks: static objects of the plate that stand in front of the walker.

Where a pillar hides the walker, the composite must draw the plate back over
the avatar (docs/design.md §7).  The mask is either given (an image, or polygons
in plate pixels) or estimated: over the shot, the pixels where the fitted
model says "body" but the matte consistently says "background" are where
something static hides the walker.  The raw evidence is cleaned up and then
snapped to the clean plate's edges with GrabCut, so the mask follows the
object's outline rather than the model's.
"""

from __future__ import annotations

import numpy as np

from walkswap.errors import InputError

__all__ = ["estimate_occlusion", "polygon_mask", "occlusion_evidence"]


def polygon_mask(polygons, width: int, height: int) -> np.ndarray:
    """A (H, W) bool mask from polygons in plate pixels ``[[[x, y], ...], ...]``."""
    import cv2

    mask = np.zeros((height, width), np.uint8)
    for i, poly in enumerate(polygons):
        pts = np.asarray(poly, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
            raise InputError(f"occlusion polygon {i}: expected at least 3 [x, y] points")
        cv2.fillPoly(mask, [np.round(pts * 16).astype(np.int32)], 1, cv2.LINE_8, 4)
    return mask.astype(bool)


def occlusion_evidence(mattes, models) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel: frames the model covers, and of those, frames the matte is empty.

    Parameters
    ----------
    mattes, models : iterables of (H, W) bool
        The walker's matte and the fitted model's silhouette per frame.

    Returns
    -------
    covered, hidden : (H, W) int ndarrays
    """
    covered = hidden = None
    for matte, model in zip(mattes, models):
        if covered is None:
            covered = np.zeros(model.shape, np.int32)
            hidden = np.zeros(model.shape, np.int32)
        covered += model
        hidden += model & ~matte
    if covered is None:
        raise InputError("no frames to estimate the occlusion from")
    return covered, hidden


def estimate_occlusion(plate, mattes, models, *, min_frames: int = 3,
                       hidden_frac: float = 0.9, min_area_frac: float = 0.002,
                       refine: bool = True) -> np.ndarray:
    """Estimate the mask of static occluders in front of the walker.

    Parameters
    ----------
    plate : (H, W, 3) float32
        The clean plate, scene-linear (for snapping the mask to its edges).
    mattes, models : sequences of (H, W) bool
        Matte and fitted model silhouette per frame (same frames).
    min_frames : int
        A pixel needs the model over it in at least this many frames.
    hidden_frac : float
        ... and the matte empty in at least this fraction of them.
    min_area_frac : float
        Components smaller than this fraction of the frame are dropped
        (misfits along the model's outline, not objects).
    refine : bool
        Snap the mask to the plate's edges with GrabCut.

    Returns
    -------
    (H, W) bool ndarray
    """
    import cv2

    covered, hidden = occlusion_evidence(mattes, models)
    h, w = covered.shape
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = hidden / np.maximum(covered, 1)
    raw = (covered >= min_frames) & (frac >= hidden_frac)
    # A model a little wider than the walker leaves thin rims; an object is
    # a solid region.  Open away the rims, keep large components.
    k = max(3, int(round(0.006 * max(h, w))) | 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    mask = cv2.morphologyEx(raw.astype(np.uint8), cv2.MORPH_OPEN, kernel)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    keep = np.zeros(n, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area_frac * h * w
    mask = keep[labels]
    if not mask.any() or not refine:
        return mask
    refined = _grabcut_refine(plate, mask, covered >= min_frames)
    # GrabCut can run a thin spur along a strong plate edge next to the
    # object (a skirting board behind the walker): open it away again, as
    # the evidence was, and keep only what still touches the evidence.
    refined = cv2.morphologyEx(refined.astype(np.uint8), cv2.MORPH_OPEN, kernel)
    n, labels = cv2.connectedComponents(refined, connectivity=8)
    touching = np.zeros(n, bool)
    touching[np.unique(labels[mask & (labels > 0)])] = True
    refined = touching[labels]
    # The object's antialiased rim belongs to it: one pixel of margin so the
    # avatar never shows through the outline.
    return cv2.dilate(refined.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


def _grabcut_refine(plate, mask, walked) -> np.ndarray:
    """Follow the occluder's outline on the clean plate.

    GrabCut runs in a band around the evidence: the eroded evidence is sure
    foreground; pixels the walker crossed with the matte showing the walker
    (evidence absent) and everything far from the evidence are background.
    """
    import cv2

    from walkswap.io.color import linear_to_srgb_codes

    img = linear_to_srgb_codes(plate, 8)
    img = np.ascontiguousarray(img[..., ::-1])
    h, w = mask.shape
    # wide enough to follow the object past the evidence (an avatar may be
    # taller or wider than the walker was)
    band = max(5, int(round(0.06 * max(h, w))))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band + 1, 2 * band + 1))
    m8 = mask.astype(np.uint8)
    near = cv2.dilate(m8, kernel).astype(bool)
    core = cv2.erode(m8, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))).astype(bool)
    gc = np.full((h, w), cv2.GC_BGD, np.uint8)
    gc[near] = cv2.GC_PR_BGD
    gc[mask] = cv2.GC_PR_FGD
    gc[core] = cv2.GC_FGD
    # where the walker was seen, nothing stood in front of it
    seen = walked & ~near
    gc[seen] = cv2.GC_BGD
    ys, xs = np.nonzero(near)
    y0, y1 = max(ys.min() - band, 0), min(ys.max() + band + 1, h)
    x0, x1 = max(xs.min() - band, 0), min(xs.max() + band + 1, w)
    sub = gc[y0:y1, x0:x1].copy()
    bgd = np.zeros((1, 65), np.float64)
    fgd = np.zeros((1, 65), np.float64)
    # GrabCut seeds its colour models from OpenCV's global RNG: fix it, so a
    # resumed run (a fresh process) gives the same mask as an unbroken one.
    cv2.setRNGSeed(12345)
    try:
        cv2.grabCut(np.ascontiguousarray(img[y0:y1, x0:x1]), sub, None, bgd, fgd, 4,
                    cv2.GC_INIT_WITH_MASK)
    except cv2.error:
        return mask
    out = np.zeros((h, w), bool)
    out[y0:y1, x0:x1] = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
    return out
