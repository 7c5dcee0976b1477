"""Several walkers one after another: find each one's frames and matte.

A shot in which one person walks through and then another gives mattes
with one walker in some frames, the other in later ones and, where they
cross the picture at the same time, both.  :func:`find_walkers` follows the
connected blobs of the matte from frame to frame (nearest centroid, a jump
of at most a fifth of the picture's width per frame) and keeps the chains
that last at least :data:`~walkswap.match.track.MIN_WALKER_FRAMES` frames
and are person-sized (a quarter of the largest chain's median area): the
walkers, in the order they appear.  :func:`walker_mattes` keeps one of them
in every frame, so that the camera estimate and the matcher see one walker.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["Walker", "find_walkers", "walker_mattes", "select_walker"]

#: Long side of the images the blobs are followed in (pixels).
_WORK_PX = 240


@dataclass(frozen=True)
class Walker:
    """One walker's frames and blobs.

    Attributes
    ----------
    index : int
        1 for the first walker to appear, 2 for the next, ...
    rows : tuple of int
        Rows (frame indices into the shot) where the walker is in the matte.
    boxes : tuple of (x0, y0, x1, y1)
        The walker's blob per row, in full-resolution pixels.
    """

    index: int
    rows: tuple
    boxes: tuple

    @property
    def first(self) -> int:
        return self.rows[0]

    @property
    def last(self) -> int:
        return self.rows[-1]


def _blobs(mask, min_area):
    n, _labels, stats, cents = cv2.connectedComponentsWithStats(mask.view(np.uint8),
                                                                connectivity=8)
    out = []
    for j in range(1, n):
        if stats[j, cv2.CC_STAT_AREA] >= min_area:
            x, y, w, h, a = stats[j]
            out.append((float(cents[j, 0]), float(cents[j, 1]), int(a), (x, y, x + w, y + h)))
    return out


def _merge_near(blobs, reach):
    """Pieces of one person (split by a pole, a cut-off limb) are one blob."""
    blobs = sorted(blobs, key=lambda b: -b[2])
    merged = []
    for cx, cy, a, box in blobs:
        for k, (mx, my, ma, mbox) in enumerate(merged):
            gap = max(box[0] - mbox[2], mbox[0] - box[2], 0)
            if gap <= reach * (mbox[2] - mbox[0] + 1) and a < ma:
                tot = ma + a
                merged[k] = ((mx * ma + cx * a) / tot, (my * ma + cy * a) / tot, tot,
                             (min(box[0], mbox[0]), min(box[1], mbox[1]),
                              max(box[2], mbox[2]), max(box[3], mbox[3])))
                break
        else:
            merged.append((cx, cy, a, box))
    return merged


def find_walkers(mattes, *, min_frames: int | None = None) -> list[Walker]:
    """The walkers of a shot, in the order they appear.

    Parameters
    ----------
    mattes : (N, H, W) array_like of bool
    min_frames : int, optional
        Shortest chain that counts as a walker; default
        :data:`walkswap.match.track.MIN_WALKER_FRAMES`.

    Returns
    -------
    list of Walker
        Possibly empty.  Walkers that are in the picture at the same time
        are both found as long as their blobs stay apart.
    """
    from walkswap.match.track import MIN_WALKER_FRAMES

    min_frames = MIN_WALKER_FRAMES if min_frames is None else int(min_frames)
    m = np.asarray(mattes)
    n, h, w = m.shape
    s = min(1.0, _WORK_PX / max(h, w))
    sh, sw = max(1, round(h * s)), max(1, round(w * s))
    min_area = max(4, int(1e-3 * sh * sw))
    max_jump = 0.2 * sw
    chains = []          # each: list of (row, cx, area, box)
    open_chains = []
    for i in range(n):
        small = cv2.resize(m[i].astype(np.uint8), (sw, sh), interpolation=cv2.INTER_AREA) > 0
        blobs = _merge_near(_blobs(np.ascontiguousarray(small), min_area), 0.5)
        taken = set()
        still_open = []
        # the chains seen last frame claim their nearest blob, biggest chain first
        for ch in sorted(open_chains, key=lambda c: -c[-1][2]):
            _row, cx, _a, _box = ch[-1]
            best, dist = None, max_jump
            for k, b in enumerate(blobs):
                if k not in taken and abs(b[0] - cx) <= dist:
                    best, dist = k, abs(b[0] - cx)
            if best is None:
                continue            # the chain ends
            taken.add(best)
            b = blobs[best]
            ch.append((i, b[0], b[2], b[3]))
            still_open.append(ch)
        for k, b in enumerate(blobs):
            if k not in taken:
                ch = [(i, b[0], b[2], b[3])]
                chains.append(ch)
                still_open.append(ch)
        open_chains = still_open
    long = [c for c in chains if len(c) >= min_frames]
    if not long:
        return []
    med = [float(np.median([e[2] for e in c])) for c in long]
    keep = [c for c, a in zip(long, med) if a >= 0.25 * max(med)]
    keep.sort(key=lambda c: c[0][0])
    walkers = []
    for k, c in enumerate(keep, 1):
        boxes = tuple((int(b[0] / s), int(b[1] / s), int(np.ceil(b[2] / s)),
                       int(np.ceil(b[3] / s))) for _r, _cx, _a, b in c)
        walkers.append(Walker(index=k, rows=tuple(int(e[0]) for e in c), boxes=boxes))
    return walkers


def walker_mattes(mattes, walker: Walker, *, margin: float = 0.15) -> np.ndarray:
    """The mattes with only ``walker`` in them: its blob's box (grown by ``margin``
    of its size) in its frames, nothing elsewhere.

    Returns
    -------
    (N, H, W) bool ndarray
        A new array.
    """
    m = np.asarray(mattes)
    out = np.zeros(m.shape, bool)
    h, w = m.shape[1:]
    for row, (x0, y0, x1, y1) in zip(walker.rows, walker.boxes):
        dx, dy = int(margin * (x1 - x0)) + 1, int(margin * (y1 - y0)) + 1
        xa, xb = max(0, x0 - dx), min(w, x1 + dx)
        ya, yb = max(0, y0 - dy), min(h, y1 + dy)
        out[row, ya:yb, xa:xb] = m[row, ya:yb, xa:xb]
    return out


def select_walker(mattes, frames, walker: int | None = None, *, path=None):
    """The mattes of one walker of the shot, what the tracks record of it, and notes.

    Parameters
    ----------
    mattes : (N, H, W) array_like of bool
    frames : (N,) plate frame numbers
    walker : int, optional
        Which walker (1 = the first to appear).  Default: the first, with a
        note naming the others when there are several.
    path : str, optional
        The shot, for messages.

    Returns
    -------
    mattes : (N, H, W) bool ndarray
        ``mattes`` itself when the shot has one walker and none was asked
        for; else only the chosen walker's blob in its frames.
    info : dict or None
        ``{"index", "count", "first_frame", "last_frame"}`` for
        :attr:`walkswap.tracks.PoseTrack.walker`; None for a one-walker shot.
    notes : list of str

    Raises
    ------
    InputError
        ``walker`` is not one of the walkers found.
    """
    from walkswap.errors import InputError

    frames = [int(f) for f in frames]
    found = find_walkers(mattes)
    spans = ", ".join(f"{w.index}: frames {frames[w.first]}-{frames[w.last]}" for w in found)
    if walker is not None and not 1 <= int(walker) <= len(found):
        raise InputError(f"walker {walker}: the shot has {len(found)} walker(s) one after "
                         f"another" + (f" ({spans})" if found else ""), path=path)
    if walker is None and len(found) <= 1:
        return np.asarray(mattes), None, []
    k = 1 if walker is None else int(walker)
    chosen = found[k - 1]
    info = {"index": k, "count": len(found), "first_frame": frames[chosen.first],
            "last_frame": frames[chosen.last]}
    notes = [f"walker {k} of {len(found)} ({spans})"]
    if walker is None:
        notes[0] += "; --walker N (job: matcher.walker) tracks another"
    return walker_mattes(mattes, chosen), info, notes
