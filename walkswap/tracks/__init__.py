"""Joint tracks: the :class:`PoseTrack` and its versioned JSON file.

The file format (``"schema": "walkswap.tracks"``, ``"version": 2``) is
documented in docs/tracks-schema.md; its JSON Schema ships as
``walkswap/tracks/schemas/tracks-3.json``.
"""

from walkswap.tracks.io import (AXES, DECIMALS, UNITS, UPGRADES, dumps_tracks, load_schema,
                                read_tracks, upgrade_tracks_dict, validate_tracks_dict,
                                write_tracks)
from walkswap.tracks.model import (FRAME_FLAGS, JOINT_NAMES, PARAM_NAMES, REQUIRED_SEGMENTS,
                                   SCHEMA_NAME, SCHEMA_VERSION, STANCES, PoseTrack)

__all__ = ["PoseTrack", "read_tracks", "write_tracks", "validate_tracks_dict",
           "upgrade_tracks_dict", "dumps_tracks", "load_schema", "UPGRADES",
           "SCHEMA_NAME", "SCHEMA_VERSION", "PARAM_NAMES", "JOINT_NAMES", "STANCES",
           "FRAME_FLAGS", "REQUIRED_SEGMENTS", "UNITS", "AXES", "DECIMALS"]


def __getattr__(name):
    # The exporters import the body model; load them only when asked for.
    if name in ("write_bvh", "read_bvh", "track_to_bvh"):
        from walkswap.tracks import bvh

        return getattr(bvh, name)
    if name == "write_gltf":
        from walkswap.tracks.gltf import write_gltf

        return write_gltf
    raise AttributeError(f"module 'walkswap.tracks' has no attribute {name!r}")
