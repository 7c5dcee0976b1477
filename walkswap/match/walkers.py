"""Several walkers in one shot: find each one's frames and image columns.

A real shot often holds more than one person: walkers one after another on a
pavement, or two crossing the picture at different times.  The matchers fit
one body, so the track stage first splits the shot's mattes into *walkers*,
each a run of frames with one person's foreground, and fits each on its own.

The split works on the mattes' column profiles.  In every frame the columns
that hold foreground are grouped into *blobs* (runs of occupied columns,
bridged across gaps narrower than ``bridge`` of the frame width: a person's
torso covers the gap between the legs, so one person is one run even where
the matte breaks into a head-and-torso piece and a shoes piece, as it does
with dark trousers on dark asphalt; neighbouring runs that together are no
wider than ``aspect`` of their height are one person too, cut by a pillar
or a lamp post in front of them); blobs are linked from frame to frame by
the overlap of their column ranges after a constant-velocity prediction, and
a chain that lasts at least ``min_frames`` and moves is a walker.  Walkers are
numbered from 1 in the order they appear.

What it does not do: separate two people who overlap in the image (walking
side by side, or crossing in front of each other); they stay one blob, and
the matcher fits one body to them.  A dog or a bag beside the walker is in
the same blob: the matcher's model, not this split, cuts it away.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Walker", "find_walkers", "walker_mattes", "walker_path"]


@dataclass(frozen=True, eq=False)
class Walker:
    """One walker's frames and image columns.

    Attributes
    ----------
    id : int
        1-based, in order of first appearance.
    frames : (n,) ndarray of int
        Plate frame numbers from the walker's first frame to its last
        (contiguous in the shot's frame list; frames where the walker was
        momentarily lost are included, with an empty column range).
    columns : (n, 2) ndarray of int
        ``[x0, x1)`` of the walker's blob in each frame; ``x0 == x1`` where
        the walker was not found in that frame.
    """

    id: int
    frames: np.ndarray
    columns: np.ndarray

    def __post_init__(self):
        frames = np.asarray(self.frames, dtype=int)
        columns = np.asarray(self.columns, dtype=int).reshape(-1, 2)
        if len(frames) != len(columns):
            raise ValueError(f"walker {self.id}: {len(frames)} frames but {len(columns)} column ranges")
        object.__setattr__(self, "frames", frames)
        object.__setattr__(self, "columns", columns)

    @property
    def first(self) -> int:
        return int(self.frames[0])

    @property
    def last(self) -> int:
        return int(self.frames[-1])


def _blobs(matte: np.ndarray, *, min_count: int, bridge_px: int, min_area: int,
           aspect: float) -> list:
    """One frame's people as ``(x0, x1, area)`` runs of occupied columns.

    Runs closer than ``bridge_px`` join; so do neighbouring runs whose joint
    width is at most ``aspect`` times the taller one's height (one person cut
    in two by a pillar or a lamp post in front of them).
    """
    profile = matte.sum(axis=0)
    occupied = profile >= min_count
    if not occupied.any():
        return []
    xs = np.flatnonzero(occupied)
    breaks = np.flatnonzero(np.diff(xs) > bridge_px + 1)
    starts = np.concatenate([[xs[0]], xs[breaks + 1]])
    ends = np.concatenate([xs[breaks], [xs[-1]]]) + 1
    runs = []
    for x0, x1 in zip(starts, ends):
        rows = np.flatnonzero(matte[:, x0:x1].any(axis=1))
        runs.append([int(x0), int(x1), int(profile[x0:x1].sum()), int(rows[-1] - rows[0] + 1)])
    merged = [runs[0]]
    for run in runs[1:]:
        last = merged[-1]
        if run[1] - last[0] <= aspect * max(last[3], run[3]):
            merged[-1] = [last[0], run[1], last[2] + run[2], max(last[3], run[3])]
        else:
            merged.append(run)
    return [(x0, x1, area) for x0, x1, area, _h in merged if area >= min_area]


def _overlap(a0, a1, b0, b1) -> float:
    inter = min(a1, b1) - max(a0, b0)
    if inter <= 0:
        return 0.0
    return inter / max(1.0, min(a1 - a0, b1 - b0))


def _static(ch) -> bool:
    """Whether a chain stays put: its centre moves less than half its width.

    Quantiles, not the extremes: a walker passing by may join a ghost's blob
    in a frame or two.
    """
    cols = np.array(ch["cols"], dtype=float)
    centres = cols.mean(axis=1)
    widths = cols[:, 1] - cols[:, 0]
    return bool(np.percentile(centres, 90) - np.percentile(centres, 10)
                < 0.5 * np.median(widths))


def _centre(cols) -> float:
    x0, x1 = cols
    return (x0 + x1) / 2.0


def _velocity(ch, last: int | None = None) -> float:
    """Mean column speed of a chain, over its ``last`` observations or all of them.

    Pixels per frame; 0 for a single observation.
    """
    idx, cols = (ch["idx"], ch["cols"]) if last is None else (ch["idx"][-last:],
                                                              ch["cols"][-last:])
    if len(idx) < 2:
        return 0.0
    return (_centre(cols[-1]) - _centre(cols[0])) / (idx[-1] - idx[0])


def _join_across_occluders(chains: list, *, max_gap: int, max_overlap: int) -> list:
    """Join a chain to one that starts where it went behind something.

    A walker who passes behind a pillar wide enough to hide them entirely
    leaves two chains: one that ends at the pillar and one that starts on its
    far side.  The second continues the first where it starts after the first
    ends (or overlaps it by a sliver at the pillar's edge), on the side the
    first was heading for, moving the same way.  A walker coming the other
    way, or one entering while the first is still in the picture, is someone
    else.
    """
    chains = [dict(c) for c in chains]
    out = []
    while chains:
        a = chains.pop(0)
        while True:
            va = _velocity(a)
            end, ca = a["idx"][-1], _centre(a["cols"][-1])
            pick = None
            for j, b in enumerate(chains):
                start = b["idx"][0]
                if start > end + max_gap:
                    break
                if start < end - max_overlap or va == 0.0:
                    continue
                cb = _centre(b["cols"][0])
                vb = _velocity(b)
                if np.sign(cb - ca) == np.sign(va) and (vb == 0.0 or np.sign(vb) == np.sign(va)):
                    pick = j
                    break
            if pick is None:
                break
            b = chains.pop(pick)
            keep = [k for k, i in enumerate(b["idx"]) if i > end]
            a = {"idx": a["idx"] + [b["idx"][k] for k in keep],
                 "cols": a["cols"] + [b["cols"][k] for k in keep], "lost": 0}
        out.append(a)
    return out


def find_walkers(mattes, frames, *, min_frames: int = 10, bridge: float = 0.02,
                 min_area: float = 2e-4, max_lost: int = 8, aspect: float = 0.6,
                 max_hidden: int = 50) -> list[Walker]:
    """Split a shot's mattes into walkers.

    Parameters
    ----------
    mattes : (N, H, W) array_like of bool
        The shot's mattes, in frame order.
    frames : (N,) array_like of int
        Their plate frame numbers.
    min_frames : int
        Fewest frames a chain of blobs needs to count as a walker (shorter
        ones are noise: a car's reflection, a bird).
    bridge : float
        Column gaps narrower than this fraction of the width join two runs
        into one blob.
    min_area : float
        Smallest blob, as a fraction of the frame's pixels.
    aspect : float
        Two runs of columns whose joint width is at most this times their
        height are one person (a pillar in front of them splits the matte;
        two people side by side are wider than that).
    max_lost : int
        Frames a walker may go unseen (an occluder, a dropout) before its
        chain ends.
    max_hidden : int
        Frames a walker may be hidden behind a wide occluder and still be
        recognised on its far side (the chain ending at the occluder is
        joined to the one starting beyond it, moving the same way).

    Returns
    -------
    list of Walker
        In order of first appearance; empty if nobody walks.
    """
    mattes = np.asarray(mattes)
    frames = np.asarray(frames, dtype=int)
    if mattes.ndim != 3 or len(mattes) != len(frames):
        raise ValueError(f"mattes must be (N, H, W) with N = {len(frames)} frames, "
                         f"got {mattes.shape}")
    n, h, w = mattes.shape
    min_count = max(2, int(round(0.004 * h)))
    bridge_px = max(2, int(round(bridge * w)))
    min_px = max(20, int(round(min_area * h * w)))

    chains: list[dict] = []            # {"idx": [...], "cols": [...], "lost": k}
    active: list[dict] = []
    for i in range(n):
        blobs = _blobs(mattes[i], min_count=min_count, bridge_px=bridge_px, min_area=min_px,
                       aspect=aspect)
        # predict each active chain's columns (constant velocity over its last
        # few observations: one pair of blobs jitters with the stride), with
        # a margin that grows with the frames it has been unseen
        predicted = []
        for ch in active:
            x0, x1 = ch["cols"][-1]
            v = _velocity(ch, last=5)
            gap = i - ch["idx"][-1]
            slack = min((abs(v) + 1.0) * (gap - 1), float(x1 - x0))
            predicted.append((x0 + v * gap - slack, x1 + v * gap + slack))
        # greedy assignment by overlap, biggest overlaps first
        pairs = sorted(((_overlap(px0, px1, b[0], b[1]), a, j)
                        for a, (px0, px1) in enumerate(predicted)
                        for j, b in enumerate(blobs)), reverse=True)
        used_a, used_b = set(), set()
        for ov, a, j in pairs:
            if ov <= 0.0 or a in used_a or j in used_b:
                continue
            used_a.add(a)
            used_b.add(j)
            active[a]["idx"].append(i)
            active[a]["cols"].append(blobs[j][:2])
            active[a]["lost"] = 0
        for a, ch in enumerate(active):
            if a not in used_a:
                ch["lost"] += 1
        ended = [ch for ch in active if ch["lost"] > max_lost]
        active = [ch for ch in active if ch["lost"] <= max_lost]
        chains.extend(ended)
        for j, b in enumerate(blobs):
            if j not in used_b:
                active.append({"idx": [i], "cols": [b[:2]], "lost": 0})
    chains.extend(active)
    # a static thing (a ghost in the plate, a flag) is not a walker, and no
    # walker hides behind it: drop it before joining walkers across occluders
    chains = [c for c in chains if not _static(c)]
    chains = _join_across_occluders(sorted(chains, key=lambda c: c["idx"][0]),
                                    max_gap=max_hidden, max_overlap=3)

    walkers = []
    for ch in sorted(chains, key=lambda c: c["idx"][0]):
        if len(ch["idx"]) < min_frames:
            continue
        if _static(ch):
            continue
        first, last = ch["idx"][0], ch["idx"][-1]
        columns = np.zeros((last - first + 1, 2), dtype=int)
        for k, c in zip(ch["idx"], ch["cols"]):
            columns[k - first] = c
        walkers.append(Walker(id=len(walkers) + 1, frames=frames[first:last + 1], columns=columns))
    return walkers


def walker_mattes(mattes, frames, walker: Walker, *, pad: float = 0.02) -> np.ndarray:
    """The mattes of ``walker``'s frames with everything outside its columns removed.

    Parameters
    ----------
    mattes : (N, H, W) array_like of bool
        The shot's mattes.
    frames : (N,) array_like of int
        Their plate frame numbers.
    walker : Walker
    pad : float
        Columns kept either side of the walker's blob, as a fraction of the
        width (a hand swinging out ahead of the blob's last frame).

    Returns
    -------
    (n, H, W) ndarray of bool
        One per frame of ``walker.frames``; empty where the walker was not
        found.
    """
    mattes = np.asarray(mattes)
    index = {int(f): i for i, f in enumerate(np.asarray(frames, dtype=int))}
    w = mattes.shape[2]
    pad_px = int(round(pad * w))
    out = np.zeros((len(walker.frames),) + mattes.shape[1:], dtype=bool)
    for k, (frame, (x0, x1)) in enumerate(zip(walker.frames, walker.columns)):
        if x1 <= x0:
            continue
        a, b = max(0, x0 - pad_px), min(w, x1 + pad_px)
        out[k, :, a:b] = mattes[index[int(frame)], :, a:b]
    return out


def walker_path(path, walker: int, count: int) -> str:
    """The output file of walker ``walker`` of ``count`` for the name the user gave.

    ``{walker}`` in the name is replaced by the walker's number; otherwise a
    shot with one walker keeps the name, and with several each walker's file
    gets ``.wN`` before the extension: ``shot.tracks.json`` becomes
    ``shot.tracks.w1.json``, ``shot.tracks.w2.json``.

    >>> walker_path("out/shot.tracks.json", 2, 2)
    'out/shot.tracks.w2.json'
    >>> walker_path("out/walker{walker}.json", 1, 1)
    'out/walker1.json'
    """
    import os

    path = os.fspath(path)
    if "{walker}" in path:
        return path.replace("{walker}", str(int(walker)))
    if count <= 1:
        return path
    stem, ext = os.path.splitext(path)
    return f"{stem}.w{int(walker)}{ext}"
