<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>colpitts_recorder</name>
  <version>0.1.0</version>
  <description>Recorder node writing MCAP bags in the rosbag2 layout, and recovery of damaged bags.</description>
  <maintainer email="colpitts-sync@users.noreply.invalid">Colpitts sync developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>colpitts_msgs</exec_depend>
  <exec_depend>colpitts_graph</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>colpitts_core</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
