"""The ROS wire layer shared by the simulated head and the learning nodes.

- :mod:`aec_wire.messages`: stamps on the frame grid, hand-written CDR for images and joint
  states, message <-> ndarray conversions (message types only, no rclpy);
- :mod:`aec_wire.qos`: the topics' QoS profiles;
- :mod:`aec_wire.params`: declared parameters -> a frozen config dataclass;
- :mod:`aec_wire.stamp_joiner`: pairing messages of several topics by stamp;
- :mod:`aec_wire.spin`: signals, ``rclpy.init`` and the events executor for a node process;
- :mod:`aec_wire.topics`: the topic and service names;
- :mod:`aec_wire.drops`: the per-node count of rejected messages and its ``~/drop_counts``;
- :mod:`aec_wire.exit_status`: the exit statuses of node processes and of the launcher.

It imports neither the learning cores (``aec_nodes``) nor the simulator (``sim_head``), so both
ament packages can depend on it.
"""
