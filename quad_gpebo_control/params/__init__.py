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
* :mod:`.rosfile`: ROS 2 params files (sections, wildcards, layering, the
  shipped :func:`default_config_path`);
* :mod:`.vehicles`: the shipped vehicle files and the rules that derive a
  vehicle's scenario (``restart_period: auto``, the disturbance scale).

This package re-exports the public names of the five (each module's ``__all__``).
"""

from __future__ import annotations

from . import rosfile, schema, spec, validation, vehicles
from .rosfile import *  # noqa: F403  (the re-exports: each module's __all__ is the list)
from .schema import *  # noqa: F403
from .spec import *  # noqa: F403
from .validation import *  # noqa: F403
from .vehicles import *  # noqa: F403

__all__ = [*schema.__all__, *spec.__all__, *validation.__all__, *rosfile.__all__, *vehicles.__all__]
