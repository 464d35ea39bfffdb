"""Thin rclpy nodes around the aec cores: one ``Node`` subclass per node module, their shared
helpers (``common``, ``scene_client``), and ``composed``."""
