"""Where the composite replaces the shot's own frame with the clean plate.

The composite keeps the shot's frame wherever the walker was not: its
grain, the trees moving in the wind, the exposure's drift and every other
person stay as filmed.  Only around the walker does the clean plate take
over, under a soft matte, the *cleanup matte* (the ``cleanup.A`` pass):

1. the walker's matte (the refined one where the job refines it);
2. with it, every region where the frame differs from the clean plate beyond
   the frame's noise (``colour_distance`` above a threshold set by the
   noise of the pixels around the walker) that touches the matte or the
   fitted body's silhouette: the walker's shadow on the floor, its
   reflection, the parts of the body the matte left out (a hand or a leg
   beside a pillar the rest is behind); searched in a box around each
   walker, :data:`CLEANUP_BOX` walker heights wide, so a tree that moves
   behind the walker is not taken with it;
3. grown by :data:`CLEANUP_GROW` of the walker's height and feathered over
   as much again, so the seam lies outside the walker's soft edge.

The composite's background is then ``frame × (1 − c) + g × plate × c``: the
frame itself, bit for bit, where ``c`` is 0.  ``g`` (:func:`plate_gain`,
per channel) matches the clean plate to the frame's exposure around the
patch: a phone's auto exposure drifts by several per cent over a shot, and
the still plate would show as a lighter or darker halo around the avatar.
See docs/compositing.md.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["CLEANUP_GROW", "CLEANUP_BOX", "GAIN_ATTRIBUTE", "cleanup_matte", "plate_gain",
           "background_frame", "gain_text", "read_gain"]

#: How far the clean plate reaches past the walker's region, as a fraction of
#: the walker's height in the picture (at least 2 px), and the width of the
#: feather beyond that: a matte's edge is a pixel or two inside a soft
#: outline (motion blur, hair), which must not show as a ghost of the walker.
CLEANUP_GROW = 0.015
#: The box searched for the walker's shadow and reflection, in walker heights
#: beyond the matte's own box: (each side, below, above).  A low sun casts
#: a shadow about as long as the walker is tall, at most one height to a side.
CLEANUP_BOX = (1.0, 0.6, 0.05)
#: Threshold of the difference to the clean plate: this many times the median
#: difference over the box's pixels away from the walker (the frame's noise
#: there), at least :data:`_FLOOR` (perceptual units, as the matte's).
_NOISE_K = 6.0
_FLOOR = 0.02
#: The same over the difference averaged in a (2 r + 1)² box, r = _SMOOTH_PX:
#: its median is the noise's mean, and its spread a few times smaller.
_SMOOTH_PX = 2
_NOISE_K_SMOOTH = 2.0
_FLOOR_SMOOTH = 0.01
#: Without the fitted bodies, components of the matte less tall than this
#: share of the tallest one are not walkers (a leaf in the wind, speckle):
#: the frame keeps them.
_MIN_HEIGHT_SHARE = 0.25
#: The components are found on the matte subsampled by this factor.
_BOX_STEP = 4


def _walker_boxes(matte: np.ndarray, body, border):
    """``(box, own)`` of each walker in the matte: its box ``(x0, y0, x1, y1)``,
    and which of the matte's and the body's pixels in the box are its own (a
    function of the box's slices, None where all are).

    With the fitted bodies (``body``, possibly empty), a walker is a
    component of matte and body together that holds a body, or that
    touches the picture's border within one of the ``border`` boxes (a
    walker coming in or going out, not fitted yet); without them, every
    component at least :data:`_MIN_HEIGHT_SHARE` as tall as the tallest.
    """
    s = _BOX_STEP
    h, w = matte.shape
    union = matte if body is None else matte | body
    small = np.ascontiguousarray(union[::s, ::s]).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(small, connectivity=8)
    if n <= 1:
        if body is not None:
            return []
        # a matte too thin for the subsample: its pixels' box
        ys, xs = np.nonzero(matte)
        if ys.size == 0:
            return []
        return [((int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1), None)]
    if body is None:
        tall = stats[1:, cv2.CC_STAT_HEIGHT]
        keep = np.flatnonzero(tall >= _MIN_HEIGHT_SHARE * tall.max()) + 1
    else:
        ok = np.zeros(n, bool)
        ok[labels[np.ascontiguousarray(body[::s, ::s])]] = True
        if border:
            edge = np.zeros(labels.shape, bool)
            edge[[0, -1], :] = True
            edge[:, [0, -1]] = True
            near = np.zeros(labels.shape, bool)
            for x0, y0, x1, y1 in border:
                rows = slice(max(0, y0 // s), max(0, -(-y1 // s)))
                near[rows, max(0, x0 // s):max(0, -(-x1 // s))] = True
            ok[labels[edge & near]] = True
        ok[0] = False
        keep = np.flatnonzero(ok)

    def own(k):
        def pixels(rows, cols):
            # the component's label, up from the subsample (a pixel's nearest)
            ys = np.arange(rows.start, rows.stop) // s
            xs = np.arange(cols.start, cols.stop) // s
            ys = np.minimum(ys, labels.shape[0] - 1)
            xs = np.minimum(xs, labels.shape[1] - 1)
            mine = labels[np.ix_(ys, xs)] == k
            # and a few pixels around it: what falls between the subsample's points
            return cv2.dilate(mine.astype(np.uint8), np.ones((2 * s + 1,) * 2, np.uint8)) > 0
        return pixels

    return [((max(0, s * int(stats[k, 0]) - s), max(0, s * int(stats[k, 1]) - s),
              min(w, s * int(stats[k, 0] + stats[k, 2]) + s),
              min(h, s * int(stats[k, 1] + stats[k, 3]) + s)), own(k)) for k in keep]


def _median_of(values: np.ndarray, where: np.ndarray) -> float:
    """The median of ``values[where]`` over every 7th of those pixels; 0 for none."""
    sample = values[where][::7]
    return float(np.median(sample)) if sample.size else 0.0


def _disc(r: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def cleanup_matte(frame, clean_plate, matte, body=None, *, border=()):
    """The cleanup matte of one frame: where the clean plate replaces the frame.

    Parameters
    ----------
    frame, clean_plate : (H, W, 3) float32
        The shot's frame and the clean plate, scene-linear, same size.
    matte : (H, W) bool
        The walker's matte of that frame.
    body : (H, W) bool, optional
        The fitted bodies' silhouettes in that frame (of the walkers
        replaced; empty where none is fitted): a change to the plate that
        touches one is the walker's too, and of the matte only what
        touches a body or the picture's border (a walker coming in) is
        cleaned up, not a leaf in the wind the matte took.  Without it,
        every component of the matte nearly as tall as the tallest.
    border : sequence of (x0, y0, x1, y1)
        With ``body``: also, inside each of these boxes, the matte's
        components that touch the picture's border, and what differs from
        the plate where it touches the picture's side in the box's middle
        third of rows, or its bottom (matte or not: a hand coming into the
        picture is often too small for the matte).  The pipeline gives, in
        the second before a replaced walker's first fitted frame and after
        its last, the box of that fitted body grown by its height: the
        walker coming in or going out there; another person at the border
        elsewhere is left to the frame.

    Returns
    -------
    (H, W) float32 in [0, 1], or None where there is no walker (nothing
    to clean up: the composite is the frame).
    """
    from walkswap.matte import colour_distance

    frame = np.asarray(frame, np.float32)
    clean_plate = np.asarray(clean_plate, np.float32)
    matte = np.asarray(matte, dtype=bool)
    h, w = matte.shape
    if body is not None:
        body = np.asarray(body, dtype=bool)
    if (frame.shape[:2] != (h, w) or clean_plate.shape != frame.shape
            or (body is not None and body.shape != (h, w))):
        raise ValueError(f"frame {frame.shape}, plate {clean_plate.shape}, matte "
                         f"{matte.shape} and body {None if body is None else body.shape} "
                         "must have the same size")
    entries = [(b, own, False) for b, own in _walker_boxes(matte, body, border)]
    if body is not None:
        # a walker coming in or going out, partly in the picture: the matte
        # may miss it, but the frame differs from the plate at the border
        for x0, y0, x1, y1 in border:
            b = (max(0, x0), max(0, y0), min(w, x1), min(h, y1))
            if b[0] < b[2] and b[1] < b[3] and (b[0] == 0 or b[1] == 0 or b[2] == w
                                                or b[3] == h):
                entries.append((b, (x0, y0, x1, y1), True))
    seeds = matte if body is None else matte | body
    if not entries:
        return None
    out = np.zeros((h, w), np.float32)
    side, below, above = CLEANUP_BOX
    for (x0, y0, x1, y1), own, at_border in entries:
        if at_border:
            # the box is the walker's fitted body's grown by its height (as
            # given, ``own``, before the picture clipped it): the body's own
            # rows are its middle third
            ux0, uy0, ux1, uy1 = own
            tall = max(1, (uy1 - uy0) // 3)
            grow = max(2, int(round(CLEANUP_GROW * tall)))
            bx0, by0, bx1, by1 = x0, y0, x1, y1
            rows = slice(max(0, uy0 + tall - by0), max(0, uy1 - tall - by0))
        else:
            tall = y1 - y0
            grow = max(2, int(round(CLEANUP_GROW * tall)))
            bx0 = max(0, x0 - int(side * tall) - 2 * grow)
            bx1 = min(w, x1 + int(side * tall) + 2 * grow)
            by0 = max(0, y0 - int(above * tall) - 2 * grow)
            by1 = min(h, y1 + int(below * tall) + 2 * grow)
        box = (slice(by0, by1), slice(bx0, bx1))
        m = matte[box]
        if at_border:
            # what touches the picture's side at the body's height (not the
            # trees above it), or its bottom
            mine = np.zeros(m.shape, bool)
            if bx0 == 0:
                mine[rows, 0] = True
            if bx1 == w:
                mine[rows, -1] = True
            if by1 == h:
                mine[-1, :] = True
        else:
            mine = seeds[box] if own is None else seeds[box] & own(*box)
        seed = cv2.dilate(mine.astype(np.uint8), _disc(2)).astype(bool)
        dist = colour_distance(frame[box], clean_plate[box])
        # the frame's noise: the difference's median away from the walker
        k = 8 * grow + 1
        away = cv2.dilate(seed.astype(np.uint8), np.ones((k, k), np.uint8)) == 0
        changed = dist > max(_FLOOR, _NOISE_K * _median_of(dist, away))
        # faint but broad changes (a reflection fading away, a soft shadow's
        # edge): the difference averaged over a few pixels, where the noise
        # averages out
        r = _SMOOTH_PX
        smooth = cv2.blur(dist, (2 * r + 1, 2 * r + 1))
        changed |= smooth > max(_FLOOR_SMOOTH, _NOISE_K_SMOOTH * _median_of(smooth, away))
        # the changed regions that touch the walker, and the walker itself
        n, labels = cv2.connectedComponents((changed | m).astype(np.uint8), connectivity=8)
        keep = np.zeros(n, np.uint8)
        keep[labels[seed]] = 1
        keep[0] = 0
        if not keep.any():
            continue
        region = cv2.morphologyEx(keep[labels], cv2.MORPH_CLOSE, _disc(grow))
        grown = cv2.dilate(region, _disc(grow))
        # 1 on the grown region, falling smoothly to 0 over ``grow`` pixels
        d = cv2.distanceTransform(1 - grown, cv2.DIST_L2, 3)
        t = np.clip(1.0 - d / np.float32(grow + 1), 0.0, 1.0)
        soft = t * t * (3.0 - 2.0 * t)
        np.maximum(out[box], soft, out=out[box])
    return out


#: The passes' header attribute holding the frame's :func:`plate_gain`, R G B
#: as one string (``"0.9631 0.9628 0.9652"``; in a Nuke expression
#: ``[lindex [metadata exr/walkswap/cleanupGain] 0]`` is the red gain).
GAIN_ATTRIBUTE = "walkswap/cleanupGain"
#: The ring around the cleanup matte whose pixels set :func:`plate_gain`: this
#: share of the patch's height beyond its box (at least 8 px).
_GAIN_RING = 0.1
#: Fewer samples in the ring than this: the gain is 1.
_GAIN_MIN_SAMPLES = 200
#: The ring's box is subsampled regularly to at most about this many pixels.
_GAIN_SAMPLES = 40000


def plate_gain(frame, clean_plate, cleanup) -> np.ndarray:
    """Per-channel gain matching the clean plate to the frame's exposure at the patch.

    The median of ``frame / clean_plate`` over the pixels around the
    cleanup matte where it is 0 (the seam's outside: :data:`_GAIN_RING` of
    the patch's height beyond its box) and the plate is brighter than 0.02;
    the walker, its shadow and whatever moves with it are inside the matte.

    Returns
    -------
    (3,) float32; ones for None or too few samples.
    """
    ones = np.ones(3, np.float32)
    box = _box(cleanup)
    if box is None:
        return ones
    rows, cols = box
    h, w = cleanup.shape
    m = max(8, int(_GAIN_RING * (rows.stop - rows.start)))
    rows = slice(max(0, rows.start - m), min(h, rows.stop + m))
    cols = slice(max(0, cols.start - m), min(w, cols.stop + m))
    # a regular subsample of the ring's box: at most about 40 000 pixels
    area = (rows.stop - rows.start) * (cols.stop - cols.start)
    step = max(1, int(np.ceil(np.sqrt(area / _GAIN_SAMPLES))))
    rows, cols = slice(rows.start, rows.stop, step), slice(cols.start, cols.stop, step)
    f = np.asarray(frame, np.float32)[rows, cols]
    p = np.asarray(clean_plate, np.float32)[rows, cols]
    # channel by channel: numpy's reductions over a 3-long last axis are slow
    ok = cleanup[rows, cols] == 0
    for k in range(3):
        ok &= p[..., k] > 0.02
    if not np.isfinite(f).all():
        for k in range(3):
            ok &= np.isfinite(f[..., k])
    if np.count_nonzero(ok) < _GAIN_MIN_SAMPLES:
        return ones
    return np.array([np.median(f[..., k][ok] / p[..., k][ok]) for k in range(3)], np.float32)


def _box(cleanup):
    """The ``(rows, cols)`` slices around the nonzero pixels, or None."""
    if cleanup is None:
        return None
    rows = np.flatnonzero(cleanup.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(cleanup[rows[0]:rows[-1] + 1].any(axis=0))
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1)


def background_frame(frame, clean_plate, cleanup, gain=None) -> np.ndarray:
    """``frame × (1 − cleanup) + gain × clean_plate × cleanup``, (H, W, 3) float32.

    The frame's own values, bit for bit, wherever ``cleanup`` is 0 (all of
    it for None); the arithmetic is done in the box of its nonzero pixels.
    ``gain``: (3,), default :func:`plate_gain`.
    """
    out = np.array(frame, np.float32, copy=True)
    box = _box(cleanup)
    if box is None:
        return out
    if gain is None:
        gain = plate_gain(frame, clean_plate, cleanup)
    c = np.ascontiguousarray(cleanup[box], np.float32)
    c3 = cv2.merge([c, c, c])
    # f (1 - c) + g p c: exact at both ends, the plate where the matte is 1 and
    # the frame where it is 0 (both finite); cv2's per-pixel products are
    # numpy's, without its slow broadcasting over three channels
    g = tuple(float(v) for v in np.asarray(gain, np.float32)) + (0.0,)
    p = cv2.multiply(np.ascontiguousarray(clean_plate[box], np.float32), g)
    p = cv2.multiply(p, c3)
    f = cv2.multiply(np.ascontiguousarray(out[box]), 1.0 - c3)
    out[box] = cv2.add(f, p)
    return out


def gain_text(gain) -> str:
    """:data:`GAIN_ATTRIBUTE`'s value for ``gain``."""
    return " ".join(f"{float(g):.6g}" for g in gain)


def read_gain(path):
    """The :func:`plate_gain` a passes EXR was composited with, (3,) float32; None
    where the file has none (``output.over: cleanplate``)."""
    from walkswap.io.images import _open

    inp = _open(path, None)
    try:
        text = inp.spec().get_string_attribute(GAIN_ATTRIBUTE)
    finally:
        inp.close()
    if not text:
        return None
    return np.array([float(v) for v in text.split()], np.float32)
