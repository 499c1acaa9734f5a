"""hydro_msgs_py: the hydro-nav topic contract, and what every hydro-nav package shares.

The pure modules (``classes``, ``topics``, ``frames``, ``data``, ``route``) import nothing
from ROS and may be used by the simulator core; so may ``params`` (validated YAML
parameters), ``provenance`` (where a result came from) and ``timing`` (the benchmarks'
timing). ``qos``, ``convert``, ``backend``, ``cdr`` and ``bag`` hold everything that knows ROS
message layouts (rclpy message classes and the rosbags typestore, one code path for both);
``runtime``, ``recorder``, ``replayer`` and ``contract_demo`` are the nodes' side.
"""
