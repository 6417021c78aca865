"""ROS 2 params files: parsing, the sections a node reads, and the shipped scenario.

A standard ROS 2 params file; sections are node names with wildcards::

    /**:                 # shared by every node: nominal model, actuator, rate
      ros__parameters: {...}
    /**/plant:           # the plant simulator node, in any namespace
      ros__parameters: {...}
    /**/observer: ...
    /**/controller: ...

Keys in a node's own section must be parameters of that node; keys in a
shared section must be parameters of at least one node.

Several files are layered as rcl layers several ``--params-file`` arguments
(:func:`merge_sections`): sections of the same name are merged, a later file's
value winning; a section keeps the place of its first appearance, and for a
node the matching sections apply in that order (a node's own section beats
``/**`` whatever the file order). The shipped vehicle files
(``config/vehicles/``) put every key in the section paper.yaml has it in, so
"a later file wins" holds for them. Anything else is
refused with a :class:`~quad_gpebo_control.errors.ConfigError` naming it.
A node's parameters are its schema's and its node-local ones
(:data:`~.spec.NODE_LOCAL`), so a params file written by launch_ros for
``Node(parameters=[{...}])`` -- one section named after the node -- may hold any
of them.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError, clean, show
from .schema import NODE_NAMES, NODE_SCHEMAS, Scenario
from .spec import NODE_LOCAL, all_parameter_names, node_parameter_names
from .validation import build, check_value, unknown_parameter

__all__ = ["flatten", "read_params_file", "merge_sections", "read_params_files", "write_params_file", "one_params_file",
           "node_parameters", "split_local", "load_scenario", "default_config_path"]

_MAX_DEPTH = 64


def flatten(tree: dict[str, Any], prefix: str = "", _parents: tuple = ()) -> dict[str, Any]:
    """Nested YAML mapping -> dotted parameter names (keys become strings), in file order.

    A self-referencing document (a YAML alias inside its own anchor) or one
    nested more than 64 levels raises ConfigError instead of recursing forever.
    """
    out: dict[str, Any] = {}
    parents = _parents + (tree,)
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            if any(value is p for p in parents):
                raise ConfigError(clean(name), "refers to itself (a YAML alias inside its own anchor)")
            if len(parents) > _MAX_DEPTH:
                raise ConfigError(clean(name), f"nested too deeply (more than {_MAX_DEPTH} levels)")
            out.update(flatten(value, name + ".", parents))
        else:
            out[name] = value
    return out


def _section_regex(pattern: str) -> re.Pattern[str]:
    pattern = pattern if pattern.startswith("/") else "/" + pattern
    out = ""
    for token in re.split(r"(/\*\*|\*)", pattern):
        if token == "/**":
            out += r"(/[^/]+)*"
        elif token == "*":
            out += r"[^/]+"
        else:
            out += re.escape(token)
    return re.compile(out + r"$")


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Parse a ROS 2 params file into ``{section name: {dotted name: value}}``."""
    path = Path(path)
    where = clean(str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError("params_file", f"cannot read {where}: {err.strerror or err}") from None
    except UnicodeDecodeError as err:
        raise ConfigError("params_file", f"{where} is not UTF-8 text (byte {err.start})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        first = clean((str(err).strip().splitlines() or [type(err).__name__])[0])
        raise ConfigError("params_file", f"{where} is not valid YAML: {first}") from None
    except RecursionError:
        raise ConfigError("params_file", f"{where} is not valid YAML: nested too deeply") from None
    except Exception as err:  # noqa: BLE001 - PyYAML's scalar constructors raise ValueError, KeyError, ...
        raise ConfigError("params_file", f"{where} is not valid YAML: bad {type(err).__name__} scalar "
                          f"({show(str(err))})") from None
    if not isinstance(doc, dict):
        raise ConfigError("params_file", f"{where} must map node names to 'ros__parameters'; "
                          f"got {type(doc).__name__}")
    sections: dict[str, dict[str, Any]] = {}
    for node, body in doc.items():
        if not isinstance(body, dict) or set(body) != {"ros__parameters"} or not isinstance(
                body["ros__parameters"], dict):
            raise ConfigError(clean(str(node)), f"section in {where} must hold exactly one 'ros__parameters' "
                              "mapping")
        sections[str(node)] = flatten(body["ros__parameters"])
    return sections


def merge_sections(layers) -> dict[str, dict[str, Any]]:
    """Sections of several params files, layered as rcl layers ``--params-file`` arguments.

    ``layers`` is a sequence of :func:`read_params_file` results, first to last. A section
    name seen again is merged into its first appearance (a later value wins, new keys are
    appended); a new name is appended. :func:`node_parameters` then applies the matching
    sections in that order, as rclpy does with rcl's parsed overrides.
    """
    merged: dict[str, dict[str, Any]] = {}
    for sections in layers:
        for name, flat in sections.items():
            merged.setdefault(name, {}).update(flat)
    return merged


def read_params_files(paths) -> dict[str, dict[str, Any]]:
    """:func:`merge_sections` of the files ``paths`` (a path or a sequence of paths, first to last)."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    if not paths:
        raise ConfigError("params_file", "no params file given")
    return merge_sections(read_params_file(p) for p in paths)


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, value in flat.items():
        d = out
        parts = name.split(".")
        for part in parts[:-1]:
            d = d.setdefault(part, {})
        d[parts[-1]] = list(value) if isinstance(value, tuple) else value
    return out


def write_params_file(sections: dict[str, dict[str, Any]], path: str | Path) -> Path:
    """Write ``{section: {dotted name: value}}`` as one ROS 2 params file (sections in order); returns the path.

    One file holding :func:`merge_sections` of several gives every node what the several files
    give it, for the launchers that pass one config.
    """
    doc = {name: {"ros__parameters": _nest(flat)} for name, flat in sections.items()}
    path = Path(path)
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None), encoding="utf-8")
    return path


def one_params_file(paths, directory: str | Path) -> Path:
    """One params file giving every node what ``paths`` (layered) give it: the file itself if there is one,
    else :func:`write_params_file` of their :func:`merge_sections` as ``directory/layered.yaml``."""
    paths = [Path(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths)]
    if len(paths) == 1:
        return paths[0]
    return write_params_file(read_params_files(paths), Path(directory) / "layered.yaml")


def node_parameters(sections: dict[str, dict[str, Any]], node: str, namespace: str = "/quad",
                    *, strict: bool = True) -> dict[str, Any]:
    """The values a node ``namespace/node`` gets from a params file, in file order.

    With ``strict``, unknown names raise ConfigError (see the module docstring).
    The result holds the node's schema parameters and its node-local ones
    (:data:`~.spec.NODE_LOCAL`; :func:`split_local` separates them).
    """
    fqn = namespace.rstrip("/") + "/" + node
    own = node_parameter_names(node)
    everyone = all_parameter_names()
    values: dict[str, Any] = {}
    for name, flat in sections.items():
        if not _section_regex(name).match(fqn):
            continue
        shared = "*" in name.rsplit("/", 1)[-1] or name.rstrip("/").endswith("**")
        for key, value in flat.items():
            if key in own:
                values[key] = value
            elif strict and (not shared or key not in everyone):
                raise unknown_parameter(key, own if not shared else everyone, f"in section '{clean(name)}'")
    return values


def split_local(node: str, values: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``values`` -> (schema values, node-local values checked with :func:`check_value`)."""
    specs = {s.name: s for s in NODE_LOCAL.get(node, ())}
    schema_values = {k: v for k, v in values.items() if k not in specs}
    local = {k: check_value(specs[k], v) for k, v in values.items() if k in specs}
    return schema_values, local


def load_scenario(path, namespace: str = "/quad") -> Scenario:
    """Load and validate the plant, observer and controller parameters of a params file, or of several layered.

    ``path``: one file, or a sequence of files (first to last, :func:`merge_sections`).
    Node-local parameters in the files are validated too, then left out (they are not part of a scenario).
    ``Scenario.source`` is the file, or the files joined by ``' + '``.
    """
    paths = [path] if isinstance(path, (str, Path)) else list(path)
    sections = read_params_files(paths)
    parts = {node: build(NODE_SCHEMAS[node], split_local(node, node_parameters(sections, node, namespace))[0])
             for node in NODE_NAMES}
    return Scenario(**parts, source=" + ".join(str(p) for p in paths))


def default_config_path() -> Path:
    """The paper scenario shipped with the package (source tree or installed share/)."""
    here = Path(__file__).resolve().parents[1]  # the quad_gpebo_control package directory
    candidates = [here.parent / "config" / "paper.yaml"]  # source tree / editable install
    if len(here.parents) > 3:  # <prefix>/lib/pythonX.Y/site-packages/quad_gpebo_control
        candidates.append(here.parents[3] / "share" / "quad_gpebo_control" / "config" / "paper.yaml")
    for candidate in candidates:
        if candidate.exists():
            return candidate
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("quad_gpebo_control")) / "config" / "paper.yaml"
    except Exception:  # noqa: BLE001 - no ament index: fall back to the source-tree path
        return here.parent / "config" / "paper.yaml"
