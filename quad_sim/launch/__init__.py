"""Running the nodes as processes, without ``ros2 launch``: supervision, runs through the nodes, the command line.

* :mod:`.supervisor`: :func:`launch` starts plant, observer and controller
  (and a recorder) as processes, streams their output and stops them;
* :mod:`.overrides`: the generated params file and ``-p`` arguments;
* :mod:`.summary`: the end-of-run summary line;
* :mod:`.via_nodes`: the experiment through the nodes (:func:`run_via_nodes`,
  metrics from the plant's trace) and the node benchmark (:func:`bench_nodes`);
* :mod:`.commands`: ``quad-gpebo launch`` (also ``python -m quad_sim.launch``).

Not the ROS ``launch`` library (``launch`` / ``launch_ros``, used by the launch
files in the repository's ``launch/``): this is ``quad_sim.launch``,
and absolute imports keep the two apart.
"""

from __future__ import annotations

from quad_gpebo_control.ros.lifecycle import REPORT_PREFIX
from .commands import add_launch_arguments, main_launch, run_launch
from .supervisor import NODE_MODULES, RECORDER_MODULE, LaunchResult, environment_domain, launch, observer_kind
from .via_nodes import bench_nodes, run_via_nodes

__all__ = ["LaunchResult", "launch", "run_via_nodes", "bench_nodes", "add_launch_arguments", "run_launch",
           "main_launch", "environment_domain", "observer_kind", "NODE_MODULES", "RECORDER_MODULE", "REPORT_PREFIX"]
