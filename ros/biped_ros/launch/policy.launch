<?xml version="1.0"?>
<!--
  The learned walking controller over ROS: the simulation and the policy as two nodes.
    biped_sim              MuJoCo + PID at 1 kHz; /joint_states, /imu, /foot_contacts, /joint_references, /tf, /clock;
                           commands on /biped_sim/command
    robot_state_publisher  the URDF's links on /tf and /tf_static, from /joint_states
    biped_policy           a walking-task policy (models/walk.zip by default): reads the sensors, sends a
                           JointTrajectory every 20 ms of simulation time; the standing pose on stale input
    record                 with bag:=PATH, rosbag record of what they exchange (stops when the walk ends)
  Run:  ROS_PACKAGE_PATH=$PWD/ros roslaunch biped_ros policy.launch [model:=...] [speed:=0.3] [bag:=/tmp/walk.bag]
-->
<launch>
  <arg name="biped" default="$(find biped_ros)/scripts/biped" doc="the biped command"/>
  <arg name="model" default="$(find biped_ros)/../../models/walk.zip" doc="policy: model zip or exported .onnx"/>
  <arg name="speed" default="0.2308" doc="commanded speed, m/s"/>
  <arg name="duration" default="10" doc="length of the walk, s of simulation time"/>
  <arg name="realtime_factor" default="1" doc="simulation speed over the wall clock"/>
  <arg name="bag" default="" doc="if set, rosbag record writes the sensors, commands and /tf here (ROS 1 .bag)"/>

  <param name="/use_sim_time" value="true"/>
  <param name="robot_description" command="$(arg biped) ros urdf"/>

  <node name="biped_sim" pkg="biped_ros" type="biped" output="screen" required="true"
        args="ros sim --realtime-factor $(arg realtime_factor)"/>
  <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher"/>
  <node name="biped_policy" pkg="biped_ros" type="biped" output="screen" required="true"
        args="ros policy --speed $(arg speed) --duration $(arg duration) $(arg model)"/>
  <node if="$(eval bag != '')" name="record" pkg="rosbag" type="record"
        args="-O $(arg bag) /clock /tf /joint_states /joint_references /imu /foot_contacts /biped_sim/command"/>
</launch>
