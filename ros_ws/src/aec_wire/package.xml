<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aec_wire</name>
  <version>0.1.0</version>
  <description>
    The ROS wire layer shared by the simulated head (sim_head) and the learning nodes (aec_nodes):
    frame stamps, hand-written CDR for images and joint states, message/ndarray conversions, QoS
    profiles, declared parameters, stamp pairing and the spin helpers. Depends on neither.
  </description>
  <maintainer email="aec-head@example.org">aec-head maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
