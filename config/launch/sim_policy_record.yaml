description: >
  Simulator (lockstep, exactly reproducible) + policy + bag recorder: runs ${episodes}
  episode(s) from --set seed=N with --set model=PATH.zip (and --set control_period=S, the
  model's: the simulator advances one control period per command), records every contract topic and
  the stamped commands to ${run_dir}/bag. Run with --until sim: the stack stops (and the bag
  is closed) when the simulator has finished its episodes; then
  scripts/evaluate_bag.py ${run_dir}/bag prints SR/AR/TS.
nodes:
  - name: recorder
    cmd: [python, "${repo}/scripts/record_bag.py", "${run_dir}/bag", --topics,
          /crowd/pedestrians, /crowd/boxes, /camera/semantic, /bev/semantic, /odom,
          /crowd/vehicles, /goal_pose, /plan, /hydro/prediction, /sim/step, /clock,
          "/cmd_vel:geometry_msgs/msg/TwistStamped"]
  - name: policy
    cmd: [policy_node]
    ros_args: [-p, "model:=${model}", -p, mode:=event, -p, cmd_stamped:=true,
               -p, reliable_inputs:=true, -p, vehicles_required:=true,
               -p, wait_cmd_subscribers:=2,  # the simulator and the recorder
               -p, "episode_seed:=${seed}"]  # seeded draws: the evaluated episode's
  - name: sim
    cmd: [sim_node]
    # pedestrian_range: only the pedestrians within 15 m go on the topics (and into the
    # bag's clearance metrics: the nearest pedestrian is what they measure)
    ros_args: [-p, timing:=lockstep, -p, cmd_stamped:=true, -p, "seed:=${seed}",
               -p, "episodes:=${episodes}", -p, wait_subscribers:=2,
               -p, wait_step_subscribers:=1, -p, pedestrian_range:=15.0,
               -p, "control_period:=${control_period}"]
connected:
  - {topic: /sim/step, publishers: 1, subscribers: 1}
  - {topic: /cmd_vel, publishers: 1, subscribers: 2}
connect_timeout: 60
