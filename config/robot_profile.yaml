description: >
  Deployment profile: only the policy node, pointed at a robot's topics
  (scripts/launch_stack.py config/robot_profile.yaml --set model=PATH.zip).
  The robot must publish, in its odometry frame (REP-105: odom -> base_link):
    odometry         nav_msgs/Odometry, twist in base_link           -> /odom
    tracked people   geometry_msgs/PoseArray (body orientation)       -> /crowd/pedestrians
                     visualization_msgs/MarkerArray, one CUBE each,
                     id = track id, scale = body box (depth, width, height) -> /crowd/boxes
    tracked vehicles visualization_msgs/MarkerArray, one CUBE each (optional,
                     vehicles_required:=true to wait for it), id = track id,
                     scale = (length, width, height)                 -> /crowd/vehicles
    segmentation     sensor_msgs/Image mono8 class ids (hydro_msgs_py.classes), the size
                     the model's encoders expect: first person      -> /camera/semantic
                     and robot-centred bird's-eye view               -> /bev/semantic
    goal             geometry_msgs/PoseStamped, latched              -> /goal_pose
    global plan      nav_msgs/Path in odom, latched: Nav2's planner server
                     (planner_server's /plan, e.g. NavFn or Smac)    -> /plan
  Without /plan (or with one that is empty, NaN or in another frame) the policy takes its
  sub-goal on the straight segment to /goal_pose and logs that once.
  The five sensor streams of one instant must carry the same header stamp (a tracker and a
  segmentation network stamping with the camera frame's time do). Edit the remaps (-r) below
  to the robot's names; limits (m/s, rad/s) clip every command; input_timeout (s) is the
  watchdog: any sensor stream older than that stops the robot. The robot body box is used
  for the published hydrodynamic prediction and the vehicle action mask only. The policy's output is a body-frame
  velocity on /cmd_vel (Twist; cmd_stamped:=true for TwistStamped).
nodes:
  - name: policy
    cmd: [policy_node]
    ros_args: [-p, "model:=${model}",
               -p, mode:=timer, -p, control_rate:=10.0, -p, input_timeout:=0.3,
               -p, max_forward_speed:=0.8, -p, max_backward_speed:=0.2,
               -p, max_lateral_speed:=0.3, -p, max_yaw_rate:=1.0,
               -p, "agent_box:=[0.5, 0.5, 1.2]",
               -r, /odom:=/robot/odom,
               -r, /crowd/pedestrians:=/tracker/people/poses,
               -r, /crowd/boxes:=/tracker/people/boxes,
               -r, /crowd/vehicles:=/tracker/vehicles/boxes,
               -r, /camera/semantic:=/front_camera/semantic,
               -r, /bev/semantic:=/mapping/semantic_bev,
               -r, /goal_pose:=/navigation/goal,
               -r, /plan:=/plan,
               -r, /cmd_vel:=/robot/cmd_vel]
connected:
  - {topic: /robot/odom, publishers: 1, subscribers: 1}
connect_timeout: 600
