"""The plate stage: a background model run over a shot, the clean plate written out."""

from __future__ import annotations

import numpy as np

from walkswap.background.base import build_plate
from walkswap.progress import chained
from walkswap.validate import check_output_file, plugin_passes

__all__ = ["write_plate", "write_plate_partial", "read_plate_partial", "noise_path",
           "write_noise", "read_noise"]


def _plate_frames(seq, overscan):
    """The frames a plate is built from, and the windows it is written with.

    With ``overscan`` (an EXR plate whose data window is larger than its
    display window) the frames are read over the union of both windows and
    the plate keeps the shot's data and display windows; else the display
    window only.
    """
    full = overscan and not seq.is_movie and seq.full_window != seq.windows[1]
    windows = {"origin": seq.full_window[:2], "display_window": seq.windows[1]} if full else {}

    def frames():
        return seq.iter_full() if full else iter(seq)     # both read ahead on threads

    return frames, windows


def write_plate(seq, output, *, model="histogram-mode", options=None, progress=None,
                colorspace=None, overscan=False, partials=None):
    """Build the clean plate of ``seq`` with a background model and write it.

    Parameters
    ----------
    seq : walkswap.io.Sequence
        The shot (iterating yields ``(frame, image)``).
    output : str or os.PathLike
        ``.exr`` (linear half float) or ``.png`` (8-bit sRGB); its folder
        is checked before the long work.
    model : str
        Background model plugin name.
    options : dict, optional
        The model's options (validated by the plugin).
    progress : callable, optional
        ``progress(done, total)`` in frames of all the model's passes.
    colorspace : str, optional
        EXR only: the file's OCIO colour space (default the working space
        ``seq.working``, in which the plate is computed).
    overscan : bool
        Build the plate over the shot's :attr:`~walkswap.io.FrameSequence.full_window`
        (an EXR plate's overscan, data window larger than display window)
        and write it with the shot's data and display windows.  Default:
        the display window only.
    partials : list of str, optional
        Partial statistics files of chunks that cover ``seq`` exactly
        (:func:`write_plate_partial`), made with the same model and
        options: merged in place of the model's first pass (the plate is
        the same as without them, bit for bit).

    Returns
    -------
    (H, W, 3) float32 ndarray
        The plate as computed (the file holds it rounded to its format).
        The model's per-pixel noise, where it has one, is written beside it
        (:func:`write_noise`: ``PLATE.noise.exr``).
    """
    from walkswap.io import write_image
    from walkswap.plugins import create_plugin

    instance = create_plugin("background", model, options)
    check_output_file(output)
    # a model's passes may depend on its options (the instance knows)
    report = chained(progress, 0, len(seq) * plugin_passes(instance))
    frames, windows = _plate_frames(seq, overscan)
    parts = None if partials is None else [read_plate_partial(p) for p in partials]
    plate = build_plate(instance, frames, progress=report, partials=parts)
    write_image(output, plate, working=getattr(seq, "working", None) or "lin_rec709_scene",
                colorspace=colorspace if str(output).lower().endswith(".exr") else None,
                **windows)
    from walkswap.background.base import plate_noise

    # the adaptive matte's noise model
    write_noise(output, plate_noise(instance, plate.shape), **windows)
    return plate


# -- map-reduce: a chunk's partial statistics ---------------------------------------------

def write_plate_partial(seq, output, *, model="histogram-mode", options=None,
                        progress=None, overscan=False) -> bool:
    """Write the partial background statistics of the frames of ``seq`` (a chunk).

    Parameters
    ----------
    seq : walkswap.io.Sequence
        The chunk's frames.
    output : str or os.PathLike
        The partial's file (``.npz``), written atomically.
    model, options, overscan
        As :func:`write_plate` (the partials of a plate with overscan are
        made with it too).
    progress : callable, optional
        ``progress(done, total)`` in frames.

    Returns
    -------
    bool
        False (nothing written) for a model without partial statistics
        (:func:`walkswap.background.base.can_partial`): its plate is
        computed whole.
    """
    import io
    import os

    from walkswap.background.base import build_partial, can_partial
    from walkswap.io import atomic_write_bytes
    from walkswap.plugins import create_plugin

    instance = create_plugin("background", model, options)
    if not can_partial(instance):
        return False
    frames, _windows = _plate_frames(seq, overscan)
    part = build_partial(instance, frames(), progress=progress)
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.asarray(v) for k, v in part.items()})
    os.makedirs(os.path.dirname(os.path.abspath(os.fspath(output))), exist_ok=True)
    atomic_write_bytes(output, buf.getvalue())
    return True


def read_plate_partial(path) -> dict:
    """A partial written by :func:`write_plate_partial`, as a dict of arrays."""
    from walkswap.errors import InputError

    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the plate partial: {exc}", path=path) from None


# -- the noise file beside a plate (the adaptive matte reads it) --------------------------

def noise_path(plate_path) -> str:
    """Where a plate's noise is stored: ``shot_plate.exr`` -> ``shot_plate.noise.exr``."""
    import os

    root, _ext = os.path.splitext(os.fspath(plate_path))
    return root + ".noise.exr"


def write_noise(plate_path, noise, **windows) -> str | None:
    """Write the background model's noise beside the plate (or remove a stale one).

    ``noise`` None (a model without a noise model) removes an existing noise
    file, so that a later matte does not use another plate's noise.
    Returns the path written, or None.  ``windows``: ``origin`` and
    ``display_window`` as for the plate (:func:`walkswap.io.write_image`).
    """
    import os

    from walkswap.io import write_image

    path = noise_path(plate_path)
    if noise is None:
        if os.path.exists(path):
            os.remove(path)
        return None
    write_image(path, np.asarray(noise, np.float32), channels=["R", "G", "B"], half=False,
                **windows)
    return path


def read_noise(plate_path, shape=None) -> np.ndarray | None:
    """The noise stored beside a plate, (H, W, 3) float32, or None if there is none.

    A noise file older than its plate (the plate was replaced) or of another
    size is ignored.
    """
    import os

    from walkswap.io import read_rgb

    path = noise_path(plate_path)
    if not os.path.exists(path):
        return None
    if os.path.exists(plate_path) and os.path.getmtime(path) < os.path.getmtime(plate_path):
        return None
    noise = read_rgb(path)
    if shape is not None and noise.shape != tuple(shape):
        return None
    return np.maximum(noise, 0.0).astype(np.float32)
