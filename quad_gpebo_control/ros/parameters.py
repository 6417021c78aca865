"""A node's parameters from a schema: :class:`SchemaParameters` (descriptors, strict params files, one-line errors).

:class:`SchemaParameters` declares every leaf of a schema
(:func:`quad_gpebo_control.params.parameter_specs`) on a node with a
``ParameterDescriptor`` (description with unit, ``FloatingPointRange`` /
``IntegerRange`` where the schema gives bounds, ``read_only``), then builds
the frozen dataclass with :func:`quad_gpebo_control.params.build`. One
validator serves both paths: :func:`~quad_gpebo_control.params.check_value`.

* The on-set-parameters callback is registered *before* declaring (rclpy
  runs it on declared values only then), so a bad ``-p`` override or
  params-file value fails the declaration.
* Float parameters are declared with ``dynamic_typing`` so that ``2`` is
  accepted for a float, as the offline loader accepts it; the callback
  coerces and checks the value (a string for a float is still refused).
* ``--params-file PATH`` given in the ROS arguments is also validated strictly
  with :func:`~quad_gpebo_control.params.read_params_file` +
  :func:`~quad_gpebo_control.params.node_parameters` (``strict=True``), so
  unknown keys are refused instead of silently ignored; ``-p`` overrides of
  names the node does not have are refused too.
* ``-p NAME:=VALUE`` (``--param``) wins over every params file: rcl applies
  ``-p`` as a ``/**`` entry, so a node section of a params file
  (``/**/observer: kind: gpebo``) would beat ``-p kind:=eso``; the values of
  ``-p`` in the ROS arguments are therefore applied again, last
  (:func:`command_line_params`), before declaring.
* Any failure raises :class:`~quad_gpebo_control.errors.ConfigError`;
  :func:`~.lifecycle.run_node` prints it as one line ``error: parameter 'NAME': problem;
  allowed: ...`` and returns exit code 2.
* At run time (``ros2 param set``, the ``set_parameters`` services) the
  callback builds a new dataclass with the changes, validates it and hands it
  to the node's ``apply`` hook; a rejected change keeps the old values and
  ``SetParametersResult.reason`` says why. What may change is the schema's
  ``read_only`` alone: it is the descriptor's, and rclpy refuses a read-only
  parameter before the callback; the hook applies every other one
  (``test/ros/test_run_time_parameters.py``).
"""

from __future__ import annotations

import math
import sys
from typing import Any, Callable, Iterable, Sequence

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import (
    ParamSpec,
    all_parameter_names,
    build,
    check_value,
    node_parameters,
    parameter_specs,
    read_params_files,
    split_local,
)

__all__ = ["SchemaParameters", "params_files_in", "command_line_params"]

_FLOAT_MAX = sys.float_info.max
_INT_MAX = 2**63 - 1
def params_files_in(args: Sequence[str] | None) -> list[str]:
    """The ``--params-file`` paths of the ROS arguments in ``args`` (``sys.argv`` if None)."""
    argv = list(sys.argv if args is None else args)
    files, in_ros = [], False
    for i, token in enumerate(argv):
        if token == "--ros-args":
            in_ros = True
        elif token == "--":
            in_ros = False
        elif in_ros and token == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def command_line_params(args: Sequence[str] | None) -> dict[str, Any]:
    """The ``-p NAME:=VALUE`` / ``--param`` values of the ROS arguments in ``args``, parsed as YAML as rcl does.

    Later ones win; a value that is not valid YAML is kept as the text.
    """
    import yaml

    argv = list(sys.argv if args is None else args)
    out, in_ros = {}, False
    for i, token in enumerate(argv):
        if token == "--ros-args":
            in_ros = True
        elif token == "--":
            in_ros = False
        elif in_ros and token in ("-p", "--param") and i + 1 < len(argv) and ":=" in argv[i + 1]:
            name, text = argv[i + 1].split(":=", 1)
            try:
                out[name] = yaml.safe_load(text)
            except yaml.YAMLError:
                out[name] = text
    return out


def _descriptor(spec: ParamSpec):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    text = spec.doc + (f" [{spec.unit}]" if spec.unit else "") + f"; allowed: {spec.allowed()}"
    d = ParameterDescriptor(description=text, read_only=spec.read_only)
    if spec.kind in ("float", "floats"):
        d.dynamic_typing = True  # accept integers for floats; check_value coerces
    if spec.low is not None or spec.high is not None:
        if spec.kind == "float":
            d.floating_point_range = [FloatingPointRange(
                from_value=-_FLOAT_MAX if spec.low is None else float(spec.low),
                to_value=_FLOAT_MAX if spec.high is None else float(spec.high), step=0.0)]
        elif spec.kind == "int":
            d.integer_range = [IntegerRange(
                from_value=-_INT_MAX if spec.low is None else int(math.ceil(spec.low)),
                to_value=_INT_MAX if spec.high is None else int(math.floor(spec.high)), step=0)]
    if spec.choices:
        d.additional_constraints = "one of " + ", ".join(spec.choices)
    return d


def _ros_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


class SchemaParameters:
    """Declares a schema's parameters on ``node`` and keeps the validated dataclass.

    Parameters
    ----------
    node : rclpy.node.Node
    schema : type or None
        PlantParams, ObserverParams or ControllerParams; None for a node whose parameters are all
        node-local (recorder, player: ``params`` is then None).
    node_name : str
        Name of the node's section in a params file (``plant``, ...).
    extras : node-local parameters (:func:`quad_gpebo_control.params.node_local_specs`), read with :meth:`extra`.
    apply : ``apply(new_params, changed_names)`` called for an accepted
        run-time change; it raises ConfigError to refuse it.
    args : the process arguments (for ``--params-file``; ``sys.argv`` if None).

    Attributes
    ----------
    params : the current dataclass instance.
    """

    def __init__(self, node, schema: type, node_name: str, *, extras: Iterable[ParamSpec] = (),
                 apply: Callable[[Any, set], None] | None = None, args: Sequence[str] | None = None):
        from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

        self.node = node
        self.schema = schema
        self.apply = apply
        self.specs = {s.name: s for s in parameter_specs(schema)} if schema is not None else {}
        self.extra_specs = {s.name: s for s in extras}
        self._declaring = True
        self._declare_error: ConfigError | None = None
        node.add_on_set_parameters_callback(self._on_set)  # before declaring: see module docstring

        overrides = _check_files_and_overrides(node, node_name, args, set(self.specs) | set(self.extra_specs),
                                               None if schema is None else lambda values: build(schema, values))
        _command_line_wins(node, overrides, args, self.specs.keys() | self.extra_specs.keys())

        values: dict[str, Any] = {}
        extra_values: dict[str, Any] = {}
        for table, out in ((self.specs, values), (self.extra_specs, extra_values)):
            for name, spec in table.items():
                self._declare_error = None
                try:
                    param = node.declare_parameter(name, _ros_value(spec.default), _descriptor(spec))
                except (InvalidParameterValueException, InvalidParameterTypeException) as err:
                    raise self._declare_error or self._explain(spec, overrides.get(name), err) from None
                out[name] = check_value(spec, param.value)
        self.values = values
        self.extra_values = extra_values
        self.params = build(schema, values) if schema is not None else None
        self._declaring = False

    def _explain(self, spec: ParamSpec, override, err) -> ConfigError:
        value = getattr(override, "value", None)
        try:
            check_value(spec, value)
        except ConfigError as mine:
            return mine
        return ConfigError(spec.name, f"{err}; allowed: {spec.allowed()}")

    def extra(self, name: str) -> Any:
        """Value of a node-local parameter."""
        return self.extra_values[name]

    def _on_set(self, parameters):
        from rcl_interfaces.msg import SetParametersResult

        try:
            if self._declaring:
                for p in parameters:
                    spec = self.specs.get(p.name) or self.extra_specs.get(p.name)
                    if spec is not None:
                        check_value(spec, p.value)
                return SetParametersResult(successful=True)
            candidate, extras, changed = dict(self.values), dict(self.extra_values), set()
            for p in parameters:
                if p.name in self.specs:
                    candidate[p.name] = check_value(self.specs[p.name], p.value)
                    changed.add(p.name)
                elif p.name in self.extra_specs:
                    extras[p.name] = check_value(self.extra_specs[p.name], p.value)
            new = build(self.schema, candidate) if changed else self.params
            if changed and self.apply is not None:
                self.apply(new, changed)
        except ConfigError as err:
            if self._declaring:
                self._declare_error = err
            return SetParametersResult(successful=False, reason=str(err))
        if not self._declaring:
            self.values, self.extra_values, self.params = candidate, extras, new
        return SetParametersResult(successful=True)


def _command_line_wins(node, overrides: dict, args, names) -> None:
    """Put the ``-p`` values of ``args`` back over the params files' (see the module docstring)."""
    from rclpy.parameter import Parameter

    for name, value in command_line_params(args).items():
        if name not in names:
            continue
        try:
            overrides[name] = Parameter(name, value=value)
        except TypeError as err:
            raise ConfigError(name, f"-p value {value!r} has no ROS parameter type ({err})") from None
    if overrides is not getattr(node, "_parameter_overrides", None):
        node._parameter_overrides = overrides


def _check_files_and_overrides(node, node_name: str, args, own: set, build_schema=None) -> dict:
    """Strict check of the params files in ``args`` and of the node's overrides; returns the overrides.

    A params file's section for this node may hold only its own parameters (schema or node-local: that is
    what launch_ros writes for ``parameters=[{...}]``); a shared section any node's. Node-local values are
    checked with check_value, schema values by ``build_schema`` (the schema's cross-field checks too).
    ``-p`` overrides of names no node has are typos (a ``/**`` section may hold other nodes' names).
    """
    namespace = node.get_namespace()
    from_files: dict[str, Any] = {}
    files = params_files_in(args)
    if files:  # layered as rcl layers them (merge_sections): a later file wins within a section
        from_files = node_parameters(read_params_files(files), node_name, namespace, strict=True)
    schema_values, _ = split_local(node_name, from_files)
    if build_schema is not None:
        build_schema(schema_values)
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    known = own | all_parameter_names()
    for name in overrides:
        if name not in known and not name.startswith("qos_overrides."):
            raise ConfigError(name, f"unknown parameter for node '{node_name}'")
    return overrides
