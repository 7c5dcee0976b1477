"""The standard body model, its kinematics, silhouette rasterizer and gait.

See docs/body-model.md for the contract (skeleton, nine parameters, pelvis
height rule).
"""

from walkswap.body.model import JOINT_NAMES, PARAM_NAMES, PART_NAMES, BodyModel
from walkswap.body.kinematics import (LegIK, Pose, forward_kinematics, from_sagittal,
                                      joint_index, leg_ik, pelvis_height, to_sagittal)
from walkswap.body.raster import PART_PRIMITIVES, PRIMITIVE_NAMES, SilhouetteRasterizer
from walkswap.body.gait import (Foothold, GaitPeriod, LegSolution, PeriodicFit, StepPlan,
                                arm_swing, elbow_function, estimate_gait_period,
                                fit_periodic, limb_phase, min_jerk, swing_foot_trajectory)

__all__ = ["PARAM_NAMES", "JOINT_NAMES", "PART_NAMES", "BodyModel", "Pose", "LegIK",
           "forward_kinematics", "joint_index", "leg_ik", "pelvis_height", "to_sagittal",
           "from_sagittal", "SilhouetteRasterizer", "PRIMITIVE_NAMES", "PART_PRIMITIVES",
           "GaitPeriod", "estimate_gait_period", "limb_phase", "arm_swing",
           "elbow_function", "PeriodicFit", "fit_periodic", "min_jerk",
           "swing_foot_trajectory", "Foothold", "StepPlan", "LegSolution"]
