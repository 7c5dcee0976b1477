"""Layering of plate, avatar and occluders (docs/design.md §1, §7).

Per frame, in linear light with premultiplied alpha: the background (the
shot's frame with the walker's region taken from the clean plate,
walkswap.cleanup, or the clean plate itself) darkened by the contact
shadow (walkswap.shadow) where there is one, the avatar over it, then the
background's pixels back over the avatar where a static object stands in
front of the walker: unshadowed, so that nothing of the avatar, its shadow
included, shows on an occluder.  Where the avatar and its shadow do not
reach, the background shows as it is.  See docs/compositing.md.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["composite_frame", "pass_layers", "merge_by_depth", "merge_shadows", "to_window"]


def composite_frame(background, avatar_rgba, occlusion=None, *, shadow=None) -> np.ndarray:
    """One composited frame.

    Parameters
    ----------
    background : (H, W, 3) float32
        Scene-linear: the clean plate, or the shot's frame with the walker
        cleaned up (:func:`walkswap.cleanup.background_frame`).
    avatar_rgba : (H, W, 4) float32
        Premultiplied avatar render.
    occlusion : (H, W) bool or float, optional
        Occluder mask (1 = the plate's object is in front).
    shadow : (H, W) float, optional
        Contact shadow 0..1 (``strength * density``): the plate under the
        avatar is multiplied by ``1 - shadow``.

    Returns
    -------
    (H, W, 4) float32
        Premultiplied RGBA; alpha is 1 everywhere (the plate is opaque).
    """
    plate = np.asarray(background, np.float32)
    av = np.asarray(avatar_rgba, np.float32)
    if plate.shape[:2] != av.shape[:2] or av.shape[2] != 4:
        raise ValueError(f"plate {plate.shape} and avatar {av.shape} do not match")
    # the plate with an opaque alpha (cv2.merge: a quarter of the time of
    # numpy's strided copies)
    out = cv2.merge([np.ascontiguousarray(plate), np.ones(plate.shape[:2], np.float32)])
    # Outside the box of the avatar's and the shadow's nonzero pixels the
    # composite is the plate itself (no avatar to lay over it, nothing to
    # darken, the occluder shows the plate too): the arithmetic is done in
    # that box only.
    box = _nonzero_box(av, shadow)
    if box is None:
        return out
    plate = plate[box]
    base = plate
    if shadow is not None:
        base = base * (1.0 - np.clip(np.asarray(shadow)[box].astype(np.float32), 0, 1))[..., None]
    av = av[box]
    a = av[..., 3:4]
    rgb = av[..., :3] + base * (1.0 - a)
    if occlusion is not None:
        o = np.clip(np.asarray(occlusion)[box].astype(np.float32), 0, 1)[..., None]
        rgb = plate * o + rgb * (1.0 - o)
    out[box + (slice(0, 3),)] = rgb
    return out


def _nonzero_box(image, plane=None):
    """The ``(rows, cols)`` slices of the box around the nonzero pixels of an
    (H, W, C) ``image`` and an (H, W) ``plane`` (optional), or None if none."""
    rows = np.any(image != 0, axis=(1, 2))
    if plane is not None:
        plane = np.asarray(plane)
        rows |= np.any(plane != 0, axis=1)
    r = np.flatnonzero(rows)
    if r.size == 0:
        return None
    y0, y1 = int(r[0]), int(r[-1]) + 1
    h, w, c = image.shape
    # over the rows' columns as one axis: numpy reduces a leading axis fast
    cols = np.any(image[y0:y1].reshape(-1, w * c) != 0, axis=0).reshape(w, c).any(axis=1)
    if plane is not None:
        cols |= np.any(plane[y0:y1] != 0, axis=0)
    c = np.flatnonzero(cols)
    return slice(y0, y1), slice(int(c[0]), int(c[-1]) + 1)


def pass_layers(*, composite, cleanplate=None, cleanup=None, matte=None, avatar_rgba=None,
                avatar_z=None, occlusion=None, shadow=None) -> dict:
    """The channels of one multichannel EXR of passes, named for Nuke/Natron.

    The composite is the unprefixed ``R, G, B, A``; the other passes are the
    layers ``cleanplate``, ``cleanup`` (``cleanup.A``, where the clean plate
    replaces the shot's frame under the avatar: :mod:`walkswap.cleanup`),
    ``matte``, ``avatar`` (premultiplied RGBA),
    ``depth`` (``depth.Z``: the avatar's depth, metres along the camera
    axis), ``occlusion`` and ``shadow`` (``shadow.A``, the amount the plate
    is darkened: composite = plate x (1 - shadow.A) under the avatar); no
    layer has more than four channels.  Each is (H, W[, C]) and optional
    except the composite.
    """
    ch = {"R": composite[..., 0], "G": composite[..., 1], "B": composite[..., 2],
          "A": composite[..., 3]}
    if cleanplate is not None:
        ch.update({"cleanplate.R": cleanplate[..., 0], "cleanplate.G": cleanplate[..., 1],
                   "cleanplate.B": cleanplate[..., 2]})
    if cleanup is not None:
        ch["cleanup.A"] = np.asarray(cleanup, np.float32)
    if matte is not None:
        ch["matte.A"] = np.asarray(matte, np.float32)
    if avatar_rgba is not None:
        for i, c in enumerate("RGBA"):
            ch[f"avatar.{c}"] = avatar_rgba[..., i]
    if avatar_z is not None:
        ch["depth.Z"] = np.asarray(avatar_z, np.float32)
    if occlusion is not None:
        ch["occlusion.A"] = np.asarray(occlusion, np.float32)
    if shadow is not None:
        ch["shadow.A"] = np.asarray(shadow, np.float32)
    return ch


def merge_by_depth(layers):
    """Several premultiplied avatar renders as one, the nearer over the farther per pixel.

    Parameters
    ----------
    layers : sequence of ((H, W, 4) float32, (H, W) float32)
        Each walker's premultiplied RGBA and depth (metres along the optical
        axis, ``inf`` where that avatar is not).

    Returns
    -------
    rgba : (H, W, 4) float32
        Premultiplied; where two avatars cover a pixel the nearer one is
        drawn over the other (``near + (1 - near_alpha) * far``).
    depth : (H, W) float32
        The nearest depth.
    """
    layers = list(layers)
    if not layers:
        raise ValueError("merge_by_depth needs at least one layer")
    rgba = np.asarray(layers[0][0], np.float32)
    depth = np.asarray(layers[0][1], np.float32)
    for other_rgba, other_depth in layers[1:]:
        b = np.asarray(other_rgba, np.float32)
        zb = np.asarray(other_depth, np.float32)
        if b.shape != rgba.shape or zb.shape != depth.shape:
            raise ValueError(f"avatar layers differ in size: {rgba.shape} and {b.shape}")
        a_near = zb < depth                      # the other one is nearer here
        front = np.where(a_near[..., None], b, rgba)
        back = np.where(a_near[..., None], rgba, b)
        rgba = front + (1.0 - front[..., 3:4]) * back
        depth = np.minimum(depth, zb)
    return rgba.astype(np.float32, copy=False), depth.astype(np.float32, copy=False)


def merge_shadows(shadows):
    """Several contact shadows (``strength * density``, 0..1) as one: ``1 - prod(1 - s)``.

    One shadow comes back as it is; None entries are skipped, and None is
    returned when there is no shadow at all.
    """
    shadows = [np.asarray(s, np.float32) for s in shadows if s is not None]
    if not shadows:
        return None
    out = shadows[0]
    for s in shadows[1:]:
        out = out + s - out * s
    return out


def to_window(plane, window, display, *, fill=0.0, outside=None) -> np.ndarray:
    """A display-window plane placed in a larger window (a plate's overscan).

    Parameters
    ----------
    plane : (H, W[, C]) ndarray
        Covers the display window.
    window, display : (x, y, width, height)
        The target window (containing the display window) and the display
        window, in pixel coordinates.
    fill : float
        The value outside the display window (0; ``inf`` for depth).
    outside : (h, w[, C]) ndarray, optional
        The values over the whole ``window`` to take outside the display
        window instead of ``fill`` (the clean plate's overscan).

    Returns
    -------
    ndarray
        ``plane`` itself where the windows are the same.
    """
    plane = np.asarray(plane, np.float32)
    if tuple(window) == tuple(display):
        return plane
    wx, wy, ww, wh = window
    dx, dy, dw, dh = display
    if not (wx <= dx and wy <= dy and dx + dw <= wx + ww and dy + dh <= wy + wh):
        raise ValueError(f"window {window} does not contain the display window {display}")
    if outside is not None:
        out = np.array(outside, np.float32, copy=True)
        if out.shape != (wh, ww) + plane.shape[2:]:
            raise ValueError(f"outside is {out.shape}, the window is {ww}x{wh}")
    else:
        out = np.full((wh, ww) + plane.shape[2:], fill, np.float32)
    out[dy - wy:dy - wy + dh, dx - wx:dx - wx + dw] = plane
    return out
