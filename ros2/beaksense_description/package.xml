<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>beaksense_description</name>
  <version>0.1.0</version>
  <description>URDF of the beaksense beak: the lower mandible, the motor joint beak_opening,
    the flexible upper mandible (beak_base) with its two strain-gauge frames and its tip.</description>
  <maintainer email="beaksense@example.org">beaksense developers</maintainer>
  <license>MIT</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <exec_depend>urdf</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
