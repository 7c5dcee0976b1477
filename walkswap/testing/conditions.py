"""Small 2-D test shots of the conditions real footage brings to the matte.

:func:`condition_shot` draws (in numpy, no OpenGL, a few milliseconds per
frame) a flat, person-shaped figure walking side-on across a room with a
wall and a floor, and adds, as asked:

* **low-contrast clothing**: shirt and trousers a few code values away from
  the wall and floor behind them (``contrast`` in sRGB code-value fractions);
* **sensor noise** drawn per channel in the *encoded* (sRGB) domain, as a
  camera's noise looks after decoding, and 8-bit quantisation;
* **flicker / auto-exposure**: a per-frame global gain, uniform in
  ``1 +- flicker``;
* **busy background**: a patch of the wall whose pixels change from frame
  to frame (leaves in the wind, a screen), so that a single threshold for
  the whole frame fails there;
* **a contact shadow** (a soft ellipse under the feet) and **a cast shadow**
  (the figure squashed and sheared onto the floor, hard edged), both
  multiplying the floor by a factor, so they keep its chromaticity;
* **a floor reflection**: below the contact line, a vertically mirrored,
  dimmer copy of the figure blended into the floor, fading with distance.

The ground truth of every frame is the figure's coverage (:meth:`true_alpha`,
from 3 x 3 sub-samples per pixel) and its matte (coverage at least 0.5); the
shadow and the reflection are *not* part of the walker, and the regions they
touch are given (:meth:`shadow_mask`, :meth:`reflection_mask`), as is the
trousers' own region (:meth:`part_mask`).

The figure is deliberately simple: these shots test the matte, not the
matcher (:func:`walkswap.testing.synthetic_walker` renders a 3-D walker for
that).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from walkswap.io.color import linear_to_srgb, srgb_to_linear

__all__ = ["ConditionShot", "condition_shot"]

_SS = 3  # sub-samples per pixel along each axis

# Figure proportions in body heights (head top to sole).
_HEAD_R = 0.065
_TORSO_R = 0.10
_ARM_R = 0.038
_LEG_R = 0.052
_THIGH = 0.245
_SHIN = 0.245
_UPPER_ARM = 0.17
_FOREARM = 0.16
_FOOT = 0.12
_FOOT_R = 0.026


def _smooth(rng, shape, cells):
    """Smooth noise in [-1, 1]: random values on a coarse grid, bilinearly upsampled."""
    h, w = shape
    gh, gw = max(2, h // cells + 2), max(2, w // cells + 2)
    grid = rng.uniform(-1.0, 1.0, (gh, gw))
    ys = np.linspace(0, gh - 1.001, h)
    xs = np.linspace(0, gw - 1.001, w)
    y0, x0 = ys.astype(int), xs.astype(int)
    fy, fx = (ys - y0)[:, None], (xs - x0)[None, :]
    a = grid[y0][:, x0]
    b = grid[y0][:, x0 + 1]
    c = grid[y0 + 1][:, x0]
    d = grid[y0 + 1][:, x0 + 1]
    return (a * (1 - fx) * (1 - fy) + b * fx * (1 - fy) + c * (1 - fx) * fy + d * fx * fy)


def _segment_mask(px, py, a, b, r):
    """Sub-sample points within ``r`` of the segment a-b."""
    ax, ay = a
    bx, by = b
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    if ll < 1e-12:
        t = np.zeros_like(px)
    else:
        t = np.clip(((px - ax) * dx + (py - ay) * dy) / ll, 0.0, 1.0)
    ex, ey = px - (ax + t * dx), py - (ay + t * dy)
    return ex * ex + ey * ey <= r * r


@dataclass(frozen=True, eq=False)
class ConditionShot:
    """A rendered condition shot and its ground truth (see :func:`condition_shot`).

    Attributes
    ----------
    frame_numbers : tuple of int
    plate : (H, W, 3) ndarray of float32
        The true clean plate (noise-free, gain 1, no walker, no shadow).
    contact_rows : tuple of float
        Per frame, the image row of the walker's contact line (the soles).
    gains : tuple of float
        Per frame, the global gain applied (flicker).
    """

    frame_numbers: tuple
    plate: np.ndarray
    contact_rows: tuple
    gains: tuple
    _frames: tuple = field(repr=False)
    _alpha: tuple = field(repr=False)
    _parts: tuple = field(repr=False)
    _shadow: tuple = field(repr=False)
    _reflection: tuple = field(repr=False)

    def __len__(self) -> int:
        return len(self.frame_numbers)

    def frames(self) -> Iterator[tuple[int, np.ndarray]]:
        """``(frame number, frame)``: (H, W, 3) float32 scene-linear, as decoded from 8 bits."""
        for f, img in zip(self.frame_numbers, self._frames):
            yield f, img.copy()

    def frame(self, i: int) -> np.ndarray:
        """Frame by index (0-based)."""
        return self._frames[i].copy()

    def true_alpha(self, i: int) -> np.ndarray:
        """Walker coverage of frame ``i`` (index), (H, W) float32 in [0, 1]."""
        return self._alpha[i].copy()

    def true_matte(self, i: int) -> np.ndarray:
        """Walker matte of frame ``i`` (index): coverage of at least one half, (H, W) bool."""
        return self._alpha[i] >= 0.5

    def part_mask(self, i: int, part: str) -> np.ndarray:
        """Pixels of frame ``i`` mostly covered by ``part`` (``"trousers"``, ``"shirt"``, ...)."""
        return self._parts[i][part].copy()

    def shadow_mask(self, i: int) -> np.ndarray:
        """Pixels of frame ``i`` darkened by the shadows (and not covered by the walker)."""
        return self._shadow[i].copy()

    def reflection_mask(self, i: int) -> np.ndarray:
        """Pixels of frame ``i`` where the reflection changes the floor visibly."""
        return self._reflection[i].copy()


def _figure_segments(phase, x_hip, height_px, contact_row):
    """The figure's capsules ``(part, a, b, r)`` in paint order (back to front), in pixels."""
    s = height_px
    swing = 0.42 * math.sin(phase)           # thigh angle from vertical, radians
    arm = 0.35 * math.sin(phase)

    def leg(sign):
        th = sign * swing
        knee_bend = 0.45 * max(0.0, math.sin(phase * sign * -1.0 + 0.6)) if sign else 0.0
        sh = th - knee_bend                   # the shin bends backwards
        hip = np.array([0.0, 0.0])
        knee = hip + _THIGH * s * np.array([math.sin(th), math.cos(th)])
        ankle = knee + _SHIN * s * np.array([math.sin(sh), math.cos(sh)])
        toe = ankle + np.array([_FOOT * s, 0.02 * s])
        return hip, knee, ankle, toe

    legs = {sign: leg(sign) for sign in (1.0, -1.0)}
    # Hip height: the lowest sole touches the contact line.
    lowest = max(max(p[1] for p in pts[2:]) for pts in legs.values()) + _FOOT_R * s
    hip_y = contact_row - lowest
    off = np.array([x_hip, hip_y])
    shoulder = off + np.array([0.015 * s, -0.30 * s])
    head = shoulder + np.array([0.02 * s, -0.13 * s])

    def arm_pts(sign):
        a = sign * arm
        elbow = shoulder + _UPPER_ARM * s * np.array([math.sin(a), math.cos(a)])
        wrist = elbow + _FOREARM * s * np.array([math.sin(a + 0.25), math.cos(a + 0.25)])
        return elbow, wrist

    segs = []
    back, front = (-1.0, 1.0)
    for sign in (back,):
        elbow, wrist = arm_pts(-sign)
        segs += [("shirt", shoulder, elbow, _ARM_R * s), ("shirt", elbow, wrist, _ARM_R * s),
                 ("skin", wrist, wrist + np.array([0.01 * s, 0.04 * s]), 0.03 * s)]
    for sign in (back, front):
        hip, knee, ankle, toe = (p + off for p in legs[sign])
        segs += [("trousers", hip, knee, _LEG_R * s), ("trousers", knee, ankle, _LEG_R * s * 0.9),
                 ("shoes", ankle, toe, _FOOT_R * s)]
        if sign == back:
            segs += [("shirt", shoulder, off + np.array([0.0, -0.02 * s]), _TORSO_R * s)]
    elbow, wrist = arm_pts(-front)
    segs += [("shirt", shoulder, elbow, _ARM_R * s), ("shirt", elbow, wrist, _ARM_R * s),
             ("skin", wrist, wrist + np.array([0.01 * s, 0.04 * s]), 0.03 * s),
             ("skin", shoulder + np.array([0.0, -0.03 * s]), head, 0.035 * s),
             ("skin", head, head, _HEAD_R * s),
             ("hair", head + np.array([-0.01 * s, -0.03 * s]), head + np.array([-0.02 * s,
                                                                                -0.035 * s]),
              _HEAD_R * s * 0.85)]
    return segs


def _paint(segs, colours, shape, box):
    """Rasterise the figure at _SS x _SS sub-samples inside ``box``: colour, coverage, parts."""
    h, w = shape
    x0, y0, x1, y1 = box
    sub_y = (np.arange(y0 * _SS, y1 * _SS) + 0.5) / _SS - 0.5
    sub_x = (np.arange(x0 * _SS, x1 * _SS) + 0.5) / _SS - 0.5
    py, px = np.meshgrid(sub_y, sub_x, indexing="ij")
    label = np.full(py.shape, -1, np.int16)
    names = list(colours)
    for part, a, b, r in segs:
        label[_segment_mask(px, py, a, b, r)] = names.index(part)
    return label, names


def condition_shot(*, n_frames=40, width=256, height=192, first_frame=1,
                   walker_height_frac=0.6, contrast=0.045, clothing=None,
                   wall=(0.30, 0.27, 0.22), floor=(0.40, 0.38, 0.34), noise=4 / 255,
                   flicker=0.03, busy=False, shadow=False, reflection=False,
                   reflectivity=0.35, shadow_strength=0.5, seed=0) -> ConditionShot:
    """Render a flat walker crossing a room under the given conditions.

    Parameters
    ----------
    n_frames : int
        Frames; the walker crosses the whole width (entering and leaving).
    width, height : int
        Image size in pixels.
    first_frame : int
        Number of the first frame.
    walker_height_frac : float
        The walker's height as a fraction of the image height.
    contrast : float
        Without ``clothing``: the shirt is this much (sRGB code-value
        fraction, e.g. 0.045 = 11.5 codes) darker than the wall and the
        trousers this much darker than the floor, each with a hue of its own
        (blue shifted by +0.03, red or green by -0.02): the
        clothing is not a darker copy of the background's colour, which no
        matte can tell from a faint shadow.
    clothing : dict, optional
        Linear RGB per part (``shirt``, ``trousers``, ``shoes``, ``skin``,
        ``hair``), overriding the above.
    wall, floor : tuple of float
        Mean linear RGB of the wall and the floor.
    noise : float
        Standard deviation of the sensor noise per channel, in sRGB code-value
        fractions (4 / 255 = 4 codes), added before 8-bit quantisation.
    flicker : float
        The per-frame gain is uniform in ``[1 - flicker, 1 + flicker]``.
    busy : bool
        Add a patch of wall in the top right whose pixels change every frame
        (standard deviation 0.06 in code values, smooth over a few pixels).
    shadow : bool
        A soft contact shadow under the feet and a hard cast shadow.
    reflection : bool
        A mirrored, dimmer copy of the walker below the contact line.
    reflectivity : float
        Blend weight of the reflection at the contact line (fades below it).
    shadow_strength : float
        Fraction of the light the shadows take away (0.5: the floor at half).
    seed : int
        Seeds noise, flicker and the room texture.

    Returns
    -------
    ConditionShot
    """
    rng = np.random.default_rng(seed)
    h, w = int(height), int(width)
    s = walker_height_frac * h
    contact = 0.82 * h
    horizon = contact - 0.30 * s                      # floor visible behind the lower legs
    rows = np.arange(h)[:, None]
    wall_rgb = np.asarray(wall, np.float32)
    floor_rgb = np.asarray(floor, np.float32)
    tex_wall = 1.0 + 0.05 * _smooth(rng, (h, w), 24) + 0.03 * _smooth(rng, (h, w), 4)
    tex_floor = 1.0 + 0.05 * _smooth(rng, (h, w), 16) + 0.03 * _smooth(rng, (h, w), 3)
    plate = np.where((rows < horizon)[..., None], wall_rgb * tex_wall[..., None],
                     floor_rgb * tex_floor[..., None]).astype(np.float32)
    # A few posters and floor tile joints: structure the matte must not confuse.
    for _ in range(3):
        px0 = int(rng.uniform(0.05, 0.8) * w)
        py0 = int(rng.uniform(0.05, 0.35) * h)
        plate[py0:py0 + h // 6, px0:px0 + w // 10] = rng.uniform(0.1, 0.6, 3)
    for x in range(0, w, max(8, w // 8)):
        plate[int(horizon):, x] *= 0.85
    plate = np.clip(plate, 0.0, 1.0)

    if clothing is None:
        def darker(rgb, tint):
            code = linear_to_srgb(np.asarray(rgb, np.float64)) - contrast + np.asarray(tint)
            return tuple(float(v) for v in srgb_to_linear(np.clip(code, 0, 1)))
        colours = {"shirt": darker(wall_rgb, (-0.02, 0.0, 0.03)),
                   "trousers": darker(floor_rgb, (0.0, -0.02, 0.03)),
                   "shoes": (0.05, 0.04, 0.035), "skin": (0.56, 0.36, 0.26),
                   "hair": (0.06, 0.035, 0.02)}
    else:
        colours = {"shirt": (0.5, 0.1, 0.1), "trousers": (0.05, 0.05, 0.06),
                   "shoes": (0.05, 0.04, 0.035), "skin": (0.56, 0.36, 0.26),
                   "hair": (0.06, 0.035, 0.02)}
        colours.update(clothing)
    names = list(colours)
    palette = np.array([colours[k] for k in names], np.float32)

    busy_box = (int(0.70 * w), int(0.03 * h), int(0.97 * w), int(0.30 * h))
    start, end = -0.25 * w, 1.25 * w
    frames, alphas, parts, shadows, reflections, gains, contacts = [], [], [], [], [], [], []
    for i in range(int(n_frames)):
        t = i / max(1, n_frames - 1)
        x_hip = start + t * (end - start)
        phase = 2.0 * math.pi * i / 9.0
        segs = _figure_segments(phase, x_hip, s, contact)
        colour = plate.copy()
        alpha = np.zeros((h, w), np.float32)
        part_masks = {k: np.zeros((h, w), bool) for k in names}
        shadow_mask = np.zeros((h, w), bool)
        refl_mask = np.zeros((h, w), bool)
        # Box around the figure (and its mirror image below the contact line).
        pts = np.array([p for seg in segs for p in (seg[1], seg[2])])
        bx0 = int(max(0, math.floor(pts[:, 0].min() - 0.45 * s)))
        bx1 = int(min(w, math.ceil(pts[:, 0].max() + 0.45 * s)))
        by0 = int(max(0, math.floor(pts[:, 1].min() - 0.12 * s)))
        by1 = h
        if bx1 > bx0:
            label, _ = _paint(segs, colours, (h, w), (bx0, by0, bx1, by1))
            hh, ww = by1 - by0, bx1 - bx0
            sub_rows = (np.arange(by0 * _SS, by1 * _SS) + 0.5) / _SS - 0.5
            sub_cols = (np.arange(bx0 * _SS, bx1 * _SS) + 0.5) / _SS - 0.5
            bg_sub = np.repeat(np.repeat(plate[by0:by1, bx0:bx1], _SS, 0), _SS, 1)
            floor_sub = (sub_rows >= horizon)[:, None]
            light = np.ones(label.shape, np.float32)
            if shadow:
                # Contact shadow: a soft ellipse centred under the hip.
                cx = x_hip + 0.03 * s
                ex = (sub_cols[None, :] - cx) / (0.32 * s)
                ey = (sub_rows[:, None] - contact) / (0.045 * s)
                soft = np.clip(1.6 - 1.6 * np.sqrt(ex * ex + ey * ey), 0.0, 1.0)
                # Cast shadow: the figure's legs squashed and sheared onto the floor.
                src_rows = contact - (sub_rows - contact) / 0.35
                src_cols = sub_cols[None, :] - 0.9 * (sub_rows[:, None] - contact)
                ri = np.round((src_rows - by0 * 1.0 + 0.5) * _SS - 0.5).astype(int)
                ci = np.round((src_cols - bx0 + 0.5) * _SS - 0.5).astype(int)
                ok = (ri[:, None] >= 0) & (ri[:, None] < label.shape[0]) & (ci >= 0) \
                    & (ci < label.shape[1]) & (sub_rows[:, None] > contact)
                cast = np.zeros(label.shape, bool)
                rr = np.broadcast_to(np.clip(ri, 0, label.shape[0] - 1)[:, None], ci.shape)
                cc = np.clip(ci, 0, label.shape[1] - 1)
                cast[ok] = label[rr[ok], cc[ok]] >= 0
                dark = np.maximum(soft, cast.astype(np.float32)) * floor_sub
                light = 1.0 - shadow_strength * dark
            lit = bg_sub * light[..., None]
            if reflection:
                # Mirror the figure about the contact line; the floor blends it in.
                src_rows = 2.0 * contact - sub_rows
                ri = np.round((src_rows - by0 + 0.5) * _SS - 0.5).astype(int)
                below = (sub_rows > contact) & (ri >= 0) & (ri < label.shape[0])
                mirror = np.full(label.shape, -1, np.int16)
                mirror[below] = label[np.clip(ri[below], 0, label.shape[0] - 1)]
                fade = reflectivity * np.exp(-(sub_rows - contact) / (0.25 * s))
                weight = np.where(mirror >= 0, fade[:, None], 0.0).astype(np.float32)
                mcol = palette[np.maximum(mirror, 0)]
                lit = lit * (1.0 - weight[..., None]) + mcol * weight[..., None]
            fig = label >= 0
            sub = np.where(fig[..., None], palette[np.maximum(label, 0)], lit)

            def down(a):
                return a.reshape(hh, _SS, ww, _SS, *a.shape[2:]).mean(axis=(1, 3))

            colour[by0:by1, bx0:bx1] = down(sub)
            alpha[by0:by1, bx0:bx1] = down(fig.astype(np.float32))
            for k, name in enumerate(names):
                part_masks[name][by0:by1, bx0:bx1] = down((label == k).astype(np.float32)) >= 0.5
            change = np.abs(down(lit) - plate[by0:by1, bx0:bx1]).max(axis=2)
            visible = change > 0.004                  # one code value at mid-grey
            no_walker = alpha[by0:by1, bx0:bx1] < 0.5
            if shadow:
                shadow_mask[by0:by1, bx0:bx1] = visible & (down(light) < 0.99) & no_walker
            if reflection:
                refl_mask[by0:by1, bx0:bx1] = visible & (down(weight) > 0) & no_walker
        gain = 1.0 + rng.uniform(-flicker, flicker) if flicker else 1.0
        lin = colour * np.float32(gain)
        if busy:
            x0, y0, x1, y1 = busy_box
            wobble = 0.06 * _smooth(rng, (y1 - y0, x1 - x0), 3)
            code = linear_to_srgb(np.clip(lin[y0:y1, x0:x1], 0, 1)) + wobble[..., None]
            lin[y0:y1, x0:x1] = srgb_to_linear(np.clip(code, 0, 1))
        code = linear_to_srgb(np.clip(lin, 0.0, 1.0))
        if noise:
            code = code + rng.normal(0.0, noise, code.shape)
        code = np.round(np.clip(code, 0.0, 1.0) * 255.0) / 255.0
        frames.append(srgb_to_linear(code).astype(np.float32))
        alphas.append(alpha)
        parts.append(part_masks)
        shadows.append(shadow_mask)
        reflections.append(refl_mask)
        gains.append(float(gain))
        contacts.append(float(contact))
    numbers = tuple(range(int(first_frame), int(first_frame) + int(n_frames)))
    return ConditionShot(frame_numbers=numbers, plate=plate.astype(np.float32),
                         contact_rows=tuple(contacts), gains=tuple(gains),
                         _frames=tuple(frames), _alpha=tuple(alphas), _parts=tuple(parts),
                         _shadow=tuple(shadows), _reflection=tuple(reflections))
