"""Topic names and their QoS classes (the table of ``docs/DESIGN.md``).

Pure data: ``hydro_msgs_py.qos`` turns the QoS class names into rclpy profiles.
"""

from __future__ import annotations

from dataclasses import dataclass

PEDESTRIANS = '/crowd/pedestrians'
BOXES = '/crowd/boxes'
CAMERA_SEMANTIC = '/camera/semantic'
BEV_SEMANTIC = '/bev/semantic'
ODOM = '/odom'
GOAL_POSE = '/goal_pose'
PLAN = '/plan'  # nav_msgs/Path, latched: the global route (a robot: Nav2's planner)
VEHICLES = '/crowd/vehicles'  # visualization_msgs/MarkerArray of CUBEs, id = track id
CMD_VEL = '/cmd_vel'
PREDICTION = '/hydro/prediction'
SIM_STEP = '/sim/step'
CLOCK = '/clock'

#: QoS classes: 'sensor' = best effort, volatile, keep last 5 (sensor-data profile);
#: 'command' = reliable, volatile, keep last 1; 'latched' = reliable, transient local, depth 1;
#: 'event' = reliable, volatile, keep last 100 (nothing may be dropped); 'clock' as rosgraph.
QOS_CLASSES = ('sensor', 'command', 'latched', 'event', 'clock')


@dataclass(frozen=True)
class TopicSpec:
    """A contract topic: name, ROS type (``pkg/msg/Type``) and QoS class."""

    name: str
    type: str
    qos: str


CONTRACT: tuple[TopicSpec, ...] = (
    TopicSpec(PEDESTRIANS, 'geometry_msgs/msg/PoseArray', 'sensor'),
    TopicSpec(BOXES, 'visualization_msgs/msg/MarkerArray', 'sensor'),
    TopicSpec(VEHICLES, 'visualization_msgs/msg/MarkerArray', 'sensor'),
    TopicSpec(CAMERA_SEMANTIC, 'sensor_msgs/msg/Image', 'sensor'),
    TopicSpec(BEV_SEMANTIC, 'sensor_msgs/msg/Image', 'sensor'),
    TopicSpec(ODOM, 'nav_msgs/msg/Odometry', 'sensor'),
    TopicSpec(GOAL_POSE, 'geometry_msgs/msg/PoseStamped', 'latched'),
    TopicSpec(PLAN, 'nav_msgs/msg/Path', 'latched'),
    TopicSpec(CMD_VEL, 'geometry_msgs/msg/Twist', 'command'),
    TopicSpec(PREDICTION, 'geometry_msgs/msg/TwistStamped', 'sensor'),
    TopicSpec(SIM_STEP, 'std_msgs/msg/Float64MultiArray', 'event'),
    TopicSpec(CLOCK, 'rosgraph_msgs/msg/Clock', 'clock'),
)

BY_NAME: dict[str, TopicSpec] = {t.name: t for t in CONTRACT}


def relative(topic: str) -> str:
    """The contract name without its leading '/', for creating publishers and subscriptions:
    resolved in the node's namespace, so ``-r __ns:=/a`` moves a node's topics under /a
    (in the root namespace they are the contract's names)."""
    return topic.lstrip('/')
