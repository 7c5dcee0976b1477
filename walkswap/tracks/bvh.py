"""BVH export of a :class:`~walkswap.tracks.PoseTrack`, and a small BVH reader.

Conventions (docs/export.md has the full page):

- **Units**: centimetres (the tracks file's metres × 100, the usual
  mocap unit); angles in degrees.
- **Axes**: walkswap's world, right-handed, y up.  The rest pose faces
  +Z with the walker's left along +X (so ``left = up × forward`` as in
  docs/body-model.md); the root's constant ``Yrotation`` turns it onto the
  walking direction.
- **Rest pose**: standing upright, arms hanging down (every walkswap angle
  0), feet flat; the offsets come from the track's body dimensions.
- **Channels**: the root ``Xposition Yposition Zposition Zrotation Xrotation
  Yrotation``, every other joint ``Zrotation Xrotation Yrotation``; rotation
  channels compose left to right (``R = Rz · Rx · Ry``, the BVH rule).  All
  limb motion is an ``Xrotation`` (about the walker's left axis); ``Z`` and
  ``Y`` stay 0 apart from the root's heading.
- **Frames**: BVH frame 0 is the track's first frame; frames step by the
  track's frame step (normally 1), ``Frame Time = step / fps``.  Frames the
  track does not hold, and parameters that are NaN (not fitted), hold the
  parameter's last known value (its first known value before any).

The root sits at the pelvis joint; the root ``OFFSET`` is zero so the
position channels are world positions whether a reader adds them to the
offset (most do) or takes them as absolute (Blender).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from walkswap.body.model import BodyModel
from walkswap.errors import InputError
from walkswap.io.atomic import atomic_write_text
from walkswap.tracks.model import PoseTrack

__all__ = ["CM_PER_M", "SKELETON", "MOCAP_NAMES", "NAMINGS", "ROOT_CHANNELS", "JOINT_CHANNELS",
           "SkeletonMotion", "skeleton_motion", "track_to_bvh", "write_bvh",
           "BvhData", "read_bvh"]

#: Centimetres per metre: BVH files are written in centimetres.
CM_PER_M = 100.0

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")

#: The exported skeleton: ``(joint, parent)`` in file order (parents first).
#: Names are walkswap's joint names (docs/body-model.md) plus ``spine``, a
#: rigid mid-torso joint.  A joint is the pivot its bone turns about, so
#: ``hip_l`` carries the thigh and ``shoulder_l`` the upper arm.
SKELETON = (
    ("pelvis", None),
    ("hip_l", "pelvis"), ("knee_l", "hip_l"), ("ankle_l", "knee_l"),
    ("hip_r", "pelvis"), ("knee_r", "hip_r"), ("ankle_r", "knee_r"),
    ("spine", "pelvis"), ("neck", "spine"), ("head", "neck"),
    ("shoulder_l", "spine"), ("elbow_l", "shoulder_l"), ("wrist_l", "elbow_l"),
    ("shoulder_r", "spine"), ("elbow_r", "shoulder_r"), ("wrist_r", "elbow_r"),
)

#: Joint names for ``naming="mocap"``: the CMU / Mixamo style that
#: retargeting tools (Blender add-ons, HumanIK) map automatically.
MOCAP_NAMES = {
    "pelvis": "Hips", "spine": "Spine", "neck": "Neck", "head": "Head",
    "hip_l": "LeftUpLeg", "knee_l": "LeftLeg", "ankle_l": "LeftFoot",
    "hip_r": "RightUpLeg", "knee_r": "RightLeg", "ankle_r": "RightFoot",
    "shoulder_l": "LeftArm", "elbow_l": "LeftForeArm", "wrist_l": "LeftHand",
    "shoulder_r": "RightArm", "elbow_r": "RightForeArm", "wrist_r": "RightHand",
}

NAMINGS = ("walkswap", "mocap")

_PARAM_COLUMN = {"position": 0, "shoulder_l": 1, "shoulder_r": 2, "elbow_l": 3,
                 "elbow_r": 4, "hip_l": 5, "hip_r": 6, "knee_l": 7, "knee_r": 8}


@dataclass(frozen=True, eq=False)
class SkeletonMotion:
    """A track resampled onto the export skeleton (shared by BVH and glTF).

    Attributes
    ----------
    names : tuple of str
        Joint names in file order (:data:`SKELETON` order, renamed by the
        naming scheme).
    parents : tuple of int
        Parent index per joint, -1 for the root.
    offsets : (J, 3) ndarray
        Rest offset of each joint from its parent, metres, in the parent's
        frame (rest pose facing +Z, left +X, up +Y).  The root's is zero.
    end_sites : dict of int to (3,) ndarray
        End-site offsets (metres) of the leaf joints, by joint index.
    frames : (F,) ndarray of int
        Plate frame number of each exported frame (step ``frame_step``).
    frame_step : int
        Plate frames between two exported frames (1 unless the track itself
        skips frames regularly, e.g. tracked on every 2nd frame).
    fps : float
        Plate frame rate.
    root_position : (F, 3) ndarray
        Pelvis position per frame, world metres.
    heading_deg : float
        Rotation of the whole body about +Y (degrees) mapping the rest facing
        +Z onto the walking direction: ``atan2(f_x, f_z)``.
    lateral_deg : (F, J) ndarray
        Each joint's rotation about its local +X axis (the walker's left),
        degrees, right-handed: positive turns +Y towards +Z, so a limb swung
        forward has a negative value.  0 for the root and rigid joints.
    held : (F,) ndarray of bool
        Frames where at least one parameter was held (not fitted there, or
        the track has no row for that frame).
    notes : tuple of str
        One-line remarks for logs (held frames, never-seen limbs).
    """

    names: tuple
    parents: tuple
    offsets: np.ndarray
    end_sites: dict
    frames: np.ndarray
    frame_step: int
    fps: float
    root_position: np.ndarray
    heading_deg: float
    lateral_deg: np.ndarray
    held: np.ndarray
    notes: tuple = ()

    @property
    def frame_time(self) -> float:
        """Seconds between two exported frames."""
        return self.frame_step / self.fps

    @property
    def n_frames(self) -> int:
        return int(self.frames.size)


def _dimensions(body: dict) -> dict:
    """Segment lengths (m) for the skeleton: the track's, else the standard body's."""
    height = float(body["height_m"])
    try:
        std = BodyModel(height)
    except ValueError as exc:
        raise InputError(f"body.height_m: {exc}") from None
    seg = body["segments"]
    radii = body.get("radii") or {}

    def get(name, default):
        value = seg.get(name, default)
        return float(value)

    dims = {
        "thigh": get("thigh", std.thigh_length),
        "shank": get("shank", std.shank_length),
        "upper_arm": get("upper_arm", std.upper_arm_length),
        "forearm": get("forearm", std.forearm_length),
        "torso": get("torso", std.torso_length),
        "shoulder_width": get("shoulder_width", std.shoulder_width),
        "hip_joint_offset": get("hip_joint_offset", std.hip_joint_offset),
        "neck_to_head": get("neck_to_head", std.neck_to_head),
        "ankle_height": get("ankle_height", std.ankle_height),
        # not in the tracks file: the standard body's (docs/body-model.md)
        "toe_forward": std.toe_forward,
        "hand_reach": std.hand_reach,
        "head_radius": float(radii.get("head_radius", std.head_radius)),
    }
    return dims


def _rest_offsets(d: dict):
    """(J, 3) offsets and end sites in metres, in :data:`SKELETON` order."""
    def up(v):
        return (0.0, v, 0.0)

    half_torso = 0.5 * d["torso"]
    half_sw = 0.5 * d["shoulder_width"]
    off = {
        "pelvis": (0.0, 0.0, 0.0),
        "hip_l": (d["hip_joint_offset"], 0.0, 0.0), "hip_r": (-d["hip_joint_offset"], 0.0, 0.0),
        "knee_l": up(-d["thigh"]), "knee_r": up(-d["thigh"]),
        "ankle_l": up(-d["shank"]), "ankle_r": up(-d["shank"]),
        # walkswap's torso is rigid; the spine joint only splits it for rigs
        "spine": up(half_torso), "neck": up(half_torso), "head": up(d["neck_to_head"]),
        "shoulder_l": (half_sw, half_torso, 0.0), "shoulder_r": (-half_sw, half_torso, 0.0),
        "elbow_l": up(-d["upper_arm"]), "elbow_r": up(-d["upper_arm"]),
        "wrist_l": up(-d["forearm"]), "wrist_r": up(-d["forearm"]),
    }
    ends = {
        # the toe of docs/body-model.md: the foot stays flat on the floor
        "ankle_l": (0.0, -d["ankle_height"], d["toe_forward"]),
        "ankle_r": (0.0, -d["ankle_height"], d["toe_forward"]),
        "head": up(d["head_radius"]),  # top of the head
        "wrist_l": up(-d["hand_reach"]), "wrist_r": up(-d["hand_reach"]),  # hand centre
    }
    names = [n for n, _ in SKELETON]
    offsets = np.array([off[n] for n in names], dtype=float)
    end_sites = {names.index(n): np.array(v, dtype=float) for n, v in ends.items()}
    return offsets, end_sites


def _hold(values: np.ndarray) -> np.ndarray:
    """Fill NaN entries of each column with the last finite value above (the
    first finite value for leading NaNs); an all-NaN column stays NaN."""
    out = values.copy()
    n = out.shape[0]
    for c in range(out.shape[1]):
        col = out[:, c]
        ok = np.isfinite(col)
        if not ok.any() or ok.all():
            continue
        idx = np.where(ok, np.arange(n), -1)
        idx = np.maximum.accumulate(idx)
        idx[idx < 0] = np.flatnonzero(ok)[0]
        out[:, c] = col[idx]
    return out


def skeleton_motion(track, *, naming: str = "walkswap") -> SkeletonMotion:
    """Resample ``track`` onto the export skeleton.

    Parameters
    ----------
    track : PoseTrack
    naming : {"walkswap", "mocap"}
        Joint names: walkswap's (``pelvis``, ``hip_l``, ...) or the CMU /
        Mixamo style of :data:`MOCAP_NAMES` (``Hips``, ``LeftUpLeg``, ...).

    Returns
    -------
    SkeletonMotion

    Raises
    ------
    InputError
        If no frame of the track has a known ``position`` (nothing was
        fitted, so there is nothing to export).
    """
    if not isinstance(track, PoseTrack):
        raise TypeError(f"track: expected a PoseTrack, got {type(track).__name__}")
    if naming not in NAMINGS:
        raise ValueError(f"naming: expected one of {NAMINGS}, got {naming!r}")

    frames = track.frames
    step = int(np.gcd.reduce(np.diff(frames))) if frames.size > 1 else 1
    grid = np.arange(frames[0], frames[-1] + 1, step, dtype=np.int64)
    q = np.full((grid.size, 9), np.nan)
    q[(frames - frames[0]) // step] = track.params
    held = ~np.all(np.isfinite(q), axis=1)
    if not np.isfinite(q[:, 0]).any():
        raise InputError("the track has no fitted frame: nothing to export")
    notes = []
    never = [name for name, c in _PARAM_COLUMN.items() if not np.isfinite(q[:, c]).any()]
    q = _hold(q)
    if never:
        # a limb never seen in the whole shot: leave it hanging (rest pose)
        q[:, [_PARAM_COLUMN[n] for n in never]] = 0.0
        notes.append(f"never fitted, exported at 0 degrees: {', '.join(never)}")
    if held.any():
        notes.append(f"{int(held.sum())} of {grid.size} frames hold earlier values "
                     "(not fitted, or not in the track)")

    d = _dimensions(track.body)
    offsets, end_sites = _rest_offsets(d)
    names = [n for n, _ in SKELETON]
    parents = tuple(-1 if p is None else names.index(p) for _, p in SKELETON)

    rad = np.radians(q[:, 1:])
    sh, el, hip, kn = rad[:, 0:2], rad[:, 2:4], rad[:, 4:6], rad[:, 6:8]
    # The pelvis height rule of docs/body-model.md with this skeleton's
    # segments, so that the stance ankle of the BVH sits at ankle height.
    drop = d["thigh"] * np.cos(hip) + d["shank"] * np.cos(hip - kn)
    y_pelvis = d["ankle_height"] + drop.max(axis=1)
    walk = track.setup.walk
    f = walk.forward
    root = walk.origin + q[:, 0:1] * f
    root[:, 1] += y_pelvis

    # A limb at angle θ from vertical, forward positive, points along
    # -cos θ·up + sin θ·forward; in the rest frame (up +Y, forward +Z, left +X)
    # that is Rx(-θ) applied to -Y.  Children rotate relative to their parent.
    lat = np.zeros((grid.size, len(names)))
    deg = np.degrees
    for s, side in enumerate("lr"):
        lat[:, names.index(f"hip_{side}")] = -deg(hip[:, s])
        lat[:, names.index(f"knee_{side}")] = deg(kn[:, s])  # shank at hip - knee
        lat[:, names.index(f"ankle_{side}")] = deg(hip[:, s] - kn[:, s])  # foot stays flat
        lat[:, names.index(f"shoulder_{side}")] = -deg(sh[:, s])
        lat[:, names.index(f"elbow_{side}")] = -deg(el[:, s])  # forearm at shoulder + elbow
    heading = math.degrees(math.atan2(f[0], f[2]))

    if naming == "mocap":
        names = [MOCAP_NAMES[n] for n in names]
    return SkeletonMotion(names=tuple(names), parents=parents, offsets=offsets,
                          end_sites=end_sites, frames=grid, frame_step=step,
                          fps=float(track.setup.fps), root_position=root,
                          heading_deg=heading, lateral_deg=lat, held=held,
                          notes=tuple(notes))


def _num(value: float, decimals: int = 6) -> str:
    text = f"{value + 0.0:.{decimals}f}"
    return "0." + "0" * decimals if text == "-0." + "0" * decimals else text


def _vec(v, scale=CM_PER_M) -> str:
    return " ".join(_num(float(x) * scale) for x in v)


def track_to_bvh(track, *, naming: str = "walkswap") -> str:
    """The BVH text of ``track`` (conventions in the module docstring).

    Parameters
    ----------
    track : PoseTrack
    naming : {"walkswap", "mocap"}
        Joint names, see :func:`skeleton_motion`.

    Returns
    -------
    str
        HIERARCHY and MOTION sections, tab-indented, ``\\n`` line ends.
    """
    return _bvh_text(skeleton_motion(track, naming=naming))


def _bvh_text(m: SkeletonMotion) -> str:
    children = {j: [c for c, p in enumerate(m.parents) if p == j] for j in range(len(m.names))}
    lines = ["HIERARCHY"]

    def emit(j, depth):
        pad = "\t" * depth
        kind = "ROOT" if m.parents[j] < 0 else "JOINT"
        chans = ROOT_CHANNELS if m.parents[j] < 0 else JOINT_CHANNELS
        lines.append(f"{pad}{kind} {m.names[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET {_vec(m.offsets[j])}")
        lines.append(f"{pad}\tCHANNELS {len(chans)} {' '.join(chans)}")
        for c in children[j]:
            emit(c, depth + 1)
        if j in m.end_sites:
            lines.append(f"{pad}\tEnd Site")
            lines.append(f"{pad}\t{{")
            lines.append(f"{pad}\t\tOFFSET {_vec(m.end_sites[j])}")
            lines.append(f"{pad}\t}}")
        lines.append(f"{pad}}}")

    emit(0, 0)
    lines.append("MOTION")
    lines.append(f"Frames: {m.n_frames}")
    lines.append(f"Frame Time: {m.frame_time:.9g}")
    # The order in which emit() visited the joints is the channel order.
    order = []

    def visit(j):
        order.append(j)
        for c in children[j]:
            visit(c)

    visit(0)
    for k in range(m.n_frames):
        values = []
        for j in order:
            if m.parents[j] < 0:
                values.extend(m.root_position[k] * CM_PER_M)
                values.extend((0.0, m.lateral_deg[k, j], m.heading_deg))
            else:
                values.extend((0.0, m.lateral_deg[k, j], 0.0))
        lines.append(" ".join(_num(float(v)) for v in values))
    return "\n".join(lines) + "\n"


def write_bvh(path, track, *, naming: str = "walkswap") -> SkeletonMotion:
    """Write ``track`` as a BVH file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Output file (conventionally ``<shot>.bvh``).
    track : PoseTrack
    naming : {"walkswap", "mocap"}
        Joint names, see :func:`skeleton_motion`.

    Returns
    -------
    SkeletonMotion
        What was written: its ``frames[0]`` is the plate frame of BVH
        frame 0, ``notes`` says which frames were held.
    """
    motion = skeleton_motion(track, naming=naming)
    atomic_write_text(path, _bvh_text(motion))
    return motion


# -- reading -------------------------------------------------------------------

_CHANNELS = frozenset(f"{a}{k}" for a in "XYZ" for k in ("position", "rotation"))


def _axis_matrices(axis: str, degrees) -> np.ndarray:
    """Rotations about ``axis`` by ``degrees`` (F,): (F, 3, 3)."""
    a = np.radians(np.asarray(degrees, float))
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    if axis == "X":
        m = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == "Y":
        m = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    else:
        m = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    return np.moveaxis(np.array(m), (0, 1), (-2, -1))


@dataclass(frozen=True, eq=False)
class BvhData:
    """A parsed BVH file.

    Attributes
    ----------
    names : tuple of str
        Joint names in file order (parents before children).
    parents : tuple of int
        Parent index per joint, -1 for a root.
    offsets : (J, 3) ndarray
        Joint offsets from the parent, file units.
    channels : tuple of tuple of str
        Channel names per joint, in file order.
    end_sites : dict of str to (3,) ndarray
        End-site offset (file units) by the name of the joint it ends.
    motion : (F, C) ndarray
        Channel values per frame, every joint's channels in file order.
    frame_time : float
        Seconds per frame.
    """

    names: tuple
    parents: tuple
    offsets: np.ndarray
    channels: tuple
    end_sites: dict
    motion: np.ndarray
    frame_time: float

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])

    def _columns(self, j: int) -> range:
        start = sum(len(c) for c in self.channels[:j])
        return range(start, start + len(self.channels[j]))

    def channel_values(self, name: str) -> dict:
        """``{channel: (F,) values}`` of joint ``name`` (file units, degrees)."""
        try:
            j = self.names.index(name)
        except ValueError:
            raise KeyError(f"no joint {name!r} in the BVH; joints: {', '.join(self.names)}") \
                from None
        return {c: self.motion[:, col] for c, col in zip(self.channels[j], self._columns(j))}

    def world_positions(self, frame_index: int, *, end_sites: bool = False) -> dict:
        """Forward kinematics of one frame: joint name -> (3,) world position.

        Each joint's local transform is the translation ``OFFSET + (Xposition,
        Yposition, Zposition)`` followed by the rotation channels multiplied
        left to right as listed (``CHANNELS 3 Zrotation Xrotation Yrotation``
        gives ``Rz · Rx · Ry``); a point of the joint's frame maps to its
        parent's as ``p_parent = T + R p``.

        Parameters
        ----------
        frame_index : int
            0-based frame of the MOTION section.
        end_sites : bool
            Also return end sites, keyed ``"<joint>.end"``.

        Returns
        -------
        dict of str to (3,) ndarray
            File units and axes.
        """
        if not (0 <= frame_index < self.n_frames):
            raise IndexError(f"frame_index: {frame_index} is outside 0-{self.n_frames - 1}")
        rot, pos = self._forward(self.motion[frame_index:frame_index + 1])
        out = {name: pos[j][0] for j, name in enumerate(self.names)}
        if end_sites:
            for name, off in self.end_sites.items():
                j = self.names.index(name)
                out[f"{name}.end"] = pos[j][0] + rot[j][0] @ off
        return out

    def trajectories(self) -> dict:
        """Forward kinematics of every frame: joint name -> (F, 3) world positions
        (file units and axes; the conventions of :meth:`world_positions`)."""
        _rot, pos = self._forward(self.motion)
        return dict(zip(self.names, pos))

    def _forward(self, rows):
        """World rotations (F, 3, 3) and positions (F, 3) per joint for motion ``rows``."""
        f = len(rows)
        rot = [None] * len(self.names)
        pos = [None] * len(self.names)
        for j, chans in enumerate(self.channels):
            t = np.tile(np.asarray(self.offsets[j], float), (f, 1))
            r = np.tile(np.eye(3), (f, 1, 1))
            for c, col in zip(chans, self._columns(j)):
                if c.endswith("position"):
                    t[:, "XYZ".index(c[0])] += rows[:, col]
                else:
                    r = r @ _axis_matrices(c[0], rows[:, col])
            p = self.parents[j]
            if p < 0:
                rot[j], pos[j] = r, t
            else:
                rot[j] = rot[p] @ r
                pos[j] = pos[p] + np.einsum("fij,fj->fi", rot[p], t)
        return rot, pos


def _parse_float(tok, what, path):
    try:
        return float(tok)
    except (TypeError, ValueError):
        raise InputError(f"malformed BVH: {what}: expected a number, got {tok!r}",
                         path=path) from None


def read_bvh(source) -> BvhData:
    """Read a BVH file (HIERARCHY and MOTION sections).

    Parameters
    ----------
    source : str or os.PathLike
        BVH text (a string starting with ``HIERARCHY``) or a file path.

    Returns
    -------
    BvhData

    Raises
    ------
    InputError
        Missing or unreadable file, or malformed content (naming the file).
    """
    path = None
    if isinstance(source, str) and source.lstrip().startswith("HIERARCHY"):
        text = source
    else:
        path = os.fspath(source)
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except FileNotFoundError:
            raise InputError("BVH file not found", path=path) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read BVH file: {exc}", path=path) from None

    tokens = text.split()
    pos = 0

    def take(what):
        nonlocal pos
        if pos >= len(tokens):
            raise InputError(f"malformed BVH: unexpected end of file, expected {what}",
                             path=path)
        tok = tokens[pos]
        pos += 1
        return tok

    def expect(word):
        tok = take(repr(word))
        if tok != word:
            raise InputError(f"malformed BVH: expected {word!r}, got {tok!r}", path=path)

    expect("HIERARCHY")
    names, parents, offsets, channels, end_sites = [], [], [], [], {}

    def joint_body(j):
        # after "{": OFFSET, CHANNELS, then children and end sites until "}"
        expect("OFFSET")
        offsets.append([_parse_float(take("offset"), f"{names[j]} OFFSET", path)
                        for _ in range(3)])
        expect("CHANNELS")
        count_tok = take("channel count")
        if not count_tok.isdigit():
            raise InputError(f"malformed BVH: {names[j]} CHANNELS: expected a count, "
                             f"got {count_tok!r}", path=path)
        chans = tuple(take("channel name") for _ in range(int(count_tok)))
        bad = [c for c in chans if c not in _CHANNELS]
        if bad:
            raise InputError(f"malformed BVH: {names[j]}: unknown channel(s) {bad}", path=path)
        channels.append(chans)
        while True:
            tok = take("'}'")
            if tok == "}":
                return
            if tok == "JOINT":
                joint(j)
            elif tok == "End":
                expect("Site")
                expect("{")
                expect("OFFSET")
                end_sites[names[j]] = np.array(
                    [_parse_float(take("offset"), f"{names[j]} End Site", path)
                     for _ in range(3)])
                expect("}")
            else:
                raise InputError(f"malformed BVH: in joint {names[j]}: unexpected {tok!r}",
                                 path=path)

    def joint(parent):
        name = take("joint name")
        if name in names:
            raise InputError(f"malformed BVH: joint name {name!r} appears twice", path=path)
        names.append(name)
        parents.append(parent)
        expect("{")
        joint_body(len(names) - 1)

    while True:
        tok = take("ROOT or MOTION")
        if tok == "ROOT":
            joint(-1)
        elif tok == "MOTION":
            break
        else:
            raise InputError(f"malformed BVH: expected ROOT or MOTION, got {tok!r}", path=path)
    if not names:
        raise InputError("malformed BVH: no ROOT joint", path=path)
    expect("Frames:")
    n_tok = take("frame count")
    if not n_tok.isdigit():
        raise InputError(f"malformed BVH: Frames: expected a count, got {n_tok!r}", path=path)
    n_frames = int(n_tok)
    expect("Frame")
    expect("Time:")
    frame_time = _parse_float(take("frame time"), "Frame Time", path)
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise InputError(f"malformed BVH: Frame Time must be positive, got {frame_time}",
                         path=path)
    n_channels = sum(len(c) for c in channels)
    values = tokens[pos:]
    if len(values) != n_frames * n_channels:
        raise InputError(f"malformed BVH: expected {n_frames} frames of {n_channels} values "
                         f"({n_frames * n_channels}), got {len(values)} values", path=path)
    try:
        motion = np.array(values, dtype=float).reshape(n_frames, n_channels)
    except ValueError:
        raise InputError("malformed BVH: non-numeric value in MOTION", path=path) from None
    return BvhData(names=tuple(names), parents=tuple(parents),
                   offsets=np.array(offsets, dtype=float).reshape(-1, 3),
                   channels=tuple(channels), end_sites=end_sites, motion=motion,
                   frame_time=frame_time)
