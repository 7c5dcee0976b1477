"""The plate stage: a background model run over a shot, the clean plate written out."""

from __future__ import annotations

import numpy as np

from walkswap.background.base import build_plate
from walkswap.progress import chained
from walkswap.validate import check_output_file, plugin_passes

__all__ = ["write_plate", "noise_path", "write_noise", "read_noise"]


def write_plate(seq, output, *, model="histogram-mode", options=None, progress=None,
                colorspace=None, overscan=False):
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
    full = overscan and not seq.is_movie and seq.full_window != seq.windows[1]
    windows = {"origin": seq.full_window[:2], "display_window": seq.windows[1]} if full else {}

    def frames():
        if not full:
            return iter(seq)
        return ((f, seq.read_full(f)) for f in seq.frames)

    plate = build_plate(instance, frames, progress=report)
    write_image(output, plate, working=getattr(seq, "working", None) or "lin_rec709_scene",
                colorspace=colorspace if str(output).lower().endswith(".exr") else None,
                **windows)
    from walkswap.background.base import plate_noise

    # the adaptive matte's noise model
    write_noise(output, plate_noise(instance, plate.shape), **windows)
    return plate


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
