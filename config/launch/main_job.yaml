description: >
  The main job (scripts/main.sh): the simulator in lockstep on a test scenario
  (--set env=2 path_type=SI density=1.5 seed=N episodes=K), the shipped default policy
  (--set model=PATH.zip; --set control_period=S, the model's, from its sidecar: the
  simulator advances one control period per command) and the bag recorder. Run with --until sim: the stack stops, and the
  bag is closed, when the simulator has run its episodes; scripts/evaluate_bag.py then
  computes SR/AR/TS from ${run_dir}/bag with the same metric code as scripts/evaluate.py.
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
               -p, "episode_seed:=${seed}"]  # a model acting by seeded draws draws the
                                             # evaluated episode's (evaluate.py --sample-seed)
  - name: sim
    cmd: [sim_node]
    ros_args: [-p, "env:=${env}", -p, "path_type:=${path_type}", -p, "density:=${density}",
               -p, "seed:=${seed}", -p, "episodes:=${episodes}", -p, timing:=lockstep,
               -p, cmd_stamped:=true, -p, "control_period:=${control_period}",
               -p, wait_subscribers:=2, -p, wait_step_subscribers:=1,
               -p, pedestrian_range:=15.0]
connected:
  - {topic: /sim/step, publishers: 1, subscribers: 1}
  - {topic: /cmd_vel, publishers: 1, subscribers: 2}
connect_timeout: 120
