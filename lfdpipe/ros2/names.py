"""ROS 2 message type names, time units and the CDR encapsulation header, shared by the
MCAP writer (:mod:`lfdpipe.ros2.writer`) and the readers (:mod:`lfdpipe.ros2.cdr`,
:mod:`lfdpipe.ros2.scan`, :mod:`lfdpipe.ros2.decoded`)."""

from __future__ import annotations

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"
VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"

NS_PER_S = 1_000_000_000
"""Nanoseconds per second: stamps and MCAP log times are integer nanoseconds."""

CDR_LE_HEADER = b"\x00\x01\x00\x00"
"""4-byte encapsulation header of a CDR_LE payload (as rmw writes it); CDR alignment is
relative to the byte after it."""

__all__ = [
    "CDR_LE_HEADER",
    "JOINT_STATE",
    "NS_PER_S",
    "POSE_STAMPED",
    "STRING",
    "TF_MESSAGE",
    "TRANSFORM_STAMPED",
    "VECTOR3_STAMPED",
    "WRENCH_STAMPED",
]
