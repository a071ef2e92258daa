<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>itasc_contour_vision</name>
  <version>0.1.0</version>
  <description>Vision contour estimator: cue integration, flood fill with an automatic threshold, natural cubic spline, knot tracking with an ISEF edge detector; tangent and curvature at the contact point.</description>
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
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- the evaluation harness renders camera 2 in the sim's cell -->
  <test_depend>itasc_sim_bridge</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
