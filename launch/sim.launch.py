"""The simulated experiment: plant, observer, controller (and the recorder) as in ``quad-gpebo launch``.

    ros2 launch quad_gpebo_control sim.launch.py scheme:=eso [timing:=realtime] [record:=false] ...

Arguments (``ros2 launch ... --show-args``):

``scheme`` gpebo | eso | none (nftsm = none): the observer's kind, the paper's three schemes;
``timing`` lockstep (deterministic, the plant waits for every command) | realtime;
``namespace`` (quad); ``params_file`` (the package's config/paper.yaml); ``vehicle`` (a shipped vehicle,
config/vehicles/NAME.yaml, layered over params_file) and ``extra_params_files`` (comma-separated, after
it; a later file wins);
``record`` (true: the recorder writes ``<bag_dir>/<scheme>-<UTC time>/``); ``bag_dir`` (bags);
``duration`` [s] and ``control_rate`` [Hz] (empty: the params file's);
``use_sim_time`` for observer and controller (empty: true in lockstep, false in realtime);
``viz`` (true: the plant and controller publish the live views for RViz, see config/quad.rviz);
``fused`` (true: observer and controller in one process, ``estimator_controller_node``: one callback per
pose, the same topics and messages; as ``quad-gpebo launch --fused``).

When the plant has flown ``duration`` it exits and the launch shuts down (the others get SIGINT; the
recorder closes its bag). Every value below goes to the nodes as ``parameters=[{...}]``, which
launch_ros writes to a params file keyed by the node's name: the nodes validate it against their
schemas (a bad value stops the node with one ``error: parameter 'NAME': ...; allowed: ...`` line).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch_ros.actions import Node

PKG = 'quad_gpebo_control'
SCHEMES = {'gpebo': 'gpebo', 'eso': 'eso', 'none': 'none', 'nftsm': 'none'}
TIMINGS = ('lockstep', 'realtime')


def _bool(name, text):
    value = text.strip().lower()
    if value not in ('true', 'false'):
        raise RuntimeError(f"launch argument '{name}': got {text!r}; allowed: true, false")
    return value == 'true'


def _float(name, text):
    try:
        value = float(text)
    except ValueError:
        raise RuntimeError(f"launch argument '{name}': got {text!r}; allowed: a number > 0, or empty") from None
    if not value > 0:
        raise RuntimeError(f"launch argument '{name}': got {text!r}; allowed: a number > 0, or empty")
    return value


def _params_files(arg):
    """``params_file``, the ``vehicle``'s file, then ``extra_params_files``: layered, a later file wins.

    Written out here, not imported: the launch process need not see the package (ros2-launch-check's
    does not), only its share/ files. estimator_controller.launch.py loads it from this file."""
    files = [arg['params_file']]
    if arg['vehicle']:
        path = os.path.join(get_package_share_directory(PKG), 'config', 'vehicles', arg['vehicle'] + '.yaml')
        if not os.path.isfile(path):
            known = sorted(f[:-5] for f in os.listdir(os.path.dirname(path)) if f.endswith('.yaml'))
            raise RuntimeError(f"launch argument 'vehicle': got {arg['vehicle']!r}; allowed: {', '.join(known)}")
        files.append(path)
    return files + [f.strip() for f in arg['extra_params_files'].split(',') if f.strip()]


def _sections(ns, **nodes):
    """A params file with a ``/<ns>/<node>`` section per node (removed when the launch process exits)."""
    import atexit
    import tempfile

    import yaml

    handle = tempfile.NamedTemporaryFile('w', prefix='quad_gpebo_fused_', suffix='.yaml', delete=False)
    with handle:
        yaml.safe_dump({f"/{ns.strip('/')}/{name}".replace('//', '/'): {'ros__parameters': values}
                        for name, values in nodes.items()}, handle)
    atexit.register(lambda: os.path.exists(handle.name) and os.unlink(handle.name))
    return handle.name


def _nodes(context):
    arg = {name: context.launch_configurations[name] for name in (
        'scheme', 'timing', 'namespace', 'params_file', 'record', 'bag_dir', 'duration', 'control_rate',
        'use_sim_time', 'viz', 'vehicle', 'extra_params_files', 'fused')}
    if arg['scheme'] not in SCHEMES:
        raise RuntimeError(f"launch argument 'scheme': got {arg['scheme']!r}; allowed: {', '.join(SCHEMES)}")
    if arg['timing'] not in TIMINGS:
        raise RuntimeError(f"launch argument 'timing': got {arg['timing']!r}; allowed: {', '.join(TIMINGS)}")
    kind = SCHEMES[arg['scheme']]
    timing = arg['timing']
    record = _bool('record', arg['record'])
    viz = _bool('viz', arg['viz'])
    fused = _bool('fused', arg['fused'])
    sim_time = timing == 'lockstep' if not arg['use_sim_time'] else _bool('use_sim_time', arg['use_sim_time'])
    shared = {}
    if arg['control_rate']:
        shared['control_rate'] = _float('control_rate', arg['control_rate'])
    plant = {**shared, 'timing': timing, 'viz': viz}
    if arg['duration']:
        plant['duration'] = _float('duration', arg['duration'])
    if record:  # the observer (+ the controller in realtime) and the recorder, as quad-gpebo launch does
        plant['wait_for_subscribers'] = 2 if timing == 'lockstep' or fused else 3
        plant['wait_for_recorder'] = timing == 'lockstep'  # and its recorder/ack in lockstep
    loop = {'timing': timing, 'use_sim_time': sim_time}
    # answers of step 0 reach every reader before the plant starts (observer -> controller -> plant, observer,
    # + the recorder): each node subscribes to its trigger only once its outputs are matched
    readers = int(record)
    params_files = _params_files(arg)
    ns = arg['namespace']

    def node(executable, name, values):
        return Node(package=PKG, executable=executable, name=name, namespace=ns, output='screen',
                    parameters=[*params_files, values])

    plant_node = node('plant_node', 'plant', plant)
    observer = {**shared, **loop, 'kind': kind, 'wait_for_subscribers': 1 + readers}
    controller = {**shared, **loop, 'viz': viz, 'wait_for_subscribers': 2 + readers}
    if fused:  # one process, two nodes: a dict would reach both (a /** section), so a file with one section each
        controller['wait_for_subscribers'] = 0  # (the observer's pose waits for the commands' readers)
        loop_nodes = [Node(package=PKG, executable='estimator_controller_node', namespace=ns, output='screen',
                           parameters=[*params_files, _sections(ns, observer=observer, controller=controller)])]
    else:
        loop_nodes = [node('observer_node', 'observer', observer), node('controller_node', 'controller', controller)]
    actions = [
        *loop_nodes,
        plant_node,
        # the run ends when the plant has flown its duration (or fails): shut everything down
        RegisterEventHandler(OnProcessExit(target_action=plant_node, on_exit=[
            EmitEvent(event=Shutdown(reason='the plant finished'))])),
    ]
    if record:
        # gate the recorder's pose subscription: the lockstep plant then starts only once it is matched;
        # a deep queue and a long drain, since on a busy machine the recorder may fall behind
        actions.insert(0, Node(package=PKG, executable='recorder_node', name='recorder', namespace=ns,
                               output='screen', parameters=[{
                                   'scheme': arg['scheme'], 'output_dir': arg['bag_dir'], 'gate_topic': 'pose',
                                   'depth': 20000, 'drain_timeout': 30.0, 'ack': timing == 'lockstep'}]))
    return actions


def generate_launch_description():
    config = os.path.join(get_package_share_directory(PKG), 'config', 'paper.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('scheme', default_value='gpebo', choices=list(SCHEMES),
                              description='observer: gpebo (CNFTSM+ARGPEBO), eso (CNFTSM+ESO), none (NFTSM)'),
        DeclareLaunchArgument('timing', default_value='lockstep', choices=list(TIMINGS),
                              description='lockstep (deterministic) or realtime (wall-clock plant)'),
        DeclareLaunchArgument('namespace', default_value='quad', description='namespace of every node'),
        DeclareLaunchArgument('params_file', default_value=config, description='scenario params file'),
        DeclareLaunchArgument('vehicle', default_value='',
                              description='a shipped vehicle (config/vehicles/NAME.yaml) over params_file'),
        DeclareLaunchArgument('extra_params_files', default_value='',
                              description='more params files after those (comma-separated; a later file wins)'),
        DeclareLaunchArgument('record', default_value='true', description='record a bag'),
        DeclareLaunchArgument('bag_dir', default_value='bags', description='where bags go'),
        DeclareLaunchArgument('duration', default_value='', description='run length [s] (empty: the file\'s)'),
        DeclareLaunchArgument('control_rate', default_value='',
                              description='control rate [Hz] (empty: the file\'s)'),
        DeclareLaunchArgument('use_sim_time', default_value='',
                              description='observer/controller use /clock (empty: true in lockstep)'),
        DeclareLaunchArgument('viz', default_value='true', description='publish live views for RViz'),
        DeclareLaunchArgument('fused', default_value='false',
                              description='observer and controller in one process (estimator_controller_node)'),
        OpaqueFunction(function=_nodes),
    ])
