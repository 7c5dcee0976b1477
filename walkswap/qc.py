"""Quality-control images: model overlays, parameter plots, contact sheets.

Drawn with OpenCV into 8-bit sRGB images (``(H, W, 3) uint8``, RGB order),
written as PNG.  These are for people to look at; nothing reads them back.
:func:`write_track_qc` is the qc stage: an overlay per frame and the
parameter plot of a track.
"""

from __future__ import annotations

import os

import numpy as np

from walkswap.io.color import linear_to_srgb_codes

__all__ = ["overlay_frame", "plot_params", "contact_sheet", "matte_image", "write_track_qc",
           "write_png_u8", "BONES"]

#: Bones drawn between joints (names of docs/body-model.md).
BONES = (("pelvis", "neck"), ("neck", "head"),
         ("hip_l", "knee_l"), ("knee_l", "ankle_l"), ("hip_r", "knee_r"), ("knee_r", "ankle_r"),
         ("shoulder_l", "elbow_l"), ("elbow_l", "wrist_l"),
         ("shoulder_r", "elbow_r"), ("elbow_r", "wrist_r"),
         ("hip_l", "hip_r"), ("shoulder_l", "shoulder_r"))

_LEFT = (255, 170, 40)     # orange: the walker's left side
_RIGHT = (60, 170, 255)    # blue: the right side
_MODEL = (255, 60, 60)
_MATTE = (80, 255, 80)


def _to_u8(image) -> np.ndarray:
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    return linear_to_srgb_codes(img[..., :3], 8)


def overlay_frame(plate_frame, *, matte=None, model=None, joints2d=None, label=None,
                  score=None, reason=None) -> np.ndarray:
    """The plate with the matte outline, the model silhouette outline and the skeleton.

    Parameters
    ----------
    plate_frame : (H, W, 3) float32 linear
    matte, model : (H, W) bool, optional
    joints2d : dict name -> (2,), optional
        Plate pixels.
    label : str, optional
        Text in the top-left corner (e.g. the frame number).

    Returns
    -------
    (H, W, 3) uint8 sRGB image.
    """
    import cv2

    img = np.ascontiguousarray(_to_u8(plate_frame))
    h, w = img.shape[:2]
    thick = max(1, round(h / 360))
    for mask, colour in ((matte, _MATTE), (model, _MODEL)):
        if mask is None:
            continue
        contours, _ = cv2.findContours(np.asarray(mask, np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(img, contours, -1, colour, thick, cv2.LINE_AA)
    if joints2d:
        for a, b in BONES:
            if a not in joints2d or b not in joints2d:
                continue
            pa, pb = np.asarray(joints2d[a], float), np.asarray(joints2d[b], float)
            if not (np.all(np.isfinite(pa)) and np.all(np.isfinite(pb))):
                continue
            colour = _LEFT if a.endswith("_l") and b.endswith("_l") else \
                _RIGHT if a.endswith("_r") and b.endswith("_r") else (255, 255, 0)
            cv2.line(img, tuple(np.round(pa).astype(int)), tuple(np.round(pb).astype(int)),
                     colour, thick + 1, cv2.LINE_AA)
        for name, p in joints2d.items():
            p = np.asarray(p, float)
            if np.all(np.isfinite(p)):
                cv2.circle(img, tuple(np.round(p).astype(int)), thick + 2, (255, 255, 255), -1,
                           cv2.LINE_AA)
    text = " ".join(str(t) for t in (label,
                                      None if score is None else f"IoU {score:.2f}",
                                      reason) if t)
    if text:
        scale = max(0.35, 0.7 * h / 720)
        (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
        # a dark box behind the label keeps it legible on any plate
        cv2.rectangle(img, (4, 4), (12 + tw, 12 + th + base), (0, 0, 0), -1)
        cv2.putText(img, text, (8, 8 + th), cv2.FONT_HERSHEY_SIMPLEX, scale,
                    (255, 255, 255), thick, cv2.LINE_AA)
    return img


def plot_params(frames, params, *, names, truth=None, width=1200, row_height=110,
                title=None) -> np.ndarray:
    """One strip per parameter over time; optional ground truth in grey.

    Returns an (H, W, 3) uint8 RGB image.
    """
    import cv2

    frames = np.asarray(frames, float)
    params = np.asarray(params, float)
    n_rows = params.shape[1]
    top = 30 if title else 6
    img = np.full((top + n_rows * row_height + 24, width, 3), 255, np.uint8)
    left, right = 110, width - 12
    if title:
        cv2.putText(img, title, (left, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1,
                    cv2.LINE_AA)
    f0, f1 = (frames.min(), frames.max()) if frames.size else (0, 1)
    span = max(f1 - f0, 1)

    def x_of(f):
        return left + (f - f0) / span * (right - left)

    for r in range(n_rows):
        y0 = top + r * row_height
        y1 = y0 + row_height - 16
        cv2.rectangle(img, (left, y0), (right, y1), (200, 200, 200), 1)
        cols = [params[:, r]] + ([np.asarray(truth, float)[:, r]] if truth is not None else [])
        allv = np.concatenate([c[np.isfinite(c)] for c in cols]) if cols else np.array([])
        lo, hi = (allv.min(), allv.max()) if allv.size else (0.0, 1.0)
        if hi - lo < 1e-6:
            lo, hi = lo - 1, hi + 1

        def y_of(v):
            return y1 - (v - lo) / (hi - lo) * (y1 - y0)

        cv2.putText(img, names[r], (6, (y0 + y1) // 2 + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    (0, 0, 0), 1, cv2.LINE_AA)
        for v, yy in ((hi, y0 + 10), (lo, y1)):
            text = f"{v:.1f}"
            (tw, _), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.35, 1)
            cv2.putText(img, text, (left - 6 - tw, int(yy)), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                        (90, 90, 90), 1, cv2.LINE_AA)
        for c, colour, th in ((cols[1] if len(cols) > 1 else None, (150, 150, 150), 2),
                              (cols[0], (200, 40, 40), 1)):
            if c is None:
                continue
            pts = [(x_of(f), y_of(v)) for f, v in zip(frames, c) if np.isfinite(v)]
            for (xa, ya), (xb, yb) in zip(pts[:-1], pts[1:]):
                cv2.line(img, (int(xa), int(ya)), (int(xb), int(yb)), colour, th, cv2.LINE_AA)
    cv2.putText(img, f"frame {int(f0)}", (left, img.shape[0] - 6), cv2.FONT_HERSHEY_SIMPLEX,
                0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"{int(f1)}", (right - 40, img.shape[0] - 6), cv2.FONT_HERSHEY_SIMPLEX,
                0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def contact_sheet(rows, *, labels=None, tile_width=400, title=None) -> np.ndarray:
    """Grid of images: ``rows`` is a list of rows, each a list of RGB uint8 images.

    Every tile is resized to ``tile_width`` (aspect kept); ``labels`` names
    the columns.  Returns an (H, W, 3) uint8 RGB image.
    """
    import cv2

    def fit(img):
        img = np.asarray(img)
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        h, w = img.shape[:2]
        return cv2.resize(img, (tile_width, max(1, round(h * tile_width / w))),
                          interpolation=cv2.INTER_AREA)

    grid = [[fit(t) for t in row] for row in rows]
    th = max(t.shape[0] for row in grid for t in row)
    pad = 6
    head = (28 if title else 0) + (22 if labels else 0)
    ncol = max(len(r) for r in grid)
    sheet = np.full((head + len(grid) * (th + pad) + pad, ncol * (tile_width + pad) + pad, 3),
                    30, np.uint8)
    y = 0
    if title:
        cv2.putText(sheet, title, (pad, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (235, 235, 235), 1,
                    cv2.LINE_AA)
        y += 28
    if labels:
        for c, lab in enumerate(labels):
            cv2.putText(sheet, lab, (pad + c * (tile_width + pad), y + 16),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.5, (200, 200, 200), 1, cv2.LINE_AA)
        y += 22
    for r, row in enumerate(grid):
        for c, tile in enumerate(row):
            y0 = y + pad + r * (th + pad)
            x0 = pad + c * (tile_width + pad)
            sheet[y0:y0 + tile.shape[0], x0:x0 + tile.shape[1]] = tile
    return sheet


def matte_image(matte) -> np.ndarray:
    """A bool matte as a white-on-black RGB uint8 image."""
    m = np.asarray(matte, bool)
    return np.repeat((m * 255).astype(np.uint8)[..., None], 3, axis=2)


def write_png_u8(path, rgb_u8) -> None:
    """Write an 8-bit sRGB image (already encoded, ``(H, W, 3) uint8``) as PNG, atomically."""
    from walkswap.io import write_image
    from walkswap.io.color import srgb_to_linear

    write_image(path, srgb_to_linear(rgb_u8.astype("float32") / 255.0), bit_depth=8)


def write_track_qc(directory, seq, track, mattes, *, frames=None, params=True) -> list:
    """The qc stage: per-frame overlays and the parameter plot of a track.

    Parameters
    ----------
    directory : str or os.PathLike
        Made if missing; receives ``qc.NNNN.png`` per frame and ``params.png``.
    seq : walkswap.io.Sequence
        The shot, the track's frames.
    track : PoseTrack
    mattes : (N, H, W) bool ndarray
        The mattes the track was fitted to (of ``frames`` where given).
    frames : iterable of int, optional
        Only these frames of the shot (a chunk); default all.
    params : bool
        Write ``params.png`` (the whole track's plot) too.

    Returns
    -------
    list of str
        The files written.
    """
    from walkswap.body.model import PARAM_NAMES
    from walkswap.match.track import model_silhouettes

    from walkswap.io.sequence import FrameSequence

    os.makedirs(directory, exist_ok=True)
    written = []
    row = {int(f): i for i, f in enumerate(track.frames)}
    if frames is not None:
        seq = FrameSequence(pattern=seq.pattern, frames=list(frames), is_movie=seq.is_movie)
    rows = [row[f] for f in seq.frames]
    for n, ((frame, image), model) in enumerate(zip(seq, model_silhouettes(track, rows=rows))):
        i = rows[n]
        j2 = {k: v[i] for k, v in (track.joints2d or {}).items()}
        img = overlay_frame(image, matte=mattes[n], model=model, joints2d=j2,
                            label=str(frame), score=float(track.scores[i]),
                            reason=track.reasons[i])
        path = os.path.join(directory, f"qc.{frame:04d}.png")
        write_png_u8(path, img)
        written.append(path)
    if not params:
        return written
    plot = plot_params(track.frames, track.params, names=PARAM_NAMES,
                       title=f"{seq.pattern}: the nine parameters ({track.matcher.get('name')})")
    path = os.path.join(directory, "params.png")
    write_png_u8(path, plot)
    written.append(path)
    return written
