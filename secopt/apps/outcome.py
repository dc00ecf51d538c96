"""How a command ends on an answer that is not a success (docs/output.md, "Exit codes")."""

from __future__ import annotations

import sys

from secopt.base.errors import InfeasibleError

__all__ = ["infeasible_exit"]


def infeasible_exit(res, as_json: bool) -> int:
    """An :class:`~secopt.solvers.result.InfeasibleResult` on the command line: its JSON
    (with ``--json``), one ``secopt: infeasible:`` line on stderr, exit code 3."""
    if as_json:
        from secopt.io.contract import print_json

        print_json(res.to_dict(), allow_nan=True)
    sys.stderr.write(f"secopt: infeasible: {res.message}\n")
    return InfeasibleError.exit_code
