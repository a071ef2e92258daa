<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>itasc_people_tracker</name>
  <version>0.1.0</version>
  <description>People tracker on a 2D laser scanner: probabilistic background subtraction, variational Bayesian clustering, JPDAF and sample-based JPDAF, discrete person-count estimator.</description>
  <maintainer email="itasc-ros2@users.noreply.github.com">iTASC ROS 2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the node shell: itasc_core.nodes.shell -->
  <exec_depend>itasc_core</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-filterpy-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
