<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>colpitts_slave</name>
  <version>0.1.0</version>
  <description>Slave Colpitts oscillator node: advances eq. (2) with the control input held over the step.</description>
  <maintainer email="colpitts-sync@users.noreply.invalid">Colpitts sync developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>colpitts_msgs</exec_depend>
  <exec_depend>colpitts_core</exec_depend>
  <exec_depend>colpitts_graph</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
