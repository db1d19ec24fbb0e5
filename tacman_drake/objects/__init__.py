"""Procedural articulated objects (drawer, doors, microwave, ice machine, vise, playboards) as
SDFormat text, their kinematic models, and the named object library."""

from tacman_drake.objects.articulated import (
    FRONT_KINDS,
    OBJECT_KINDS,
    HandleParams,
    ObjectParams,
    hinge_line,
    joint_name,
    joint_type,
    make_object_sdf,
    moving_link_name,
    progress_unit,
    success_threshold,
    write_default_sdfs,
)
from tacman_drake.objects.kinematics import ObjectKinematics
from tacman_drake.objects.playboard import BezierCurve, Playboard, PlayboardParams

__all__ = [
    "FRONT_KINDS",
    "OBJECT_KINDS",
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
