<?xml version="1.0"?>
<!--
  Makes this folder the package "drake_dmp", so that a parser whose package map holds it
  (drake_dmp.robots.add_package_paths) resolves package://drake_dmp/iiwa14/iiwa14.urdf and
  package://drake_dmp/hoap3/hoap3.urdf. The models use primitive geometry only and never
  refer to Drake's remote model package (downloaded at run time, fails offline).
-->
<package format="2">
  <name>drake_dmp</name>
  <version>0.1.0</version>
  <description>
    Robot models of drake_dmp: a KUKA LBR iiwa 14 with a simple rigid gripper and a
    HOAP-3-like humanoid (planar base, two 4-joint arms), primitive geometry only.
  </description>
  <maintainer email="drake_dmp@example.com">drake_dmp developers</maintainer>
  <license>BSD-3-Clause</license>
  <export>
  </export>
</package>
