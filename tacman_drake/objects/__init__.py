"""Procedural articulated objects (drawer, hinged doors) as SDFormat text."""

from tacman_drake.objects.articulated import (
    OBJECT_KINDS,
    HandleParams,
    ObjectParams,
    joint_name,
    joint_type,
    make_object_sdf,
    moving_link_name,
    success_threshold,
    write_default_sdfs,
)
from tacman_drake.objects.kinematics import ObjectKinematics

__all__ = [
    "OBJECT_KINDS",
    "HandleParams",
    "ObjectKinematics",
    "ObjectParams",
    "joint_name",
    "joint_type",
    "make_object_sdf",
    "moving_link_name",
    "success_threshold",
    "write_default_sdfs",
]
