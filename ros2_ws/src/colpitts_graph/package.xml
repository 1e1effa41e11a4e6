<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>colpitts_graph</name>
  <version>0.1.0</version>
  <description>ROS-side shared pieces of the graph: names, QoS profiles, spin loop, node container, node support, heartbeats, publish logs, signals, parameter services and their client API.</description>
  <maintainer email="colpitts-sync@users.noreply.invalid">Colpitts sync developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>colpitts_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>colpitts_core</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
