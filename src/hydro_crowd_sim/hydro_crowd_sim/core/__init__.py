"""The simulator core: numpy only, no ROS import (MuJoCo-style model/data split).

Its numba kernels are decorated with ``jit.kernel`` (cached per version of the core's
sources, without changing numba's cache folder for the rest of the process).
"""
