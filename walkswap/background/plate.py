"""The plate stage: a background model run over a shot, the clean plate written out."""

from __future__ import annotations

from walkswap.background.base import build_plate
from walkswap.progress import chained
from walkswap.validate import check_output_file, plugin_passes

__all__ = ["write_plate"]


def write_plate(seq, output, *, model="histogram-mode", options=None, progress=None):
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

    Returns
    -------
    (H, W, 3) float32 ndarray
        The plate as computed (the file holds it rounded to its format).
    """
    from walkswap.io import write_image
    from walkswap.plugins import create_plugin

    instance = create_plugin("background", model, options)
    check_output_file(output)
    # a model's passes may depend on its options (the instance knows)
    report = chained(progress, 0, len(seq) * plugin_passes(instance))
    plate = build_plate(instance, lambda: iter(seq), progress=report)
    write_image(output, plate)
    return plate
