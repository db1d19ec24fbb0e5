"""Procedural articulated objects (drawer, doors, microwave, ice machine, vise, playboards) as
SDFormat text, their kinematic models, and the named object library."""

from tacman_drake.objects.articulated import make_object_sdf, write_default_sdfs
from tacman_drake.objects.params import (
    FRONT_KINDS,
    OBJECT_KINDS,
    BasePushParams,
    HandleParams,
    ObjectParams,
    hinge_line,
    joint_name,
    joint_type,
    moving_link_name,
    progress_unit,
    success_threshold,
)
from tacman_drake.objects.kinematics import ObjectKinematics
from tacman_drake.objects.curves import BezierCurve
from tacman_drake.objects.playboard import PlayboardParams
from tacman_drake.objects.playboard_model import Playboard

__all__ = [
    "FRONT_KINDS",
    "OBJECT_KINDS",
    "BasePushParams",
    "HandleParams",
    "ObjectKinematics",
    "ObjectParams",
    "BezierCurve",
    "Playboard",
    "PlayboardParams",
    "hinge_line",
    "joint_name",
    "joint_type",
    "make_object_sdf",
    "moving_link_name",
    "progress_unit",
    "success_threshold",
    "write_default_sdfs",
]
