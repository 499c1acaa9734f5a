"""The planner in policy_node expects frames at the simulator's control period by default: a
shorter frame_period made every decision a gap and reset the planner's velocities."""


def test_the_planner_frame_period_defaults_to_the_simulators_control_period():
    from hydro_nav_policy.env import EnvConfig
    from hydro_nav_policy.policy_node import configured_control_period

    assert configured_control_period() == EnvConfig.load().control_period > EnvConfig.load().dt
