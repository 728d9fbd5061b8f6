<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flexarm_controller</name>
  <version>0.1.0</version>
  <description>Sliding-mode tip controller, reference trajectory and suspend control.</description>
  <maintainer email="flexarm@example.com">flexarm developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>flexarm_msgs</exec_depend>
  <exec_depend>flexarm_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- quadprog (PyPI, ros2_ws/constraints.txt; no rosdep key): the QP of the budgeted stop, core/stop.py -->
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
