"""The parameters a launch passes: a generated params file of overrides, and ``-p`` arguments.

Overrides (``scheme``, ``timing``, ``duration``, ``extra_params``) go into a
params file passed *after* the config, with sections named by the nodes' full
names (``/quad/plant``...), which win over the config's sections as rcl layers
files. (rcl alone would let a node section of the config beat ``-p``: it applies
``-p`` as a ``/**`` entry; our nodes re-apply ``-p`` last, see
:mod:`quad_gpebo_control.ros.parameters`.) Node-local parameters are passed with
``-p`` (:func:`param_arg`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import yaml

from quad_gpebo_control.errors import ConfigError

__all__ = ["override_file", "param_arg", "split_extra", "parse_set"]


def _yaml_value(value: Any) -> Any:
    if isinstance(value, tuple):
        return list(value)
    return value


def param_arg(name: str, value: Any) -> str:
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        text = "[" + ",".join(repr(v) if not isinstance(v, str) else v for v in value) + "]"
    else:
        text = repr(value) if isinstance(value, float) else str(value)
    return f"{name}:={text}"


def override_file(directory: Path, namespace: str, sections: dict[str, dict[str, Any]],
                  name: str = "overrides.yaml") -> Path:
    """``directory/name``: a params file with a ``/<namespace>/<node>`` section per node of ``sections``."""
    doc = {}
    for node, values in sections.items():
        if values:
            doc[f"{namespace.rstrip('/')}/{node}"] = {"ros__parameters": _nest(values)}
    path = directory / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False) if doc else "{}\n")
    return path


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, value in flat.items():
        parts = name.split(".")
        d = out
        for part in parts[:-1]:
            d = d.setdefault(part, {})
        d[parts[-1]] = _yaml_value(value)
    return out


def split_extra(extra_params: dict | None, nodes: Iterable[str]) -> dict[str, dict[str, Any]]:
    """``{'plant': {...}, 'observer': {...}, 'controller': {...}, 'all': {...}}`` -> per node."""
    per: dict[str, dict[str, Any]] = {n: {} for n in nodes}
    for key, values in (extra_params or {}).items():
        targets = list(per) if key in ("all", "*", "/**") else [key]
        for t in targets:
            if t not in per:
                raise ConfigError("extra_params", f"unknown node {t!r}; allowed: plant, observer, controller, all")
            per[t].update(values)
    return per


def parse_set(items: list[str]) -> dict:
    out: dict = {}
    for item in items:
        try:
            target, rest = item.split(":", 1)
            name, text = rest.split("=", 1)
        except ValueError:
            raise ConfigError("--set", f"got {item!r}; allowed: NODE:NAME=VALUE") from None
        out.setdefault(target, {})[name] = yaml.safe_load(text)
    return out

