"""Typed, validated parameters, loaded from ROS 2 params-file YAML.

One set of frozen dataclasses describes every parameter of the three nodes
(plant, observer, controller). The same classes are filled

* by the offline tools, from a params file (:func:`load_scenario`), and
* by the nodes, from their declared ROS parameters (:func:`build`),

so a value is validated by exactly one piece of code wherever it comes from.

* :mod:`.schema`: the dataclasses (units, ranges, choices in each field's
  metadata) and the choice tuples;
* :mod:`.spec`: the parameter descriptions a node declares
  (:func:`parameter_specs`) and the node-local parameters (:data:`NODE_LOCAL`);
* :mod:`.validation`: :func:`check_value` (one leaf) and :func:`build` (a
  schema from dotted names);
* :mod:`.rosfile`: ROS 2 params files (sections, wildcards, the shipped
  :func:`default_config_path`).

This package re-exports the public names of the four.
"""

from __future__ import annotations

from .rosfile import default_config_path, flatten, load_scenario, node_parameters, read_params_file, split_local
from .schema import (ACTUATOR_MODES, CHANNELS, EXECUTORS, FILTER_SCHEMES, FILTER_STARTS, LOOPS, NODE_NAMES,
                     NODE_SCHEMAS, OBSERVER_KINDS, SCHEMES, STORAGES, TIME_SOURCES, TIMINGS, TRAJECTORY_KINDS,
                     WATCHDOG_ACTIONS, ActuatorParams, CommandFilterParams, ControllerParams, DisturbanceParams,
                     EsoParams, GpeboParams, ModelParams, ObserverParams, PlantParams, ProfileParams, Scenario,
                     SmcGains, TrajectoryParams, WatchdogParams, param, section)
from .spec import (NODE_LOCAL, ROS_BUILTIN_PARAMETERS, ParamSpec, all_parameter_names, local_param, node_local_specs,
                   node_parameter_names, parameter_specs)
from .validation import INT64_MAX, INT64_MIN, build, check_value

__all__ = [
    # schema
    "NODE_NAMES", "CHANNELS", "SCHEMES", "OBSERVER_KINDS", "ACTUATOR_MODES", "WATCHDOG_ACTIONS", "TIMINGS", "LOOPS",
    "TRAJECTORY_KINDS", "FILTER_STARTS", "FILTER_SCHEMES", "EXECUTORS", "STORAGES", "TIME_SOURCES", "param",
    "section", "ModelParams", "ActuatorParams", "ProfileParams", "DisturbanceParams", "WatchdogParams",
    "PlantParams", "GpeboParams", "EsoParams", "ObserverParams", "SmcGains", "TrajectoryParams",
    "CommandFilterParams", "ControllerParams", "NODE_SCHEMAS", "Scenario",
    # spec
    "ROS_BUILTIN_PARAMETERS", "ParamSpec", "parameter_specs", "local_param", "NODE_LOCAL", "node_local_specs",
    "node_parameter_names", "all_parameter_names",
    # validation
    "INT64_MIN", "INT64_MAX", "check_value", "build",
    # rosfile
    "flatten", "read_params_file", "node_parameters", "split_local", "load_scenario", "default_config_path",
]
