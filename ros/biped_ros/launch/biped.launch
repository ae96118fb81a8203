<?xml version="1.0"?>
<!--
  The simulation as ROS nodes, as the paper runs it (there Gazebo, here MuJoCo):
    biped_sim              MuJoCo + PID at 1 kHz; /joint_states, /joint_references, /tf (world -> waist), /clock;
                           commands on /biped_sim/command; PID gains live in rqt_reconfigure
    robot_state_publisher  the URDF's links on /tf and /tf_static, from /joint_states
    biped_gait             the cubic-spline gait streamed as JointTrajectory windows (gait:=false to leave it out)
  Run:  ROS_PACKAGE_PATH=$PWD/ros roslaunch biped_ros biped.launch
  All nodes use simulation time (/clock from biped_sim), like Gazebo's use_sim_time.
-->
<launch>
  <arg name="gait" default="true" doc="start the gait publisher"/>
  <arg name="duration" default="10" doc="length of the walk, s"/>
  <arg name="realtime_factor" default="1" doc="simulation speed over the wall clock (0: as fast as possible)"/>
  <arg name="rate" default="100" doc="publish rate of the sim node, Hz of simulation time"/>
  <arg name="bag" default="" doc="if set, biped_sim writes the run as a bag here when it shuts down"/>
  <arg name="biped" default="$(find biped_ros)/scripts/biped" doc="the biped command"/>

  <param name="/use_sim_time" value="true"/>
  <param name="robot_description" command="$(arg biped) ros urdf"/>

  <node name="biped_sim" pkg="biped_ros" type="biped" args="ros sim --rate $(arg rate) --realtime-factor $(arg realtime_factor) --bag '$(arg bag)'"
        output="screen" required="true"/>
  <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher"/>
  <node if="$(arg gait)" name="biped_gait" pkg="biped_ros" type="biped" args="ros gait --duration $(arg duration)"
        output="screen"/>
</launch>
