"""Model-guided matte refinement: the fitted body's silhouette as a prior for GrabCut.

The difference matte (:mod:`walkswap.matte`) knows only where a frame differs
from the clean plate.  On real footage that is wrong in two ways a
compositor sees at once: clothing the colour of the background leaves holes
(dark trousers on dark asphalt), and things that differ from the plate
without being the walker join it (a hard sun shadow, a dog on a lead, a
reflection in a polished floor).  After tracking, walkswap knows where the
body is; this module uses that knowledge to segment each frame again with a
colour model (OpenCV's GrabCut, Rother et al. 2004) initialised from both:

* **sure walker**: the matte inside the model's silhouette shrunk by a few
  percent of its height (both agree, away from the edge);
* **probably walker**: the matte within a band around the model, and the
  model's own pixels the matte missed (a hole the colour model may fill);
* **probably background**: a wider band around the model;
* **sure background**: everything further away, the matte's pixels there
  included (a shadow or a dog beyond the band is cut away without asking
  the colour model) where they are joined to the body's pieces; a piece of
  the matte that nowhere comes near the body (another walker not fitted in
  this frame) is left as it is.

The result keeps only the components that touch the sure-walker core, so a
blob GrabCut grew into the background cannot survive on its own.  Frames
without a fitted model keep their difference matte unchanged.

The refined matte is what the track stage writes as the final ``matte``
pass (see docs/compositing.md).
"""

from __future__ import annotations

import cv2
import numpy as np

from walkswap.io.color import linear_to_srgb_codes

__all__ = ["refine_matte"]


def _disk(radius: int) -> np.ndarray:
    r = max(1, int(radius))
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


_GRABCUT_SEED = 12345


def _dilate_disk(mask: np.ndarray, radius: int) -> np.ndarray:
    """``cv2.dilate(mask, _disk(radius))``, the same pixels, faster for a wide disk.

    The disk is a stack of centred rows of pixels: the dilation is the
    union, over the disk's rows, of the mask dilated along the row
    (OpenCV's fast rectangular case) and shifted by the row's offset.
    """
    disk = _disk(radius)
    if radius < 12:
        return cv2.dilate(mask, disk)
    r = disk.shape[0] // 2
    half = disk.sum(axis=1) // 2                 # each row: centred, 2 * half + 1 wide
    h = mask.shape[0]
    out = np.zeros_like(mask)
    along = {}
    for i, w in enumerate(half):
        d = along.get(int(w))
        if d is None:
            d = along[int(w)] = cv2.dilate(mask, np.ones((1, 2 * int(w) + 1), np.uint8))
        dy = i - r
        if abs(dy) >= h:
            continue
        if dy >= 0:
            np.bitwise_or(out[:h - dy], d[dy:], out=out[:h - dy])
        else:
            np.bitwise_or(out[-dy:], d[:h + dy], out=out[-dy:])
    return out


def refine_matte(frame: np.ndarray, matte: np.ndarray, model: np.ndarray, *,
                 core: float = 0.03, band: float = 0.06, iterations: int = 3,
                 work_px: int = 160) -> np.ndarray:
    """Refine one frame's matte with the fitted body's silhouette as a prior.

    Parameters
    ----------
    frame : (H, W, 3) ndarray of float32
        The plate frame, scene-linear.
    matte : (H, W) array_like of bool
        The difference matte of that frame.
    model : (H, W) array_like of bool
        The fitted body model's silhouette in that frame (empty where the
        frame was not fitted).
    core : float
        How far the model is shrunk for the sure-walker core, as a fraction
        of the model's height in the image.
    band : float
        Width of the probably-walker band around the model, same unit; the
        probably-background band is twice as wide.
    iterations : int
        GrabCut iterations.
    work_px : int
        GrabCut runs on the crop scaled so the model is this many pixels
        tall (never enlarged).

    Returns
    -------
    (H, W) ndarray of bool
    """
    frame = np.asarray(frame)
    matte = np.asarray(matte, dtype=bool)
    model = np.asarray(model, dtype=bool)
    if frame.ndim != 3 or frame.shape[2] < 3:
        raise ValueError(f"frame must be (H, W, 3), got shape {frame.shape}")
    if matte.shape != frame.shape[:2] or model.shape != matte.shape:
        raise ValueError(f"frame {frame.shape[:2]}, matte {matte.shape} and model "
                         f"{model.shape} must have the same size")
    rows = np.flatnonzero(model.any(axis=1))
    if rows.size == 0:
        return matte.copy()
    height_px = float(rows[-1] - rows[0] + 1)
    r_core = max(1, int(round(core * height_px)))
    r_band = max(2, int(round(band * height_px)))

    # Everything below happens within the model's box grown by the widest
    # band (the furthest any of the masks reaches; the image's edges clip
    # it as they clip the full frame's masks): the same masks as over the
    # whole frame, for the cost of the box.
    cols = np.flatnonzero(model[rows[0]:rows[-1] + 1].any(axis=0))
    reach = 2 * r_band + 2
    H, W = matte.shape
    by0, by1 = max(0, rows[0] - reach), min(H, rows[-1] + 1 + reach)
    bx0, bx1 = max(0, cols[0] - reach), min(W, cols[-1] + 1 + reach)
    box = (slice(by0, by1), slice(bx0, bx1))
    m8 = np.ascontiguousarray(model[box], dtype=np.uint8)
    mat = matte[box]
    inner = cv2.erode(m8, _disk(r_core)).astype(bool)
    near = _dilate_disk(m8, r_band).astype(bool)
    ring = _dilate_disk(m8, 2 * r_band).astype(bool)
    hull = cv2.dilate(m8, _disk(r_core)).astype(bool)
    sure = inner & mat
    if not sure.any():                       # model and matte disagree entirely: keep the matte
        return matte.copy()

    gc = np.full(mat.shape, cv2.GC_BGD, np.uint8)
    gc[ring] = cv2.GC_PR_BGD
    gc[(mat & near) | model[box]] = cv2.GC_PR_FGD
    gc[sure] = cv2.GC_FGD

    # GrabCut on the crop around the outer band (its colour models stay
    # local), scaled so the model is about ``work_px`` tall: GrabCut's cost
    # grows with the pixel count, and the colour models need no more.
    rr = np.flatnonzero(ring.any(axis=1))
    rc = np.flatnonzero(ring.any(axis=0))
    y0, y1 = max(0, rr[0] - 1), min(mat.shape[0], rr[-1] + 2)
    x0, x1 = max(0, rc[0] - 1), min(mat.shape[1], rc[-1] + 2)
    scale = min(1.0, work_px / height_px)
    size = (max(1, int(round((x1 - x0) * scale))), max(1, int(round((y1 - y0) * scale))))
    img = linear_to_srgb_codes(frame[by0 + y0:by0 + y1, bx0 + x0:bx0 + x1, :3], 8) \
        .astype(np.uint8)[:, :, ::-1]
    sub = np.ascontiguousarray(gc[y0:y1, x0:x1])
    if scale < 1.0:
        img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        sub = cv2.resize(sub, size, interpolation=cv2.INTER_NEAREST)
    bgd = np.zeros((1, 65), np.float64)
    fgd = np.zeros((1, 65), np.float64)
    # grabCut seeds its colour models with k-means from OpenCV's per-thread
    # random generator: seeded here, a frame's result does not depend on what
    # the thread (or process: a frame chunk) ran before it.
    cv2.setRNGSeed(_GRABCUT_SEED)
    try:
        cv2.grabCut(np.ascontiguousarray(img), sub, None, bgd, fgd,
                    int(iterations), cv2.GC_INIT_WITH_MASK)
    except cv2.error:                        # a degenerate colour model (one colour only)
        out = np.zeros_like(matte)
        out[box] = mat & near
        return out
    grown = ((sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)).astype(np.uint8)
    if scale < 1.0:
        step = max(1, int(np.ceil(1.0 / scale)))
        up = cv2.resize(grown, (x1 - x0, y1 - y0), interpolation=cv2.INTER_LINEAR)
    else:
        step, up = 1, grown
    # Back at full size the matte keeps its own edges where GrabCut agrees
    # (within one working pixel) and loses what GrabCut rejected; GrabCut
    # adds only the interior of holes inside the model (the colour of the
    # trousers is also the colour of the dark fence between the legs: the
    # model, not the colour, says which is which).
    keep = cv2.dilate(up, _disk(step)).astype(bool)
    fill = cv2.erode(up, _disk(step)).astype(bool) if step > 1 else up.astype(bool)
    local = np.zeros_like(mat)
    local[y0:y1, x0:x1] = (mat[y0:y1, x0:x1] & keep & near[y0:y1, x0:x1]) \
        | (fill & hull[y0:y1, x0:x1])
    # keep only what is connected to the sure core
    n, labels = cv2.connectedComponents(local.view(np.uint8), connectivity=8)
    if n > 2:
        keep = np.zeros(n, dtype=bool)
        keep[np.unique(labels[sure])] = True
        keep[0] = False
        local = keep[labels]
    out = np.zeros_like(matte)
    out[box] = local
    # the matte's pieces nowhere near this body are not its business (another
    # walker not fitted in this frame, entering the picture): kept as they are
    n, labels = cv2.connectedComponents(matte.astype(np.uint8), connectivity=8)
    if n > 2:
        apart = np.ones(n, dtype=bool)
        apart[np.unique(labels[box][ring])] = False
        apart[0] = False
        out |= apart[labels]
    return out
