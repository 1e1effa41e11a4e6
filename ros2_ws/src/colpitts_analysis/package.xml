<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>colpitts_analysis</name>
  <version>0.1.0</version>
  <description>Analysis of recorded runs (MCAP bags in the rosbag2 layout): info, report, figures, play, export, recover.</description>
  <maintainer email="colpitts-sync@users.noreply.invalid">Colpitts sync developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>colpitts_core</exec_depend>
  <exec_depend>colpitts_graph</exec_depend>
  <exec_depend>colpitts_msgs</exec_depend>
  <exec_depend>colpitts_recorder</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
