"""The avatar rig file: one rigid mesh per body part with its joint pivot.

A rig file is YAML (docs/avatar.md)::

    name: robot
    parts:
      thigh_l:
        mesh: meshes/thigh.obj     # relative to the rig file; OBJ/PLY/STL/GLB
        parent: pelvis             # optional; checked against the hierarchy
        pivot: [0.0, 0.0, 0.0]     # hip joint in mesh coordinates (m)
        length: 0.43               # hip-to-knee length the mesh was modelled at (m)
        axis: [0, -1, 0]           # optional: pivot -> segment end in mesh coordinates
        color: [0.3, 0.35, 0.4]    # optional, linear RGB in [0, 1]

Mesh coordinates are those of the standing rest pose: **+x the walker's
left, +y up, +z forward** (right-handed), metres.  A limb hangs down from
its pivot along −y; the torso and the head point up (+y) from theirs.
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from walkswap.errors import InputError

__all__ = ["PART_SPECS", "PART_ORDER", "REQUIRED_PARTS", "PartSpec", "RigPart", "Rig",
           "load_rig"]

_TOE = np.array([0.0, -0.039, 0.110])  # ankle -> toe in fractions of H (docs/body-model.md)


@dataclass(frozen=True)
class PartSpec:
    """What a part name means: where it attaches and how it scales.

    Attributes
    ----------
    pivot_joint : str
        Body joint the part's ``pivot`` is placed on.
    end_joint : str or None
        Body point its segment end (pivot + length · axis) is placed on:
        a joint of docs/body-model.md, or ``toe_l/r`` / ``hand_l/r``
        (the avatar-only points), or None (the pelvis).
    axis : (3,) tuple
        Default unit axis, pivot -> segment end, in mesh coordinates.
    scaling : str
        Default scaling: ``"axial"`` (along the axis only: limbs keep their
        girth) or ``"uniform"``.
    parents : tuple of str
        Default parent: the first of these that the rig has (None if none).
    """

    pivot_joint: str
    end_joint: str | None
    axis: tuple
    scaling: str
    parents: tuple


def _unit(v):
    v = np.asarray(v, float)
    return tuple(float(c) for c in v / np.linalg.norm(v))


_DOWN, _UP = (0.0, -1.0, 0.0), (0.0, 1.0, 0.0)
PART_SPECS: dict[str, PartSpec] = {
    "pelvis": PartSpec("pelvis", None, _UP, "uniform", ()),
    "torso": PartSpec("pelvis", "neck", _UP, "axial", ("pelvis",)),
    "head": PartSpec("neck", "head", _UP, "uniform", ("torso",)),
}
for _s in "lr":
    PART_SPECS.update({
        f"upper_arm_{_s}": PartSpec(f"shoulder_{_s}", f"elbow_{_s}", _DOWN, "axial", ("torso",)),
        f"forearm_{_s}": PartSpec(f"elbow_{_s}", f"wrist_{_s}", _DOWN, "axial",
                                  (f"upper_arm_{_s}",)),
        f"hand_{_s}": PartSpec(f"wrist_{_s}", f"hand_{_s}", _DOWN, "uniform", (f"forearm_{_s}",)),
        f"thigh_{_s}": PartSpec(f"hip_{_s}", f"knee_{_s}", _DOWN, "axial", ("pelvis", "torso")),
        f"shank_{_s}": PartSpec(f"knee_{_s}", f"ankle_{_s}", _DOWN, "axial", (f"thigh_{_s}",)),
        f"foot_{_s}": PartSpec(f"ankle_{_s}", f"toe_{_s}", _unit(_TOE), "uniform",
                               (f"shank_{_s}",)),
    })

#: Part names in drawing order.
PART_ORDER = tuple(PART_SPECS)
#: Parts every rig must have.
REQUIRED_PARTS = ("head", "torso", "upper_arm_l", "upper_arm_r", "forearm_l", "forearm_r",
                  "thigh_l", "thigh_r", "shank_l", "shank_r")

_TOP_KEYS = {"name", "parts", "units"}
_PART_KEYS = {"mesh", "parent", "pivot", "length", "axis", "scaling", "color", "texture",
              "metallic", "roughness"}
_SCALINGS = ("axial", "uniform", "none")
_MESH_EXTS = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")
_IMAGE_EXTS = (".png", ".jpg", ".jpeg")


@dataclass(frozen=True, eq=False)
class RigPart:
    """One rigid part of the avatar, as the rig file describes it.

    Attributes
    ----------
    name : str
        Part name (a key of :data:`PART_SPECS`).
    mesh : trimesh.Trimesh
        The part's mesh in its own coordinates (m): all of the file's
        triangles in one mesh (with the file's visual only when the file
        holds a single mesh; the materials live on :attr:`pieces`).
    mesh_path : str
        The ``mesh`` entry as written in the rig file.
    pivot : (3,) ndarray
        Joint position in mesh coordinates (m).
    axis : (3,) ndarray
        Unit direction pivot -> segment end in mesh coordinates, with no x
        (lateral) component: parts rotate about the lateral axis only.
    length : float or None
        Segment length the mesh was modelled at (m); for the pelvis, the
        distance between the two hip joints.  None: the part is not scaled.
    parent : str or None
    scaling : {"axial", "uniform", "none"}
    color : (3,) tuple or None
        Linear RGB base colour; None keeps the mesh's own material.
    texture : (h, w, 3|4) uint8 ndarray or None
        sRGB base-colour texture (needs UV coordinates on the mesh).
    metallic, roughness : float
        PBR factors in [0, 1].
    pieces : tuple of trimesh.Trimesh
        The file's meshes, each with its own visual (material, texture and
        UVs, vertex colours), in part coordinates: a GLB/glTF scene's
        geometries with their node transforms applied.  One for PLY/STL/OFF.
        Empty when the part was built by hand: then :attr:`mesh` is the one
        piece.
    overrides : frozenset of str
        The material keys (``color``, ``texture``, ``metallic``,
        ``roughness``) the rig file sets for this part; the others come from
        the mesh's own material where it has one.
    """

    name: str
    mesh: object
    mesh_path: str
    pivot: np.ndarray
    axis: np.ndarray
    length: float | None
    parent: str | None
    scaling: str
    color: tuple | None = None
    texture: np.ndarray | None = None
    metallic: float = 0.0
    roughness: float = 0.6
    pieces: tuple = ()
    overrides: frozenset = frozenset()

    @property
    def spec(self) -> PartSpec:
        return PART_SPECS[self.name]

    @property
    def meshes(self) -> tuple:
        """:attr:`pieces`, or ``(mesh,)`` for a part built without them."""
        return self.pieces or (self.mesh,)


@dataclass(frozen=True, eq=False)
class Rig:
    """A loaded, validated avatar rig.

    Attributes
    ----------
    path : str
        The rig file.
    name : str
    parts : dict of str to RigPart
        In :data:`PART_ORDER`.
    """

    path: str
    name: str
    parts: dict = field(default_factory=dict)

    def __iter__(self):
        return iter(self.parts.values())


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def _flatten(loaded):
    """The triangle meshes of a loaded file, each in the file's (part) coordinates.

    A scene (what trimesh makes of a GLB/glTF, or of an OBJ with several
    materials) is walked through its graph: every geometry instance gets its
    node's world transform, and keeps its own visual (material, texture,
    UVs, vertex colours) — trimesh's ``force="mesh"`` would concatenate them
    and drop every material.  Point clouds and paths are left out.
    """
    import trimesh

    if isinstance(loaded, trimesh.Trimesh):
        return [loaded]
    if not isinstance(loaded, trimesh.Scene):
        return []
    pieces = []
    for node in loaded.graph.nodes_geometry:
        transform, geom_name = loaded.graph[node]
        geom = loaded.geometry.get(geom_name)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        geom = geom.copy()
        if not np.allclose(transform, np.eye(4)):
            geom.apply_transform(transform)
        pieces.append(geom)
    return pieces


def _merged(pieces):
    """One mesh of all the pieces' triangles (their visuals kept only for a single piece)."""
    import trimesh

    if len(pieces) == 1:
        return pieces[0]
    offsets = np.cumsum([0] + [len(p.vertices) for p in pieces[:-1]])
    return trimesh.Trimesh(vertices=np.concatenate([p.vertices for p in pieces]),
                           faces=np.concatenate([p.faces + o for p, o in zip(pieces, offsets)]),
                           process=False)


def _load_mesh(file: Path, shown: str, err):
    """``(merged mesh, pieces)`` of a mesh file; see :attr:`RigPart.pieces`.

    ``shown`` names the file in messages (as the rig file writes it).
    """
    import trimesh

    if file.stat().st_size == 0:
        err(f"mesh {shown} is an empty file")
    try:
        # process=False keeps the file's vertices as modelled: unmerged ones
        # are how a mesh asks for hard edges (and per-piece vertex colours)
        loaded = trimesh.load(str(file), process=False)
        pieces = _flatten(loaded)
    except Exception as exc:  # trimesh raises many kinds on a bad file
        lines = str(exc).strip().splitlines()
        detail = lines[0] if lines else type(exc).__name__
        err(f"cannot load mesh {shown}: {detail} (not a valid "
            f"{file.suffix.lstrip('.').upper()} file?)")
    if not pieces:
        err(f"mesh {shown} holds no triangles")
    for piece in pieces:
        if not np.all(np.isfinite(piece.vertices)):
            err(f"mesh {shown} has non-finite vertex coordinates")
    return _merged(pieces), tuple(pieces)


def _load_texture(file: Path, err):
    import cv2

    img = cv2.imread(str(file), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint8:
        err(f"cannot read texture {file.name} (expected an 8-bit PNG or JPEG)")
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    order = [2, 1, 0, 3][:img.shape[2]]
    return np.ascontiguousarray(img[..., order])


def _vector(value, err, *, unit=False):
    if (not isinstance(value, (list, tuple)) or len(value) != 3
            or not all(_is_number(v) for v in value)):
        err(f"expected 3 numbers, got {value!r}")
    v = np.array(value, dtype=float)
    if unit:
        n = float(np.linalg.norm(v))
        if n < 1e-9:
            err("expected a non-zero direction")
        v = v / n
        if abs(v[0]) > 1e-6:
            err(f"the axis must lie in the y-z plane (parts rotate about the lateral x axis "
                f"only), got {value!r}")
        v[0] = 0.0
    return v


def _part(name, entry, root: Path, label, parts_in_rig):
    def fail(key):
        def err(msg):
            where = f"part {name!r}" + (f": key {key!r}" if key else "")
            raise InputError(f"{where}: {msg}", path=label)
        return err

    if not isinstance(entry, dict):
        fail(None)(f"expected a mapping of keys, got {type(entry).__name__}")
    unknown = sorted(set(entry) - _PART_KEYS)
    if unknown:
        fail(unknown[0])(f"unknown key; expected some of {sorted(_PART_KEYS)}")
    spec = PART_SPECS[name]
    required = ("mesh", "pivot") if name == "pelvis" else ("mesh", "pivot", "length")
    for key in required:
        if key not in entry:
            fail(key)("missing (required)")

    mesh_rel = entry["mesh"]
    if not isinstance(mesh_rel, str) or not mesh_rel:
        fail("mesh")(f"expected a file name, got {mesh_rel!r}")
    if os.path.splitext(mesh_rel)[1].lower() not in _MESH_EXTS:
        fail("mesh")(f"unsupported mesh format {mesh_rel!r}; expected one of {_MESH_EXTS}")
    file = root / mesh_rel
    if not file.is_file():
        fail("mesh")(f"file not found: {mesh_rel}")
    mesh, pieces = _load_mesh(file, mesh_rel, fail("mesh"))

    pivot = _vector(entry["pivot"], fail("pivot"))
    length = entry.get("length")
    if length is not None and not (_is_number(length) and length > 0):
        fail("length")(f"expected a positive length in metres, got {length!r}")
    axis = _vector(entry.get("axis", list(spec.axis)), fail("axis"), unit=True)
    scaling = entry.get("scaling", spec.scaling)
    if scaling not in _SCALINGS:
        fail("scaling")(f"expected one of {_SCALINGS}, got {scaling!r}")
    if length is None:
        scaling = "none"

    default_parent = next((p for p in spec.parents if p in parts_in_rig), None)
    parent = entry.get("parent", default_parent)
    if parent is not None:
        if not isinstance(parent, str) or parent not in parts_in_rig:
            fail("parent")(f"unknown parent {parent!r}; expected one of the rig's parts "
                           f"{sorted(parts_in_rig)} or null")
        if parent == name:
            fail("parent")("a part cannot be its own parent")

    color = entry.get("color")
    if color is not None:
        if (not isinstance(color, (list, tuple)) or len(color) != 3
                or not all(_is_number(c) and 0.0 <= c <= 1.0 for c in color)):
            fail("color")(f"expected linear [r, g, b] in [0, 1], got {color!r}")
        color = tuple(float(c) for c in color)
    texture = None
    if entry.get("texture") is not None:
        tex_rel = entry["texture"]
        if not isinstance(tex_rel, str) or os.path.splitext(tex_rel)[1].lower() not in _IMAGE_EXTS:
            fail("texture")(f"expected a PNG or JPEG file name, got {tex_rel!r}")
        if not (root / tex_rel).is_file():
            fail("texture")(f"file not found: {tex_rel}")
        for piece in pieces:
            uv = getattr(piece.visual, "uv", None)
            if uv is None or len(uv) != len(piece.vertices):
                fail("texture")(f"mesh {mesh_rel} has no UV coordinates to map the texture "
                                f"with")
        texture = _load_texture(root / tex_rel, fail("texture"))
    factors = {}
    for key, default in (("metallic", 0.0), ("roughness", 0.6)):
        v = entry.get(key, default)
        if not (_is_number(v) and 0.0 <= v <= 1.0):
            fail(key)(f"expected a number in [0, 1], got {v!r}")
        factors[key] = float(v)
    overrides = frozenset(k for k in ("color", "texture", "metallic", "roughness")
                          if entry.get(k) is not None)
    return RigPart(name=name, mesh=mesh, mesh_path=mesh_rel, pivot=pivot, axis=axis,
                   length=None if length is None else float(length), parent=parent,
                   scaling=scaling, color=color, texture=texture, **factors,
                   pieces=pieces, overrides=overrides)


def load_rig(path) -> Rig:
    """Read and validate a rig file.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML rig file; mesh and texture paths in it are relative to it.

    Returns
    -------
    Rig

    Raises
    ------
    InputError
        Unreadable file or invalid content; the message names the file, the
        part and the key, e.g. ``avatar.yaml: part 'thigh_l': key 'mesh':
        file not found: meshes/thigh.obj``.
    """
    import yaml

    file = Path(os.fspath(path))
    label = os.fspath(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read the rig file: {exc.strerror or exc}", path=label) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError(f"not valid YAML: {exc}", path=label) from None
    if not isinstance(data, dict):
        raise InputError("expected a mapping with a 'parts' key", path=label)
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise InputError(f"key {unknown[0]!r}: unknown top-level key; expected some of "
                         f"{sorted(_TOP_KEYS)}", path=label)
    if data.get("units", "m") != "m":
        raise InputError(f"key 'units': only 'm' (metres) is supported, got {data['units']!r}",
                         path=label)
    parts = data.get("parts")
    if not isinstance(parts, dict) or not parts:
        raise InputError("key 'parts': missing or empty (expected a mapping of part name to "
                         "its entry)", path=label)
    for name in parts:
        if name not in PART_SPECS:
            raise InputError(f"part {name!r}: unknown part; expected some of {list(PART_ORDER)}",
                             path=label)
    for name in REQUIRED_PARTS:
        if name not in parts:
            raise InputError(f"part {name!r}: missing (every rig needs {list(REQUIRED_PARTS)})",
                             path=label)
    root = file.parent
    names = set(parts)
    loaded = {name: _part(name, parts[name], root, label, names)
              for name in PART_ORDER if name in parts}
    for name in loaded:  # parents must form a tree
        seen, p = {name}, loaded[name].parent
        while p is not None:
            if p in seen:
                raise InputError(f"part {name!r}: key 'parent': the parents form a cycle "
                                 f"through {p!r}", path=label)
            seen.add(p)
            p = loaded[p].parent
    rig_name = data.get("name", file.stem)
    if not isinstance(rig_name, str):
        raise InputError(f"key 'name': expected a string, got {rig_name!r}", path=label)
    return Rig(path=label, name=rig_name, parts=loaded)
