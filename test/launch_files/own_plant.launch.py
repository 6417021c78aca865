"""Test fixture: estimator_controller.launch.py with "your own plant" (here our plant_node in /sim).

The observer and controller run in /uav with every topic remapped to the plant's /sim names; the
lockstep plant can only fly its duration if the remapped topics carry the loop. Its exit ends the launch.
"""
from launch import LaunchDescription
from launch.actions import EmitEvent, IncludeLaunchDescription, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    share = FindPackageShare('quad_gpebo_control')
    plant = Node(package='quad_gpebo_control', executable='plant_node', name='plant', namespace='sim',
                 parameters=[PathJoinSubstitution([share, 'config', 'paper.yaml']), {'duration': 3.0}])
    topics = {'pose_topic': '/sim/pose', 'rotor_speeds_topic': '/sim/rotor_speeds',
              'odometry_topic': '/sim/estimate/odometry', 'disturbance_topic': '/sim/estimate/disturbance',
              'reference_topic': '/sim/reference'}
    return LaunchDescription([
        plant,
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(PathJoinSubstitution([share, 'launch', 'estimator_controller.launch.py'])),
            launch_arguments={'namespace': 'uav', 'timing': 'lockstep', **topics}.items()),
        RegisterEventHandler(OnProcessExit(target_action=plant, on_exit=[EmitEvent(event=Shutdown())])),
    ])
