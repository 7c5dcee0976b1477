"""Test support: synthetic walker shots with ground truth, and their motion sources.

:mod:`walkswap.testing.population` draws a seeded population of walkers that
are not the body model (docs/matching.md, "Accuracy over a population").
"""

from walkswap.testing.conditions import ConditionShot, condition_shot
from walkswap.testing.motion import (
    JOINT_NAMES,
    PARAM_NAMES,
    dominant_period,
    footholds_from_joints,
    forward_kinematics,
    mocap_motion,
    position_from_angles,
    read_bvh,
    stance_from_params,
    walking_curves,
)
from walkswap.testing.population import (
    PopulationShot,
    ShotSpec,
    draw_spec,
    population_shot,
    population_specs,
)
from walkswap.testing.synthetic import (
    DEFAULT_CLOTHING,
    SyntheticShot,
    default_camera,
    default_mocap_path,
    synthetic_walker,
)

__all__ = [
    "SyntheticShot", "synthetic_walker", "default_camera", "default_mocap_path",
    "DEFAULT_CLOTHING", "ConditionShot", "condition_shot",
    "walking_curves", "mocap_motion", "read_bvh", "forward_kinematics",
    "stance_from_params", "footholds_from_joints", "position_from_angles",
    "dominant_period", "PARAM_NAMES", "JOINT_NAMES",
    "PopulationShot", "ShotSpec", "draw_spec", "population_shot", "population_specs",
]
