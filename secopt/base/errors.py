"""Exception hierarchy of secopt.

Every error a user can trigger by bad input is an :class:`InputError`, a
``ValueError`` subclass whose message names the offending argument or key, the
expected and the found value. The CLI maps the classes to exit codes:

=====================  =========  ==========================================
class                  exit code  meaning
=====================  =========  ==========================================
``InputError``         2          bad input (argument, matrix, TOML key)
``InfeasibleError``    3          constraints cannot be met
``SolverError``        4          the numerical solver failed
``CrosscheckError``    4          two independent methods disagree
``ClusterError``       4          the cluster lost a worker or a connection
=====================  =========  ==========================================
"""

from __future__ import annotations

__all__ = [
    "SecoptError",
    "InputError",
    "UnknownKeyError",
    "UserCodeError",
    "InfeasibleError",
    "SolverError",
    "BiasOverflowError",
    "CrosscheckError",
    "ClusterError",
    "TruncationWarning",
    "warn",
]


class SecoptError(Exception):
    """Base class of every error raised on purpose by secopt."""

    exit_code = 1


class InputError(SecoptError, ValueError):
    """Invalid user input; the message names the argument or key."""

    exit_code = 2


class UnknownKeyError(InputError):
    """A formulation key that the schema does not have, a path through a value that is not
    a table, a list index out of range, or a required key the table lacks: an error of the
    keys themselves, whatever the values (a sweep refuses it before any point runs)."""


class UserCodeError(InputError):
    """The user's own code (a builder file or function) failed: the message names the
    file, the function and the user's exception; ``user_traceback`` holds its traceback
    (``secopt --traceback`` or ``SECOPT_DEBUG=1`` prints it)."""

    def __init__(self, message: str, user_traceback: str = ""):
        super().__init__(message)
        self.user_traceback = user_traceback


class InfeasibleError(SecoptError):
    """The metric constraints cannot be satisfied by any policy.

    Attributes
    ----------
    ranges : dict
        For each constrained metric, the ``(smallest, largest)`` long-run value
        any policy of the model achieves (``None`` where not computed).
    """

    exit_code = 3

    def __init__(self, message: str, ranges: dict | None = None):
        super().__init__(message)
        self.ranges = dict(ranges or {})


class SolverError(SecoptError):
    """The numerical solver did not return a trustworthy optimum."""

    exit_code = 4


class BiasOverflowError(SolverError):
    """A policy's bias (relative values) is past the floating-point range: its chain leaves
    a set of states once in more than 1e308 steps, so no double holds the expected costs
    until then. Another start of policy iteration, or a method that needs no bias, may
    still answer (:func:`secopt.solvers.average.routes.run_pi`)."""


class CrosscheckError(SecoptError):
    """Independent solution methods disagree beyond tolerance."""

    exit_code = 4


class ClusterError(SecoptError):
    """The cluster running the tasks lost a worker or its connection mid-run."""

    exit_code = 4


class TruncationWarning(UserWarning):
    """The answer depends on the truncation level more than it should."""


def warn(message: str, category: type[Warning] = UserWarning) -> None:
    """Issue a warning attributed to the first caller outside secopt (the user's line),
    however deep inside secopt it is raised (the standard library's dispatch and context
    helpers on the way are skipped too)."""
    import sys
    import warnings

    frame, level = sys._getframe(1), 2  # stacklevel 2: the caller of warn()
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if not (name == "secopt" or name.startswith("secopt.") or name in _PASS_THROUGH):
            break
        frame, level = frame.f_back, level + 1
    warnings.warn(message, category, stacklevel=level)


#: standard-library modules whose frames stand between secopt's own frames
_PASS_THROUGH = frozenset({"functools", "contextlib"})
