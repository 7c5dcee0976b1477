"""OpenCV's background subtractors as walkswap clean-plate models.

Registered in the ``walkswap.background_models`` entry-point group:
``mog2`` and ``knn`` (OpenCV), ``gsoc``, ``cnt`` and ``lsbp`` (OpenCV
contrib, ``cv2.bgsegm``).  See :mod:`walkswap_opencv.subtractors`.
"""

from walkswap_opencv.subtractors import (
    CNTBackground,
    GSOCBackground,
    KNNBackground,
    LSBPBackground,
    MOG2Background,
)

__version__ = "0.1.0"

__all__ = ["MOG2Background", "KNNBackground", "GSOCBackground", "CNTBackground",
           "LSBPBackground"]
