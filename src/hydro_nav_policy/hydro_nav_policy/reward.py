"""The reward of Eq. 2: re-exported from ``hydro_crowd_sim.core.reward``, where it lives.

The simulator node reports the reward on ``/sim/step`` and may not import this package, so
the one implementation is in the simulator core; this module keeps the old import path.
"""

from hydro_crowd_sim.core.reward import (
    OTHER_COLLISION,
    PEDESTRIAN_COLLISION,
    SUCCESS,
    RewardConfig,
    step_reward,
)

__all__ = ['OTHER_COLLISION', 'PEDESTRIAN_COLLISION', 'SUCCESS', 'RewardConfig', 'step_reward']
