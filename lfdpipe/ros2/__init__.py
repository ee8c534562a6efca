"""ROS 2 recordings as MCAP files, in one place.

- :mod:`~lfdpipe.ros2.names`: message type names, ``NS_PER_S``, the CDR_LE header.
- :mod:`~lfdpipe.ros2.writer`: scalar writers (CDR and JSON) of recordings.
- :mod:`~lfdpipe.ros2.scan`: one sequential pass collecting raw payloads per topic
  (tolerates truncated files), and the bulk decoding of one topic.
- :mod:`~lfdpipe.ros2.cdr`: vectorised decoding of fixed-layout messages into numpy batches.
- :mod:`~lfdpipe.ros2.decoded`: the generic (mcap_ros2) decoded-message reader of a few topics.
"""
