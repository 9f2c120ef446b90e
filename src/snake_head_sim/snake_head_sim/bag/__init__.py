"""rosbag2 bags in MCAP storage (SPEC §6): writing, reading, recording and replaying them.

Pure modules (no rclpy): :mod:`.msgdefs` (``ros2msg`` schema text and RIHS01 hashes from the
installed ``.msg`` files), :mod:`.metadata` (``metadata.yaml`` version 9 and QoS mappings),
:mod:`.writer` (a crash-safe split-file bag writer), :mod:`.reader` (bag info and messages,
truncated files included). ROS adapters: :mod:`.recorder` (raw subscriptions into a writer),
:mod:`.replay` (recorded bytes republished at the recorded timing, none overwritten before
the matched readers acknowledged it), :mod:`.commands` (the ``snake-head record / replay /
bag-info`` commands and the ``recorder_node`` executable).
"""
