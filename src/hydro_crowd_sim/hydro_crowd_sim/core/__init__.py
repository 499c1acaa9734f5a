"""The simulator core: numpy only, no ROS import (MuJoCo-style model/data split)."""
