"""The avatar: an articulated rig posed from a track and rendered through its camera.

- :mod:`walkswap.avatar.rig`: the rig file (``load_rig``; ``default_rig_path``,
  the default avatar shipped as package data),
- :mod:`walkswap.avatar.pose`: leg normalisation and posing (``pose_avatar``),
- :mod:`walkswap.avatar.render`: pyrender rendering (``render_avatar``,
  ``render_sequence``),
- :mod:`walkswap.avatar.gl`: the process-wide offscreen renderer.

Format and conventions: docs/avatar.md.  The names below are loaded on first
use, so that importing :mod:`walkswap.avatar.gl` (as the synthetic shots do)
does not pull in trimesh or the body model.
"""

__all__ = ["Rig", "RigPart", "load_rig", "default_rig_path", "pose_avatar", "posed_joints",
           "render_avatar", "render_sequence", "AvatarRenderer", "Lighting", "Light",
           "default_lighting"]

_HOMES = {"Rig": "rig", "RigPart": "rig", "load_rig": "rig", "default_rig_path": "rig",
          "pose_avatar": "pose", "posed_joints": "pose", "render_avatar": "render",
          "render_sequence": "render", "AvatarRenderer": "render", "Lighting": "render",
          "Light": "render", "default_lighting": "render"}


def __getattr__(name):
    if name in _HOMES:
        import importlib

        return getattr(importlib.import_module(f"walkswap.avatar.{_HOMES[name]}"), name)
    raise AttributeError(f"module 'walkswap.avatar' has no attribute {name!r}")
