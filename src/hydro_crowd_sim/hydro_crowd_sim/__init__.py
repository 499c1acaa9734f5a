"""hydro_crowd_sim: the hydro-nav crowd simulator (``core``, no ROS) and its ROS 2 node."""
