<?xml version="1.0"?>
<!-- A ROS 1 package only so that roslaunch can find the launch file and the `biped` wrapper: no catkin build. -->
<package format="2">
  <name>biped_ros</name>
  <version>0.1.0</version>
  <description>Launch files for the biped toolkit: MuJoCo simulation node, spline gait publisher, robot_state_publisher.</description>
  <maintainer email="maintainers@example.com">biped maintainers</maintainer>
  <license>MIT</license>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>dynamic_reconfigure</exec_depend>
</package>
