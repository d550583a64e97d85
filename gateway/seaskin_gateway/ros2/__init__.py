"""ROS 2 over Zenoh, the pure parts: names, keys, attachment, liveliness tokens
(:mod:`.rmw_zenoh`) and CDR payloads through rosbags (:mod:`.cdr`). The sink that puts
them on Zenoh is :mod:`seaskin_gateway.sinks.ros2_sink`; docs/ros2.md describes it all."""
