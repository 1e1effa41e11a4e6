<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>colpitts_core</name>
  <version>0.1.0</version>
  <description>ROS-free numerical core: Colpitts model, backstepping law, sampled-data simulator, TSS cost, batch evaluator, optimisers.</description>
  <maintainer email="colpitts-sync@users.noreply.invalid">Colpitts sync developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
