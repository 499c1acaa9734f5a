description: >
  Simulator + policy in real time (scripts/launch_stack.py). The simulator steps one control
  period (--set control_period=S, the model's) every control_period / real_time_factor on its
  own clock with the policy's latest /cmd_vel (zero when stale);
  the policy answers every observation. Give the model with --set model=PATH.zip and the
  scenario with --set seed=N; other parameters after --ros-args (e.g. -p env:=2
  -p path_type:=RAB -p density:=1.5), which reach every node.
nodes:
  - name: sim
    cmd: [sim_node]
    # pedestrian_range: only the pedestrians a 15 m tracker reports (a road world has
    # hundreds; converting them all to messages costs ~0.2 s a step on 2 cores)
    ros_args: [-p, timing:=realtime, -p, "seed:=${seed}", -p, real_time_factor:=1.0,
               -p, "control_period:=${control_period}",
               -p, pedestrian_range:=15.0]
  - name: policy
    cmd: [policy_node]
    ros_args: [-p, "model:=${model}", -p, mode:=event, -p, "episode_seed:=${seed}"]
connected:
  - {topic: /cmd_vel, publishers: 1, subscribers: 1}
  - {topic: /odom, publishers: 1, subscribers: 1}
connect_timeout: 60
