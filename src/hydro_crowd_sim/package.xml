<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hydro_crowd_sim</name>
  <version>0.1.0</version>
  <description>The hydro-nav crowd simulator: deformable pedestrians, a humanoid agent, road scenarios and semantic sensors (core without ROS), and its ROS 2 node.</description>
  <maintainer email="hydro-nav@users.noreply.github.com">hydro-nav developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hydro_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
