"""The reward (Eq. 2 or the default profile), re-exported from ``hydro_crowd_sim.core.reward``.

The simulator node reports the reward on ``/sim/step`` and may not import this package, so
the one implementation is in the simulator core; this module keeps the old import path.
"""

from hydro_crowd_sim.core.reward import (
    OTHER_COLLISION,
    PEDESTRIAN_COLLISION,
    PROFILES,
    SUCCESS,
    EpisodeBounds,
    RewardConfig,
    step_reward,
    terminal_rewards,
)

__all__ = ['OTHER_COLLISION', 'PEDESTRIAN_COLLISION', 'PROFILES', 'SUCCESS', 'EpisodeBounds',
           'RewardConfig', 'step_reward', 'terminal_rewards']
