"""Thin rclpy nodes around the aec cores: one ``Node`` subclass per module, plus ``composed``."""
