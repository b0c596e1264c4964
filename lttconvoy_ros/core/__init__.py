"""ROS-free core: parameters, QP controller, estimator, NID, metrics, simulator.

Imports numpy, scipy and osqp only; never rclpy.
"""
