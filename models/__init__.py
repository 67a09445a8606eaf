"""Robot model files of drake_dmp, installed as the package data ``drake_dmp.models``.

``package.xml`` makes this folder the ROS/Drake package ``drake_dmp``:

* ``iiwa14/iiwa14.urdf``: KUKA LBR iiwa 14 with a rigid two-finger gripper and ``grasp_frame``.
* ``hoap3/hoap3.urdf``: HOAP-3-like humanoid with a planar (x, y, yaw) base and two arms
  that follow the modified DH table of the HOAP-3 manual.

Use :mod:`drake_dmp.robots` to locate and load them; it also holds the frame names and the
numpy forward kinematics of the HOAP-3 arm. Only primitive geometry is used, and no file
refers to Drake's remote model package (which Drake downloads at run time and which fails
offline).
"""
