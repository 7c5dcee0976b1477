"""Background models: the clean plate of a fixed-camera shot.

The contract (:class:`BackgroundModel`, :class:`Option`,
:func:`validate_options`) and the driver :func:`build_plate` live in
:mod:`walkswap.background.base`; the built-in models are
:class:`HistogramModeBackground` (``"histogram-mode"``, the default) and
:class:`MedianBackground` (``"median"``).  The plate stage,
:func:`write_plate`, runs a model over a shot and writes the plate.  Plugins find them through the
``walkswap.background_models`` entry-point group like any other model.
"""

from walkswap.background.base import (
    API_VERSION,
    BackgroundModel,
    Option,
    build_partial,
    build_plate,
    can_partial,
    plate_noise,
    validate_options,
)
from walkswap.background.histogram import HistogramModeBackground
from walkswap.background.median import MedianBackground
from walkswap.background.plate import read_plate_partial, write_plate, write_plate_partial

__all__ = [
    "API_VERSION",
    "BackgroundModel",
    "Option",
    "build_partial",
    "build_plate",
    "can_partial",
    "plate_noise",
    "validate_options",
    "HistogramModeBackground",
    "MedianBackground",
    "write_plate",
    "write_plate_partial",
    "read_plate_partial",
]
