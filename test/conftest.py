"""Shared test helpers. Logic tests never import rclpy."""
