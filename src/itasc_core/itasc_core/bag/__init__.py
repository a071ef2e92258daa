"""MCAP bag tools in rosbag2's format: ``record``, ``play``, ``bag_info``.

Pure modules (no rclpy): :mod:`.schema` (ros2msg definitions, type hashes),
:mod:`.qos` (QoS profiles as stored and rosbag2's adaptation rules),
:mod:`.metadata` (metadata.yaml v9), :mod:`.storage` (MCAP writer/reader),
:mod:`.scheduler` (playback timing). Thin ROS shells: :mod:`.record`,
:mod:`.play`; :mod:`.info` is a plain CLI.
"""

__version__ = "0.1.0"
