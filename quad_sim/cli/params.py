"""``quad-gpebo params``: every node parameter as Markdown tables (docs/parameters.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from quad_gpebo_control.errors import ConfigError


def add_params_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--node", choices=("plant", "observer", "controller", "recorder", "player"), default=None,
                        help="only this node (default: all)")
    parser.add_argument("--write", type=Path, default=None, metavar="FILE",
                        help=f"replace the tables between {TABLE_START}... and {TABLE_END} in FILE "
                             "(docs/parameters.md) instead of printing them")


TABLE_START = "<!-- PARAMETER TABLE"
TABLE_END = "<!-- END PARAMETER TABLE -->"


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|")


def parameter_table(node: str | None = None) -> str:
    """The Markdown parameter tables of docs/parameters.md (generated from the schemas and ``NODE_LOCAL``)."""
    from quad_gpebo_control.params import NODE_LOCAL, NODE_SCHEMAS, parameter_specs

    out = []
    for name in (*NODE_SCHEMAS, *(n for n in NODE_LOCAL if n not in NODE_SCHEMAS)):
        if node and name != node:
            continue
        out += [f"#### `{name}`", "", "| parameter | default | unit | allowed | run-time | meaning |",
                "|---|---|---|---|---|---|"]
        schema_specs = parameter_specs(NODE_SCHEMAS[name]) if name in NODE_SCHEMAS else []
        for spec in [*schema_specs, *NODE_LOCAL.get(name, ())]:
            default = spec.default
            if isinstance(default, tuple) and len(set(default)) == 1 and len(default) > 1:
                default = f"{default[0]!r} x{len(default)}"
            out.append(f"| `{spec.name}` | `{default}` | {spec.unit} | {spec.allowed()} | "
                       f"{'no' if spec.read_only else 'yes'} | {_cell(spec.doc)} |")
        out.append("")
    return "\n".join(out)


def tables_in(text: str, name: str = "the page") -> tuple[int, int]:
    """Start and end offsets of the generated block of ``text`` (between the two markers)."""
    start = text.find(TABLE_START)
    end = text.find(TABLE_END, start + 1) if start >= 0 else -1
    if end < 0:
        raise ConfigError("--write", f"{name} has no {TABLE_START} ... --> and {TABLE_END} markers")
    return text.index("-->", start) + 3, end


def run_params(args) -> int:
    table = parameter_table(args.node)
    if args.write is None:
        print(table)
        return 0
    try:
        text = args.write.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError("--write", f"cannot read {args.write}: {err.strerror}") from None
    start, end = tables_in(text, str(args.write))
    args.write.write_text(f"{text[:start]}\n\n{table.strip()}\n{text[end:]}", encoding="utf-8")
    print(f"params: tables written to {args.write}")
    return 0
