"""Only the observer and the controller, for your own plant or simulator.

    ros2 launch quad_gpebo_control estimator_controller.launch.py namespace:=uav1 \\
        pose_topic:=/mavros/pose rotor_speeds_topic:=/uav1/motor_speeds timing:=realtime

Your plant publishes ``geometry_msgs/PoseStamped`` (frame ``world``, ENU, one message per control
period) on ``pose_topic`` and takes ``sensor_msgs/JointState`` rotor speeds (``rotor_1..rotor_4``,
signed rad/s) from ``rotor_speeds_topic``; the estimates go to ``odometry_topic`` and
``disturbance_topic``, the tracked reference to ``reference_topic`` (relative names resolve in
``namespace``). ``scheme`` is the observer (gpebo | eso | none), ``params_file`` the scenario and gains
(the package's config/paper.yaml by default), ``vehicle`` a shipped vehicle layered over it
(config/vehicles/NAME.yaml: hummingbird, crazyflie, x500, paper) and ``extra_params_files`` more files
after it (comma-separated): a later file wins (docs/vehicles.md). ``fused:=true`` runs both in one process
(``estimator_controller_node``: one callback per pose, the same topics and messages).
In ``timing:=lockstep`` your plant must also publish
``/clock`` and wait for each command (``use_sim_time`` is then true unless given).
"""
import importlib.util
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

PKG = 'quad_gpebo_control'
KINDS = {'gpebo': 'gpebo', 'eso': 'eso', 'none': 'none', 'nftsm': 'none'}
TOPICS = {  # launch argument -> the nodes' own (relative) topic name
    'pose_topic': 'pose',
    'rotor_speeds_topic': 'rotor_speeds',
    'odometry_topic': 'estimate/odometry',
    'disturbance_topic': 'estimate/disturbance',
    'reference_topic': 'reference',
    'clock_topic': '/clock',
}


def params_files(arg):
    """``params_file``, the ``vehicle``'s file, then ``extra_params_files``: layered, a later file wins.

    The launch process need not see the package (ros2-launch-check's does not), only its share/ files: this is
    the function of sim.launch.py, installed beside this file, loaded from there."""
    here = os.path.dirname(os.path.abspath(__file__))
    spec = importlib.util.spec_from_file_location('quad_gpebo_sim_launch', os.path.join(here, 'sim.launch.py'))
    sim = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sim)
    return sim._params_files(arg)


def _nodes(context):
    arg = context.launch_configurations
    if arg['scheme'] not in KINDS:
        raise RuntimeError(f"launch argument 'scheme': got {arg['scheme']!r}; allowed: {', '.join(KINDS)}")
    timing = arg['timing']
    text = arg['use_sim_time'].strip().lower()
    if text not in ('', 'true', 'false'):
        raise RuntimeError(f"launch argument 'use_sim_time': got {text!r}; allowed: true, false, or empty")
    sim_time = timing == 'lockstep' if not text else text == 'true'
    remaps = [(ours, arg[name]) for name, ours in TOPICS.items() if arg[name] != ours]
    common = {'timing': timing, 'use_sim_time': sim_time}
    if arg['control_rate']:
        common['control_rate'] = float(arg['control_rate'])

    def node(executable, name, values):
        return Node(package=PKG, executable=executable, name=name, namespace=arg['namespace'], output='screen',
                    parameters=[*params_files(arg), {**common, **values}], remappings=remaps)

    fused = arg['fused'].strip().lower()
    if fused not in ('true', 'false'):
        raise RuntimeError(f"launch argument 'fused': got {arg['fused']!r}; allowed: true, false")
    if fused == 'true':  # one process, two nodes: a dict would reach both (a /** section): one section each
        sections = {'observer': {**common, 'kind': KINDS[arg['scheme']]}, 'controller': dict(common)}
        return [Node(package=PKG, executable='estimator_controller_node', namespace=arg['namespace'],
                     output='screen', parameters=[*params_files(arg), _sections(arg['namespace'], sections)],
                     remappings=remaps)]
    return [node('observer_node', 'observer', {'kind': KINDS[arg['scheme']]}),
            node('controller_node', 'controller', {})]


def _sections(ns, nodes):
    """A params file with a ``/<ns>/<node>`` section per node (removed when the launch process exits)."""
    import atexit
    import tempfile

    import yaml

    handle = tempfile.NamedTemporaryFile('w', prefix='quad_gpebo_fused_', suffix='.yaml', delete=False)
    with handle:
        yaml.safe_dump({('/' + ns.strip('/') + '/' + name).replace('//', '/'): {'ros__parameters': values}
                        for name, values in nodes.items()}, handle)
    atexit.register(lambda: os.path.exists(handle.name) and os.unlink(handle.name))
    return handle.name


def generate_launch_description():
    config = os.path.join(get_package_share_directory(PKG), 'config', 'paper.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('scheme', default_value='gpebo', choices=list(KINDS), description='observer'),
        DeclareLaunchArgument('timing', default_value='realtime', choices=['lockstep', 'realtime'],
                              description='realtime for a real vehicle; lockstep for a plant that waits'),
        DeclareLaunchArgument('namespace', default_value='quad'),
        DeclareLaunchArgument('params_file', default_value=config, description='scenario and gains'),
        DeclareLaunchArgument('vehicle', default_value='', description='config/vehicles/NAME.yaml over params_file'),
        DeclareLaunchArgument('extra_params_files', default_value='',
                              description='more params files after those (comma-separated; a later file wins)'),
        DeclareLaunchArgument('control_rate', default_value='', description="[Hz] (empty: the file's)"),
        DeclareLaunchArgument('use_sim_time', default_value='', description='empty: true in lockstep'),
        DeclareLaunchArgument('fused', default_value='false',
                              description='observer and controller in one process (estimator_controller_node)'),
        *(DeclareLaunchArgument(name, default_value=ours, description=f"remap of '{ours}'")
          for name, ours in TOPICS.items()),
        OpaqueFunction(function=_nodes),
    ])
