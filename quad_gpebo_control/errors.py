"""Exception types of the project.

Every expected failure (a bad parameter file, a malformed message, an
unreadable bag) raises one of these, so command-line tools and nodes can print a
single ``error:`` line instead of a traceback. They subclass built-ins so that
callers that only know ``ValueError`` or ``OSError`` still catch them.
:func:`clean` and :func:`show` keep the messages on one short line.
"""

import reprlib
from typing import Any

_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlong = 24
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 8


def clean(text: str) -> str:
    """``text`` for a one-line message: as is if printable, else escaped (``\\n``, ``\\x00``, ...)."""
    text = str(text)
    return text if text.isprintable() else repr(text)[1:-1]


def show(value: Any) -> str:
    """A short, one-line ``repr`` of a (possibly huge) value, for error messages."""
    try:
        return _REPR.repr(value).replace("\n", " ")
    except Exception:  # noqa: BLE001 - a broken __repr__ must not hide the real error
        return f"<{type(value).__name__}>"



class QuadGpeboError(Exception):
    """Base class of every error this project raises on purpose."""


class ConfigError(QuadGpeboError, ValueError):
    """A parameter file or parameter value is invalid.

    The message names the parameter (dotted ROS name) and the allowed values.
    """

    def __init__(self, parameter: str, problem: str):
        self.parameter = parameter
        self.problem = problem
        super().__init__(f"parameter '{parameter}': {problem}")


class MessageError(QuadGpeboError, ValueError):
    """An incoming message cannot be used (non-finite, wrong size, bad names, bad stamp)."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        super().__init__(f"{reason}: {detail}" if detail else reason)


class BagError(QuadGpeboError, OSError):
    """A bag cannot be read, written or repaired."""


class DivergedError(QuadGpeboError, RuntimeError):
    """The simulated vehicle left the float range: the run cannot go on."""
