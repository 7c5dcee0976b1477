"""The standard body model (docs/design.md §3, docs/body-model.md).

Every length is a fixed fraction of the walker's height ``H`` (Winter's
anthropometric table, after Dempster).  The joint layout and the nine pose
parameters are the contract in ``docs/body-model.md``; the primitive radii
below complete it for the silhouette rasterizer.

Primitives (all in world metres):

- head: sphere of radius ``0.065 H`` around the head centre,
- neck: capsule of radius ``0.030 H`` from the neck joint to the head centre,
- torso: upright elliptic cylinder from hip height (the pelvis) to shoulder
  height, lateral half-width ``0.090 H``, front-back half-depth ``0.060 H``,
- upper arms, forearms, thighs, shanks: capsules (cylinders with
  hemispherical end caps, i.e. every point within the radius of the bone
  segment) of radius ``0.025 H``, ``0.020 H``, ``0.050 H``, ``0.035 H``.

The rounded caps model the joints: a bent knee or elbow stays closed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PARAM_NAMES", "JOINT_NAMES", "PART_NAMES", "PROPORTION_NAMES", "PROPORTION_SPREAD",
           "BodyModel"]

#: The nine pose parameters, in array order (docs/body-model.md).
PARAM_NAMES = ("position", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
               "hip_l", "hip_r", "knee_l", "knee_r")

#: Joint order of :attr:`walkswap.body.kinematics.Pose.joints`.
JOINT_NAMES = ("pelvis", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l",
               "ankle_r", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
               "wrist_l", "wrist_r", "neck", "head")

#: Part groups the rasterizer can draw separately.
PART_NAMES = ("head", "torso", "arm_l", "arm_r", "leg_l", "leg_r")

# Fractions of H.  Segment lengths and joint heights: docs/body-model.md.
_FRACTIONS = {
    "hip_height": 0.530,
    "shoulder_height": 0.818,
    "knee_height": 0.285,
    "ankle_height": 0.039,
    "thigh_length": 0.245,
    "shank_length": 0.246,
    "upper_arm_length": 0.186,
    "forearm_length": 0.146,
    "shoulder_width": 0.259,
    "hip_width": 0.191,
    "hip_joint_offset": 0.050,
    "neck_to_head": 0.117,
    "toe_forward": 0.110,
    # primitive radii (anthropometric estimates, see the module docstring)
    "head_radius": 0.065,
    "neck_radius": 0.030,
    "torso_half_width": 0.090,
    "torso_half_depth": 0.060,
    "upper_arm_radius": 0.025,
    "forearm_radius": 0.020,
    "thigh_radius": 0.050,
    "shank_radius": 0.035,
    # the flat foot: a capsule from behind the ankle to the toe, its underside
    # on the floor when the foot is planted (its axis ankle_height −
    # foot_radius below the ankle: BodyModel.foot_drop)
    "foot_radius": 0.020,
    "heel_back": 0.030,
    "toe_reach": 0.100,
    # the hand: the forearm capsule continues this far past the wrist
    "hand_reach": 0.060,
}

#: Keys of _FRACTIONS that are girths: scaled by ``BodyModel.girth``.
_GIRTHS = frozenset({"torso_half_width", "torso_half_depth",
                     "upper_arm_radius", "forearm_radius", "thigh_radius", "shank_radius",
                     "foot_radius"})


#: The walker's own proportions (docs/body-model.md, "Proportions"): factors
#: on the standard model, 1 = Winter's fractions.
#:
#: - ``leg``: thigh + shank (the hip height above the ankle),
#: - ``thigh_share``: the thigh's share of the leg,
#: - ``torso``: hip-joint line to shoulder line (the neck takes up the rest, so
#:   the head top stays at ``H``),
#: - ``shoulder_width``: between the shoulder joints,
#: - ``hip_width``: the hip joints' lateral offset and the outer hip width,
#: - ``arm``: upper arm + forearm,
#: - ``upper_arm_share``: the upper arm's share of the arm.
PROPORTION_NAMES = ("leg", "thigh_share", "torso", "shoulder_width", "hip_width", "arm",
                    "upper_arm_share")

#: Largest relative change of any segment length against Winter's fraction
#: (thigh, shank, torso, neck to head, shoulder width, hip offsets, upper
#: arm, forearm): the spread of adult segment/stature ratios in the
#: anthropometric surveys (about ±2.5 standard deviations).
PROPORTION_SPREAD = 0.12

#: Largest trunk lean (degrees) of :attr:`BodyModel.lean_deg`.
MAX_LEAN_DEG = 15.0


def _fractions(proportions: dict) -> dict:
    """The fractions of H of a body with these proportion factors."""
    f = dict(_FRACTIONS)
    p = {k: 1.0 for k in PROPORTION_NAMES}
    p.update(proportions)
    leg0 = _FRACTIONS["thigh_length"] + _FRACTIONS["shank_length"]
    share = _FRACTIONS["thigh_length"] / leg0 * p["thigh_share"]
    leg = leg0 * p["leg"]
    f["thigh_length"] = leg * share
    f["shank_length"] = leg * (1.0 - share)
    f["hip_height"] = _FRACTIONS["ankle_height"] + leg
    f["knee_height"] = _FRACTIONS["ankle_height"] + f["shank_length"]
    torso = (_FRACTIONS["shoulder_height"] - _FRACTIONS["hip_height"]) * p["torso"]
    f["shoulder_height"] = f["hip_height"] + torso
    f["neck_to_head"] = 1.0 - _FRACTIONS["head_radius"] - f["shoulder_height"]
    f["shoulder_width"] = _FRACTIONS["shoulder_width"] * p["shoulder_width"]
    f["hip_joint_offset"] = _FRACTIONS["hip_joint_offset"] * p["hip_width"]
    f["hip_width"] = _FRACTIONS["hip_width"] * p["hip_width"]
    arm0 = _FRACTIONS["upper_arm_length"] + _FRACTIONS["forearm_length"]
    ua = _FRACTIONS["upper_arm_length"] / arm0 * p["upper_arm_share"]
    f["upper_arm_length"] = arm0 * p["arm"] * ua
    f["forearm_length"] = arm0 * p["arm"] * (1.0 - ua)
    return f


#: Segments whose length :data:`PROPORTION_SPREAD` bounds.
_BOUNDED = ("thigh_length", "shank_length", "neck_to_head", "shoulder_width",
            "hip_joint_offset", "upper_arm_length", "forearm_length")


def proportions_problem(proportions: dict) -> str | None:
    """Why these proportion factors are not a plausible body (``None`` where they are)."""
    unknown = set(proportions) - set(PROPORTION_NAMES)
    if unknown:
        return f"unknown proportions {sorted(unknown)}; expected some of {PROPORTION_NAMES}"
    for k, v in proportions.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            return f"proportion {k!r}: expected a positive number, got {v!r}"
    f = _fractions(proportions)
    lo, hi = 1.0 - PROPORTION_SPREAD - 1e-9, 1.0 + PROPORTION_SPREAD + 1e-9
    torso = (f["shoulder_height"] - f["hip_height"]) / (
        _FRACTIONS["shoulder_height"] - _FRACTIONS["hip_height"])
    for k, r in [(k, f[k] / _FRACTIONS[k]) for k in _BOUNDED] + [("torso_length", torso)]:
        if not lo <= r <= hi:
            return (f"{k} would be {r:.3f} x Winter's fraction (allowed "
                    f"{1 - PROPORTION_SPREAD:g} to {1 + PROPORTION_SPREAD:g})")
    return None


def _fraction_property(key: str, doc: str):
    frac = _FRACTIONS[key]

    if key in _GIRTHS:
        def getter(self) -> float:
            return self._frac[key] * self.height_m * self.girth

        getter.__doc__ = f"{doc} (m): {frac:g} H × girth."
    else:
        def getter(self) -> float:
            return self._frac[key] * self.height_m

        getter.__doc__ = f"{doc} (m): {frac:g} H (standard proportions)."
    return property(getter)


@dataclass(frozen=True)
class BodyModel:
    """The standard body of a walker of height ``height_m``.

    Parameters
    ----------
    height_m : float
        Standing height ``H`` in metres (0.3 to 3).
    girth : float
        Scale of the limb and torso radii against the standard
        anthropometric ones: clothing and build make silhouettes wider or
        narrower than the tables (0.5 to 2; default 1).  Lengths and the
        head do not change (a wider head would lift the head top).
    proportions : mapping of str to float, optional
        The walker's own proportions as factors on the standard ones
        (:data:`PROPORTION_NAMES`; missing ones are 1): every segment stays
        within ``1 ± PROPORTION_SPREAD`` of Winter's fraction and the head
        top at ``H``.  Stored as a sorted tuple of ``(name, factor)`` pairs
        of the factors other than 1.
    lean_deg : float
        The trunk's constant lean, forward positive (-15 to 15 degrees; 0:
        upright): the shoulder line sits ``torso_shear`` ahead of the
        pelvis, the torso is the sheared cylinder between them.

    Notes
    -----
    All dimensions are properties in metres.  ``segment_lengths()`` gives
    the ones the tracks file records.
    """

    height_m: float
    girth: float = 1.0
    proportions: tuple = ()
    lean_deg: float = 0.0

    def __post_init__(self):
        try:
            h = float(self.height_m)
        except (TypeError, ValueError):
            raise ValueError(f"height_m: expected a number, got {self.height_m!r}") from None
        if not (math.isfinite(h) and 0.3 <= h <= 3.0):
            raise ValueError(f"height_m: {self.height_m!r} m is not a plausible height "
                             "(expected 0.3 to 3)")
        object.__setattr__(self, "height_m", h)
        try:
            g = float(self.girth)
        except (TypeError, ValueError):
            raise ValueError(f"girth: expected a number, got {self.girth!r}") from None
        if not (math.isfinite(g) and 0.5 <= g <= 2.0):
            raise ValueError(f"girth: {self.girth!r} is not plausible (expected 0.5 to 2)")
        object.__setattr__(self, "girth", g)
        props = dict(self.proportions or {})
        why = proportions_problem(props)
        if why is not None:
            raise ValueError(f"proportions: {why}")
        props = tuple(sorted((k, float(v)) for k, v in props.items() if abs(v - 1.0) > 1e-12))
        object.__setattr__(self, "proportions", props)
        object.__setattr__(self, "_frac", _fractions(dict(props)))
        try:
            lean = float(self.lean_deg)
        except (TypeError, ValueError):
            raise ValueError(f"lean_deg: expected a number, got {self.lean_deg!r}") from None
        if not (math.isfinite(lean) and abs(lean) <= MAX_LEAN_DEG):
            raise ValueError(f"lean_deg: {self.lean_deg!r} is not plausible (expected "
                             f"-{MAX_LEAN_DEG:g} to {MAX_LEAN_DEG:g} degrees)")
        object.__setattr__(self, "lean_deg", lean)

    def proportion(self, name: str) -> float:
        """Factor ``name`` of :data:`PROPORTION_NAMES` (1 where standard)."""
        if name not in PROPORTION_NAMES:
            raise ValueError(f"proportion: unknown {name!r}; expected one of {PROPORTION_NAMES}")
        return dict(self.proportions).get(name, 1.0)

    def with_proportions(self, proportions) -> "BodyModel":
        """The same walker with other proportion factors."""
        return BodyModel(self.height_m, girth=self.girth, proportions=tuple(
            dict(proportions).items()), lean_deg=self.lean_deg)

    def with_lean(self, lean_deg: float) -> "BodyModel":
        """The same walker with another trunk lean (degrees, forward positive)."""
        return BodyModel(self.height_m, girth=self.girth, proportions=self.proportions,
                         lean_deg=lean_deg)

    @property
    def torso_shear(self) -> float:
        """How far the shoulder line sits ahead of the pelvis (m): torso length × tan(lean)."""
        return self.torso_length * math.tan(math.radians(self.lean_deg))

    hip_height = _fraction_property("hip_height", "Hip (pelvis) height when standing")
    shoulder_height = _fraction_property("shoulder_height", "Shoulder height when standing")
    knee_height = _fraction_property("knee_height", "Knee height when standing")
    ankle_height = _fraction_property("ankle_height", "Ankle height of a planted foot")
    thigh_length = _fraction_property("thigh_length", "Thigh, hip to knee")
    shank_length = _fraction_property("shank_length", "Shank, knee to ankle")
    upper_arm_length = _fraction_property("upper_arm_length", "Upper arm, shoulder to elbow")
    forearm_length = _fraction_property("forearm_length", "Forearm, elbow to wrist")
    shoulder_width = _fraction_property("shoulder_width",
                                        "Distance between the shoulder joints")
    hip_width = _fraction_property("hip_width", "Outer hip width (anthropometric)")
    hip_joint_offset = _fraction_property("hip_joint_offset",
                                          "Lateral offset of each hip joint from the pelvis")
    neck_to_head = _fraction_property("neck_to_head", "Neck joint to head centre")
    toe_forward = _fraction_property("toe_forward", "Ankle to toe, forward (avatar only)")
    head_radius = _fraction_property("head_radius", "Head sphere radius")
    neck_radius = _fraction_property("neck_radius", "Neck capsule radius")
    torso_half_width = _fraction_property("torso_half_width",
                                          "Torso elliptic cylinder lateral semi-axis")
    torso_half_depth = _fraction_property("torso_half_depth",
                                          "Torso elliptic cylinder front-back semi-axis")
    upper_arm_radius = _fraction_property("upper_arm_radius", "Upper-arm capsule radius")
    forearm_radius = _fraction_property("forearm_radius", "Forearm capsule radius")
    thigh_radius = _fraction_property("thigh_radius", "Thigh capsule radius")
    shank_radius = _fraction_property("shank_radius", "Shank capsule radius")
    foot_radius = _fraction_property("foot_radius", "Foot capsule radius")

    @property
    def foot_drop(self) -> float:
        """Ankle to the foot capsule's axis, downwards (m): ``ankle_height −
        foot_radius``, so that a planted foot's sole is on the floor whatever
        the girth (0.019 H at girth 1; a girth that widened the foot
        capsule about a fixed axis pushed its underside below the floor).
        """
        return self.ankle_height - self.foot_radius

    heel_back = _fraction_property("heel_back", "Ankle to the heel end of the foot axis")
    toe_reach = _fraction_property("toe_reach", "Ankle to the toe end of the foot axis")
    hand_reach = _fraction_property("hand_reach", "Wrist to the hand's centre, along the forearm")

    #: Radius at the proximal and the distal end of the leg capsules, as
    #: factors of ``thigh_radius`` / ``shank_radius``: thighs and shanks taper
    #: (thigh circumference at the groin about 1.5 times that above the knee;
    #: the shank from the calf to the ankle).  Measured on the synthetic
    #: walker and the motion-capture shot (docs/matching.md): untapered leg
    #: capsules are too thick at the knee and bias the knee about 3° straight.
    thigh_taper = (1.2, 0.8)
    shank_taper = (1.1, 0.8)

    def taper(self, radius_key: str) -> tuple[float, float]:
        """End factors ``(proximal, distal)`` of the capsule whose radius is
        ``radius_key`` (``"thigh_radius"`` ...); ``(1, 1)`` for untapered ones."""
        return tuple(getattr(self, radius_key.removesuffix("_radius") + "_taper", (1.0, 1.0)))

    @property
    def torso_length(self) -> float:
        """Pelvis to shoulder height (m): (0.818 − 0.530) H."""
        return self.shoulder_height - self.hip_height

    @property
    def leg_length(self) -> float:
        """Thigh plus shank (m), the reach of the fully extended leg."""
        return self.thigh_length + self.shank_length

    def segment_lengths(self) -> dict:
        """Segment lengths and radii in metres, for the tracks file.

        Returns
        -------
        dict
            ``{name: metres}``; keys are stable (they go into files).
        """
        keys = ("thigh_length", "shank_length", "upper_arm_length", "forearm_length",
                "torso_length", "shoulder_width", "hip_joint_offset", "neck_to_head",
                "ankle_height", "hip_height", "shoulder_height", "head_radius",
                "neck_radius", "torso_half_width", "torso_half_depth",
                "upper_arm_radius", "forearm_radius", "thigh_radius", "shank_radius")
        return {k: float(getattr(self, k)) for k in keys}

    def proportions_dict(self) -> dict:
        """Every factor of :data:`PROPORTION_NAMES` (1 where standard)."""
        return {k: self.proportion(k) for k in PROPORTION_NAMES}

    def to_dict(self) -> dict:
        """``{"height_m": H, "girth": g, "proportions": {...}, "lean_deg":
        lean, "segments": segment_lengths()}`` (metres)."""
        return {"height_m": self.height_m, "girth": self.girth,
                "proportions": self.proportions_dict(), "lean_deg": self.lean_deg,
                "segments": self.segment_lengths()}

    @classmethod
    def from_tracks_body(cls, body: dict | None, height_m: float) -> "BodyModel":
        """The fitted body of a tracks file's ``body`` section: girth from the
        thigh radius, ``proportions`` and ``lean_deg`` (version 3; standard
        and upright where absent)."""
        body = body or {}
        girth = 1.0
        radii = body.get("radii") or {}
        if "thigh_radius" in radii:
            girth = radii["thigh_radius"] / (_FRACTIONS["thigh_radius"] * float(height_m))
        return cls(height_m, girth=min(max(float(girth), 0.5), 2.0),
                   proportions=tuple((body.get("proportions") or {}).items()),
                   lean_deg=float(body.get("lean_deg") or 0.0))

    @classmethod
    def from_dict(cls, d: dict) -> "BodyModel":
        """Inverse of :meth:`to_dict`; ``height_m``, ``girth`` and
        ``proportions`` are read (the segments follow from them)."""
        if not isinstance(d, dict) or "height_m" not in d:
            raise ValueError("body: expected a mapping with 'height_m'")
        return cls(height_m=d["height_m"], girth=d.get("girth", 1.0),
                   proportions=tuple((d.get("proportions") or {}).items()),
                   lean_deg=d.get("lean_deg", 0.0))
