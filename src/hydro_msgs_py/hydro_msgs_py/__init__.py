"""hydro_msgs_py: the hydro-nav topic contract.

The pure modules (``classes``, ``topics``, ``frames``, ``state``) import nothing from ROS and
may be used by the simulator core. ``qos``, ``convert`` and ``bag`` hold everything that knows
ROS message layouts (rclpy message classes and the rosbags typestore respectively).
"""
