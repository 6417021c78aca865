"""Each equation once: the kernels and the continuous loop compile the core's functions, they do not retype them.

A formula typed again drifts unnoticed (the continuous loop's law had lost the
``ref_acc`` clip, and its ``b_z`` multiplied in another order). The check reads
the sources (``ast``): every arithmetic expression of a shared equation
(:data:`quad_gpebo_control.kernels.equations.SHARED`) with at least
:data:`MIN_OPS` operations, its operands and constants blanked (names of called
functions kept), must not stand again in the compiled modules.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
from pathlib import Path

import pytest

from quad_gpebo_control.kernels import equations

REPO = Path(__file__).resolve().parents[2]
COMPILED = [REPO / "quad_gpebo_control" / "kernels" / name for name in ("core.py", "stages.py", "program.py")] + [
    REPO / "quad_sim" / "offline" / "continuous.py"]
MIN_OPS = 6  # fewer: shapes as generic as x*x + y*y + z*z stand everywhere (short formulas go unchecked)


SYNONYMS = {"arcsin": "asin", "arctan": "atan"}  # numerics' names of the math functions


class _Blank(ast.NodeTransformer):
    """Operands and constants -> ``_``; the names of called functions kept (``math.sin``, ``odd_power``), without
    module or leading underscore (``_atan2`` = ``math.atan2``)."""

    def visit_Call(self, node):
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else "_"
        name = name.lstrip("_")
        name = SYNONYMS.get(name, name)
        return ast.Call(func=ast.Name(id=name, ctx=ast.Load()), args=[self.visit(a) for a in node.args], keywords=[])

    def visit_Name(self, node):
        return ast.Name(id="_", ctx=ast.Load())

    def visit_Constant(self, node):
        return ast.Name(id="_", ctx=ast.Load())

    def visit_Subscript(self, node):
        return ast.Name(id="_", ctx=ast.Load())

    def visit_Attribute(self, node):
        return ast.Name(id="_", ctx=ast.Load())


def _ops(node) -> int:
    return sum(isinstance(n, (ast.BinOp, ast.UnaryOp, ast.Call)) for n in ast.walk(node))


def shapes(source: str) -> dict[str, int]:
    """Blanked dump -> line of every expression of ``source`` with at least MIN_OPS operations."""
    out = {}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.BinOp, ast.Call)) and _ops(node) >= MIN_OPS:
            out.setdefault(ast.dump(_Blank().visit(ast.parse(ast.unparse(node), mode="eval"))), node.lineno)
    return out


def shared_shapes() -> dict[str, str]:
    found = {}
    for f in equations.SHARED:
        for shape in shapes(textwrap.dedent(inspect.getsource(f))):
            found.setdefault(shape, f.__qualname__)
    return found


def retyped(source: str, shared: dict[str, str]) -> list[str]:
    return [f"line {line}: the shape of {shared[s]}" for s, line in shapes(source).items() if s in shared]


SHARED_SHAPES = shared_shapes()


def test_the_shared_equations_have_shapes_to_look_for():
    assert len(SHARED_SHAPES) >= 20


@pytest.mark.parametrize("path", COMPILED, ids=lambda p: p.name)
def test_no_shared_equation_is_typed_again_in_the_compiled_code(path):
    bad = retyped(path.read_text(encoding="utf-8"), SHARED_SHAPES)
    assert not bad, f"{path.name} retypes a core equation (compile the core's function instead):\n" + "\n".join(bad)


@pytest.mark.parametrize("copy, equation", [
    # the continuous loop's former copy of the law (names and indexing of its own)
    ("s = e + _odd(e, e_mn) / alpha + _odd(edot, e_pq) / beta\n"
     "shaping = qp_gain * _odd(edot, e_2pq) * (1.0 + mn_gain * abs(e) ** e_mn1)\n", None),
    ("s = e + odd_power(e, cc[C_EMN + i]) / cc[C_ALPHA + i] + odd_power(edot, cc[C_EPQ + i]) / cc[C_BETA + i]\n",
     "channel_law"),
    ("out[o, 8] = body[B_DRAG + 2] * vz + thrust * cphi * ctheta - body[B_G] + ext[2]\n", "accelerations"),
    ("w2 = (0.25 * v0 + -_S4 * v1 + _S4 * v2 + 0.25 * v3,)\n", "squared_speed_demands"),
    ("out[1] = math.atan2(-r31, math.sqrt(r32 * r32 + r33 * r33))\n", "quaternion_to_euler"),
    ("phi_c = math.asin(_clip((u[0] * spsi - u[1] * cpsi) / norm, -1.0, 1.0))\n", "desired_attitude"),
])
def test_the_check_catches_a_retyped_copy(copy, equation):
    """Former copies (each deleted from the kernels or the continuous loop) are reported; the first differs by
    its helpers' names (``_odd``), which is why the law now lives in one function and not in such shapes."""
    bad = retyped(copy, SHARED_SHAPES)
    if equation is None:
        assert bad == []
    else:
        assert bad and any(equation in b for b in bad), bad
