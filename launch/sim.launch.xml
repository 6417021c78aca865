<?xml version="1.0"?>
<!--
  The XML front-end version of sim.launch.py: plant, observer, controller and the recorder.

    ros2 launch quad_gpebo_control sim.launch.xml scheme:=eso duration:=10.0

  scheme: gpebo | eso | none (the observer's kind); timing: lockstep | realtime; vehicle: a shipped
  vehicle (config/vehicles/NAME.yaml, layered over params_file; docs/vehicles.md); the plant's exit
  (its duration flown) shuts the launch down (on_exit="shutdown"). Unlike the Python file, duration and
  control_rate always override the params file here (the XML front end has no "unset" value): their
  defaults are the paper's, 50 s and 1000 Hz. Every <param> reaches the node as a params file keyed by
  its name, validated against its schema (a bad value: one "error: parameter 'NAME': ...; allowed: ..." line).
-->
<launch>
  <arg name="scheme" default="gpebo" description="observer kind: gpebo, eso or none"/>
  <arg name="timing" default="lockstep" description="lockstep or realtime"/>
  <arg name="namespace" default="quad"/>
  <arg name="params_file" default="$(find-pkg-share quad_gpebo_control)/config/paper.yaml"/>
  <arg name="vehicle" default="" description="a shipped vehicle, config/vehicles/NAME.yaml, layered over params_file"/>
  <!-- the vehicle's file, after params_file (a later file wins); no vehicle: params_file again, a no-op layer -->
  <let name="vehicle_file" value="$(eval '\'$(var params_file)\' if \'$(var vehicle)\' == \'\' else \'$(find-pkg-share quad_gpebo_control)/config/vehicles/$(var vehicle).yaml\'')"/>
  <arg name="record" default="true" description="record a bag"/>
  <arg name="bag_dir" default="bags"/>
  <arg name="duration" default="50.0" description="run length [s]"/>
  <arg name="control_rate" default="1000.0" description="control rate [Hz]"/>
  <arg name="use_sim_time" default="$(eval '\'$(var timing)\' == \'lockstep\'')"
       description="observer and controller follow /clock (default: true in lockstep)"/>
  <arg name="viz" default="true" description="live views for RViz (config/quad.rviz)"/>
  <!-- with the recorder the lockstep plant waits for two pose subscribers (observer, recorder) -->
  <let name="pose_readers" value="$(eval '(2 if \'$(var timing)\' == \'lockstep\' else 3) if \'$(var record)\' == \'true\' else 0')"/>
  <!-- answers of step 0 reach every reader: each node subscribes to its trigger once its outputs are matched -->
  <let name="estimate_readers" value="$(eval '2 if \'$(var record)\' == \'true\' else 1')"/>
  <let name="command_readers" value="$(eval '3 if \'$(var record)\' == \'true\' else 2')"/>
  <let name="lockstep_recording" value="$(eval '\'$(var timing)\' == \'lockstep\' and \'$(var record)\' == \'true\'')"/>

  <node pkg="quad_gpebo_control" exec="recorder_node" name="recorder" namespace="$(var namespace)"
        output="screen" if="$(var record)">
    <param name="scheme" value="$(var scheme)"/>
    <param name="output_dir" value="$(var bag_dir)"/>
    <param name="gate_topic" value="pose"/>
    <param name="depth" value="20000"/>
    <param name="drain_timeout" value="30.0"/>
    <param name="ack" value="$(var lockstep_recording)"/>
  </node>
  <node pkg="quad_gpebo_control" exec="observer_node" name="observer" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param from="$(var vehicle_file)"/>
    <param name="kind" value="$(var scheme)"/>
    <param name="wait_for_subscribers" value="$(var estimate_readers)"/>
    <param name="timing" value="$(var timing)"/>
    <param name="control_rate" value="$(var control_rate)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
  <node pkg="quad_gpebo_control" exec="controller_node" name="controller" namespace="$(var namespace)"
        output="screen">
    <param from="$(var params_file)"/>
    <param from="$(var vehicle_file)"/>
    <param name="timing" value="$(var timing)"/>
    <param name="control_rate" value="$(var control_rate)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
    <param name="viz" value="$(var viz)"/>
    <param name="wait_for_subscribers" value="$(var command_readers)"/>
  </node>
  <node pkg="quad_gpebo_control" exec="plant_node" name="plant" namespace="$(var namespace)" output="screen"
        on_exit="shutdown">
    <param from="$(var params_file)"/>
    <param from="$(var vehicle_file)"/>
    <param name="timing" value="$(var timing)"/>
    <param name="duration" value="$(var duration)"/>
    <param name="control_rate" value="$(var control_rate)"/>
    <param name="wait_for_subscribers" value="$(var pose_readers)"/>
    <param name="wait_for_recorder" value="$(var lockstep_recording)"/>
    <param name="viz" value="$(var viz)"/>
  </node>
</launch>
