r"""A complete problem (system, channel, model options, objective, constraints) and ``solve``.

:func:`Problem.solve` dispatches to the solvers and adds what no single solver can know:

Divergence (eq. ``stability_condition``)
    If :math:`A` is unstable and :math:`\lambda \le 1 - 1/\rho(A)^2`, every policy has
    :math:`E[\mathrm{tr}\,P_{k|k}] = \infty`; an objective that penalises
    ``estimation_error`` then has no finite value and the status is ``"diverges"``.

Unboundedness (theorem ``infinite_horizon_unbounded_thm``)
    If :math:`A` is unstable, :math:`\lambda > 1 - 1/\rho(A)^2` and the objective rewards
    ``eavesdropper_error`` with no constraint, threshold policies keep
    :math:`E[\mathrm{tr}\,P]` bounded while :math:`E[\mathrm{tr}\,P_e] \to \infty`: the
    problem is unbounded below and the truncated optimum is only an artefact of N. The
    status is ``"unbounded"``; the truncated values at N and 2N are reported. That optimum
    sits on the truncation boundary, where the LP's scaling no longer holds; if the
    requested method fails on it, the truncated values come from RVI (no constraints) or
    from the witness threshold policy (constraints), with a note saying so. A problem with
    a finite answer never falls back: there a failure is an error.

Truncation
    ``boundary_mass`` (long-run mass on ``n = N`` or ``n_e = N``) above
    :data:`BOUNDARY_WARN` (1e-6) triggers a :class:`~secopt.base.errors.TruncationWarning`.

Cross-check (``method = "all"``)
    LP and RVI must agree to :data:`CROSSCHECK_RTOL` (1e-8 relative) and choose the same
    action on every state either optimal chain visits, except states where RVI finds the
    two actions tied (relative Q-gap below 1e-9); otherwise
    :class:`~secopt.base.errors.CrosscheckError`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from secopt.plant.channel import Channel
from secopt.base.errors import CrosscheckError, InputError, SolverError, TruncationWarning
from secopt.models.known import known_model
from secopt.solvers.lp import solve_lp
from secopt.mdp.core import MDP
from secopt.plant.objective import Constraint, Objective
from secopt.solvers.result import SolveResult
from secopt.solvers.rvi import solve_rvi
from secopt.plant.system import System

__all__ = ["Problem", "BOUNDARY_WARN", "CROSSCHECK_RTOL", "METHODS", "crosscheck"]

BOUNDARY_WARN = 1e-6
#: truncation of infinite-horizon models when model.truncation is not given (the paper's)
DEFAULT_TRUNCATION = 10
CROSSCHECK_RTOL = 1e-8
METHODS = ("lp", "rvi", "dp", "all")


@dataclasses.dataclass(frozen=True)
class Problem:
    """One secure-scheduling problem (a formulation file, SPEC.md §4).

    Examples
    --------
    >>> import numpy as np
    >>> p = Problem(System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]]),
    ...             Channel(0.6, 0.6), Objective.information_tradeoff(0.7), truncation=30)
    >>> p.solve().status
    'optimal'
    """

    system: System
    channel: Channel
    objective: Objective
    constraints: tuple = ()
    sends: str = "estimate"
    eavesdropper: str = "known"
    horizon: int | str = "infinite"
    truncation: int | None = None
    method: str = "lp"
    name: str = ""
    description: str = ""

    def __post_init__(self):
        object.__setattr__(self, "constraints", tuple(self.constraints))
        for c in self.constraints:
            if not isinstance(c, Constraint):
                raise InputError(f"constraint must be a Constraint, found {type(c).__name__}")
        if self.sends not in ("estimate", "measurement"):
            raise InputError(
                f"model.sends must be 'estimate' or 'measurement', found {self.sends!r}"
            )
        if self.eavesdropper not in ("known", "unknown"):
            raise InputError(
                f"model.eavesdropper must be 'known' or 'unknown', found {self.eavesdropper!r}"
            )
        h = self.horizon
        if not (h == "infinite" or (isinstance(h, int) and not isinstance(h, bool) and h >= 1)):
            raise InputError(f"model.horizon must be 'infinite' or an integer >= 1, found {h!r}")
        if self.sends == "measurement" and h == "infinite":
            raise InputError(
                "model.horizon = 'infinite' is not available with model.sends = 'measurement' "
                "(Section VI is finite horizon only); give an integer horizon"
            )
        N = self.truncation
        if N is None:
            if h == "infinite":
                object.__setattr__(self, "truncation", DEFAULT_TRUNCATION)
        elif isinstance(N, bool) or not isinstance(N, int) or N < 1:
            raise InputError(f"model.truncation must be an integer >= 1, found {N!r}")
        if self.method not in METHODS:
            raise InputError(
                f"solve.method must be one of {', '.join(METHODS)}, found {self.method!r}"
            )

    def replace(self, **changes) -> Problem:
        return dataclasses.replace(self, **changes)

    # ----------------------------------------------------------------- model
    def _supported(self) -> None:
        if self.sends != "estimate":
            raise InputError(
                "model.sends = 'measurement' has no truncated MDP model: its states are "
                "covariance pairs (solve it with method 'dp' over a finite horizon)"
            )

    def model(self, truncation: int | None = None, eavesdropper: str | None = None) -> MDP:
        """The truncated MDP (``truncation``/``eavesdropper`` override the problem's)."""
        self._supported()
        if self.horizon != "infinite":
            from secopt.models.finite import finite_model

            return finite_model(
                self.system,
                self.channel,
                self.horizon,
                eavesdropper or self.eavesdropper,
                truncation or self.truncation,
            )
        N = truncation or self.truncation
        if (eavesdropper or self.eavesdropper) == "unknown":
            from secopt.models.unknown import unknown_model

            return unknown_model(self.system, self.channel, N)
        return known_model(self.system, self.channel, N)

    # -------------------------------------------------------------- analysis
    def diverges(self) -> bool:
        """Every policy has infinite long-run cost (eq. ``stability_condition`` fails)."""
        s = self.system
        unstable_est = s.is_unstable and self.channel.reception <= s.critical_reception()
        penalises = self.objective.weights.get("estimation_error", 0.0) > 0
        return bool(unstable_est and penalises)

    def unbounded(self) -> bool:
        """Theorem ``infinite_horizon_unbounded_thm`` applies: no finite optimum."""
        s = self.system
        return bool(
            s.is_unstable
            and self.channel.reception > s.critical_reception()
            and self.objective.rewards("eavesdropper_error")
            and not self.constraints
        )

    # ----------------------------------------------------------------- solve
    def solve(self, method: str | None = None, **options) -> SolveResult:
        """Solve with ``method`` (default ``self.method``); see module docstring."""
        method = method or self.method
        if method not in METHODS:
            raise InputError(f"--method must be one of {', '.join(METHODS)}, found {method!r}")
        if self.sends == "measurement":
            return self._solve_measurement(method)
        self._supported()
        if self.horizon != "infinite":
            return self._solve_finite(method)
        if method == "dp":
            raise InputError("method 'dp' applies to finite horizons; use 'lp', 'rvi' or 'all'")
        if self.constraints and method == "rvi":
            raise InputError("method 'rvi' cannot handle [[constraint]]; use 'lp' or 'all'")
        model = self.model()
        notes = []
        if self.diverges():
            notes.append(
                f"stability condition fails: reception {self.channel.reception:g} <= "
                f"1 - 1/rho(A)^2 = {self.system.critical_reception():.6g}; every policy has "
                "infinite E[tr P] (eq. stability_condition); truncated values are not the answer"
            )
        unbounded = self.unbounded() or self._unbounded_under_constraints()
        try:
            if method == "all":
                res = self._solve_all(model)
            elif method == "lp":
                res = self._lp(model, **options)
            else:
                res = solve_rvi(model, self.objective, **options)
        except (SolverError, CrosscheckError) as exc:
            # no finite answer exists (a theorem); only the illustration of the artefact failed
            if not (unbounded or self.diverges()):
                raise
            res, note = self._artefact_fallback(model, method, exc, unbounded)
            notes.append(note)
        if self.constraints and not unbounded and not self.diverges():
            res = self._finish_constrained(model, res)
        status = res.status
        objective = res.objective
        extra = dict(res.extra)
        if self.diverges():
            status = "diverges"
            extra["truncated_objective"] = res.objective
            objective = math.inf
        elif unbounded:
            status = "unbounded"
            if self.constraints:
                # the LP at 2N rewards E[tr P_e] ~ rho^(4N): show the growth on the witness
                from secopt.mdp.evaluate import evaluate_policy

                t = min_threshold_unbounded(self.system, self.channel)
                grow = []
                for n_trunc in (self.truncation, 2 * self.truncation):
                    # threshold metrics do not depend on the information pattern
                    mod = known_model(self.system, self.channel, n_trunc)
                    ev = evaluate_policy(mod, (mod.info["grid"][0] >= t).astype(float))
                    grow.append(ev.metrics["eavesdropper_error"])
                extra["witness"] = {
                    "threshold": t,
                    "eavesdropper_error_N": grow[0],
                    "eavesdropper_error_2N": grow[1],
                }
                doubled = None
                notes.append(
                    f"witness: threshold t={t} has E[tr P_e] = {grow[0]:.4g} at N={self.truncation} "
                    f"and {grow[1]:.4g} at N={2 * self.truncation}"
                )
            else:
                N2 = self._larger_truncation()
                try:  # only shows the value moving with N: the fast exact method suffices
                    doubled = solve_rvi(self.model(N2), self.objective).objective
                except SolverError as exc:
                    doubled = math.nan
                    notes.append(f"re-solve at N={N2} failed: {exc}")
            extra["truncated_objective"] = res.objective
            if doubled is not None:
                extra["truncated_objective_2N"] = doubled
            why = (
                f"the threshold policy t={min_threshold_unbounded(self.system, self.channel)} meets "
                "every constraint and has E[tr P_e] = infinity (eq. "
                "lambda_e_condition_infinite_horizon)"
                if self.constraints
                else "threshold policies keep E[tr P] bounded while E[tr P_e] -> infinity"
            )
            notes.append(
                "unbounded below: A is unstable and reception > 1 - 1/rho(A)^2, and "
                + why
                + " (theorem "
                f"infinite_horizon_unbounded_thm). Truncated optimum {res.objective:.6g} at "
                f"N={self.truncation}"
                + (
                    f" and {doubled:.6g} at N={self._larger_truncation()}"
                    if doubled is not None
                    else ""
                )
                + " is an artefact of N; "
                + (
                    "tighten the budgets below that threshold policy's or bound eavesdropper_error"
                    if self.constraints
                    else "add a constraint or use the information objective"
                )
            )
            objective = -math.inf
        from secopt.mdp.evaluate import chain_structure, recurrent_classes

        if model.n_states <= 50_000:  # networkx structure report (classes, periods, transient)
            extra["chain"] = chain_structure(model, res.policy)
            n_classes = extra["chain"]["recurrent_classes"]
        else:
            n_classes = len(recurrent_classes(model.policy_matrix(res.policy), model.start))
        extra["recurrent_classes"] = n_classes
        if n_classes > 1:
            notes.append(
                f"the returned policy's chain has {n_classes} recurrent classes reachable from "
                "the start state; metrics are averages weighted by absorption probabilities"
            )
        if res.boundary_mass > BOUNDARY_WARN and status == "optimal":
            msg = (
                f"boundary mass {res.boundary_mass:.3g} exceeds {BOUNDARY_WARN:g} at "
                f"truncation N={self.truncation}: the answer depends on N; increase "
                "model.truncation"
            )
            notes.append(msg)
            warnings.warn(msg, TruncationWarning, stacklevel=2)
        return res.replace(
            status=status, objective=objective, notes=tuple(res.notes) + tuple(notes), extra=extra
        )

    def _solve_finite(self, method: str):
        from secopt.models.finite import solve_dp

        if method not in ("dp", "all"):
            raise InputError(
                f"method {method!r} applies to infinite horizons; a finite horizon "
                f"(model.horizon = {self.horizon}) is solved by 'dp'"
            )
        if self.constraints:
            raise InputError(
                "[[constraint]] is not supported with a finite horizon (use horizon = 'infinite')"
            )
        res = solve_dp(self.model(), self.objective, self.horizon)
        return _check_forward(res)

    def _solve_measurement(self, method: str):
        from secopt.models.measurement import solve_measurement

        if method not in ("dp", "all"):
            raise InputError(f"method {method!r} does not apply to sends = 'measurement'; use 'dp'")
        if self.constraints:
            raise InputError("[[constraint]] is not supported with sends = 'measurement'")
        res = solve_measurement(
            self.system, self.channel, self.objective, self.horizon, self.eavesdropper
        )
        return _check_forward(res)

    def compare_known(self, method: str | None = None) -> dict:
        """Unknown-pattern optimum beside the known-pattern one (value of information).

        The known pattern sees more, so its optimum can never be worse; a violation is a
        :class:`CrosscheckError`.
        """
        if self.eavesdropper != "unknown":
            raise InputError("--compare-known applies to model.eavesdropper = 'unknown'")
        unknown = self.solve(method)
        known = self.replace(eavesdropper="known").solve(method)
        gap = unknown.objective - known.objective
        if gap < -1e-9 * max(1.0, abs(known.objective)):
            raise CrosscheckError(
                f"unknown-pattern optimum {unknown.objective:.15g} is better than the "
                f"known-pattern optimum {known.objective:.15g}"
            )
        return {"unknown": unknown, "known": known, "value_of_information": gap}

    def _larger_truncation(self) -> int:
        """The truncation used to show that a value still moves with N: 2N, or N + 2 for the
        unknown eavesdropper, whose state count grows like 2^N."""
        if self.eavesdropper == "unknown":
            return self.truncation + 2
        return 2 * self.truncation

    def _artefact_fallback(
        self, model: MDP, method: str, exc: Exception, unbounded: bool
    ) -> tuple[SolveResult, str]:
        """Truncated values to show when the problem has no finite optimum and ``method``
        failed on its truncation (an LP whose optimum sits on the truncation boundary can
        be too badly scaled for any double-precision interior point).

        Without constraints the truncated optimum comes from RVI. With constraints the
        witness threshold policy of eq. ``lambda_e_condition_infinite_horizon`` is shown:
        it meets every budget and its eavesdropper error grows without bound with N.
        """
        from secopt.mdp.evaluate import evaluate_policy

        why = f"{method} could not solve the truncated problem ({exc})"
        if not self.constraints and method != "rvi":
            res = solve_rvi(model, self.objective)
            return res, why + "; the truncated values shown come from RVI"
        if self.constraints and unbounded:
            t = min_threshold_unbounded(self.system, self.channel)
            pol = np.zeros((model.n_states, model.n_actions))
            pol[:, 1] = np.asarray(model.info["grid"][0]) >= t
            pol[:, 0] = 1.0 - pol[:, 1]
            ev = evaluate_policy(model, pol, self.objective)
            res = SolveResult(
                status="optimal",
                method=method,
                objective=ev.value(self.objective),
                metrics=ev.metrics,
                policy=pol,
                occupation=None,
                values=None,
                converged=False,
                iterations=0,
                randomized_states=0,
                boundary_mass=ev.boundary_mass,
                distribution=ev.distribution,
                solver_stats={"name": "witness", "status": "not solved"},
                model=model,
            )
            return res, why + f"; shown instead: the witness threshold policy t={t}"
        raise exc

    def _unbounded_under_constraints(self) -> bool:
        """A threshold policy meets every constraint yet has infinite E[tr P_e].

        Eq. ``lambda_e_condition_infinite_horizon``: "transmit iff n >= t" has unbounded
        eavesdropper error when lambda_e < 1 - 1/(lambda rho(A)^(2(t+1))); its other metrics
        are finite and are evaluated exactly (:func:`secopt.plant.threshold.evaluate_threshold`). Only applies when the objective
        rewards eavesdropper_error and no constraint bounds eavesdropper_error above.
        """
        s, ch = self.system, self.channel
        if not (self.constraints and s.is_unstable and ch.reception > s.critical_reception()):
            return False
        if not self.objective.rewards("eavesdropper_error"):
            return False
        if any(
            c.metric == "eavesdropper_error" and c.at_most is not None for c in self.constraints
        ):
            return False
        t = min_threshold_unbounded(s, ch)
        if t is None or t >= self.truncation:
            return False
        from secopt.plant.threshold import evaluate_threshold

        ev = evaluate_threshold(s, ch, t)  # exact, no truncation
        for c in self.constraints:
            if c.metric == "eavesdropper_error":
                continue
            v = ev.metrics[c.metric]
            tol = 1e-9 * max(1.0, abs(v))
            if (c.at_most is not None and v > c.at_most + tol) or (
                c.at_least is not None and v < c.at_least - tol
            ):
                return False
        return True

    def _lp(self, model: MDP, **options) -> SolveResult:
        """The LP; with constraints its own value is not checked against its policy's here
        (that policy is only the starting point of purification, whose result is
        certified by the duality gap in :meth:`_finish_constrained`)."""
        if self.constraints and "value_rtol" not in options:
            options["value_rtol"] = math.inf
        return solve_lp(model, self.objective, self.constraints, **options)

    def _finish_constrained(self, model: MDP, res: SolveResult) -> SolveResult:
        """Basic (purified) policy, exact metrics, multipliers and the duality certificate."""
        from secopt.solvers.design import duality_check, purify

        pol, ev, info = purify(model, self.objective, self.constraints, res)
        off = abs(res.solver_stats.get("lp_relative_gap", 0.0))
        if ev is None and off > 1e-4:
            raise SolverError(
                f"the LP's value and the exact value of its policy differ by {off:.2g} "
                "(relative) and no basic policy was found to replace it"
            )
        extra = dict(res.extra)
        extra["basic"] = info
        if ev is not None:
            mults = []
            used = info.get("multipliers")  # zero for inactive bounds; refined by bisection
            for j, m in enumerate(res.extra["multipliers"]):
                v = ev.metrics[m["metric"]]
                if used is not None and used[j] != m["multiplier"]:
                    m = {**m, "lp_multiplier": m["multiplier"], "multiplier": float(used[j])}
                mults.append(
                    {
                        **m,
                        "value": v,
                        "active": abs(v - m["bound"]) <= 1e-9 * max(1.0, abs(m["bound"]))
                        or m["multiplier"] > 1e-9,
                    }
                )
            extra["multipliers"] = mults
            rec = ev.distribution > 0
            p1 = pol[:, -1]
            res = res.replace(
                policy=pol,
                objective=ev.value(self.objective),
                metrics=ev.metrics,
                distribution=ev.distribution,
                boundary_mass=ev.boundary_mass,
                randomized_states=int(np.sum(rec & (p1 > 1e-12) & (p1 < 1 - 1e-12))),
            )
        n_active = sum(1 for m in extra["multipliers"] if m["active"])
        notes = list(res.notes)
        if res.randomized_states > max(n_active, 1):
            notes.append(
                f"non-basic solution: randomized in {res.randomized_states} recurrent states, "
                f"more than the {n_active} active constraint(s) (Ross 1989 bound)"
            )
        try:
            extra["duality"] = duality_check(
                model, self.objective, self.constraints, res.replace(extra=extra)
            )
        except Exception as exc:  # the certificate is a check: report, never hide
            extra["duality"] = {"error": str(exc)}
        gap = extra["duality"].get("gap")
        if gap is not None and gap > 1e-6:
            notes.append(f"duality gap {gap:.2g} exceeds 1e-6: multipliers are inaccurate")
        return res.replace(extra=extra, notes=tuple(notes))

    def _solve_all(self, model: MDP) -> SolveResult:
        lp = self._lp(model)
        if self.constraints:
            return lp.replace(
                method="all",
                extra={
                    **lp.extra,
                    "crosscheck": {
                        "lp": lp.objective,
                        "rvi": None,
                        "dp": None,
                        "policy_mismatches": 0,
                        "note": "RVI does not apply to constrained problems",
                    },
                },
            )
        rvi = solve_rvi(model, self.objective)
        cc = crosscheck(lp, rvi)
        return lp.replace(method="all", extra={**lp.extra, "crosscheck": cc, "rvi": rvi})


def _check_forward(res):
    """A DP value must equal the forward evaluation of its own policy (1e-10)."""
    rel = abs(res.extra["forward_objective"] - res.objective) / max(1.0, abs(res.objective))
    if rel > 1e-10:
        raise CrosscheckError(
            f"DP value {res.objective:.15g} and the forward evaluation of its policy "
            f"{res.extra['forward_objective']:.15g} differ (relative {rel:.2g})"
        )
    return res


def min_threshold_unbounded(system: System, channel: Channel, t_max: int = 10_000) -> int | None:
    """Smallest t with lambda_e < 1 - 1/(lambda rho^(2(t+1))) (eq. lambda_e_condition_infinite_horizon)."""
    rho = system.spectral_radius
    if rho <= 1.0:
        return None
    lam, lam_e = channel.reception, channel.eavesdrop
    # log form avoids overflow: need (t+1) * 2 log rho > -log(lam (1 - lam_e))
    need = -math.log(lam * (1.0 - lam_e)) / (2.0 * math.log(rho))
    t = max(0, math.floor(need))  # smallest integer with t + 1 > need
    while t + 1 <= need:
        t += 1
    return t if t <= t_max else None


def crosscheck(lp: SolveResult, rvi: SolveResult, rtol: float = CROSSCHECK_RTOL) -> dict:
    """Compare an LP and an RVI solution; raise :class:`CrosscheckError` on disagreement.

    Returns ``{lp, rvi, dp, policy_mismatches, ties, relative_difference}``.
    """
    visited = (lp.distribution > 0) | (rvi.distribution > 0)
    tied = np.zeros(lp.policy.shape[0], dtype=bool)
    tied[rvi.extra.get("tied_states", [])] = True
    differ = np.any(np.abs(lp.policy - rvi.policy) > 1e-9, axis=1)
    mismatches = np.flatnonzero(differ & visited & ~tied)
    ties = np.flatnonzero(differ & visited & tied)
    rel = abs(lp.objective - rvi.objective) / max(1.0, abs(rvi.objective))
    out = {
        "lp": lp.objective,
        "rvi": rvi.objective,
        "dp": None,
        "policy_mismatches": int(mismatches.size),
        "ties": int(ties.size),
        "relative_difference": rel,
    }
    if rel > rtol or mismatches.size:
        raise CrosscheckError(
            f"cross-check failed: LP {lp.objective:.15g} vs RVI {rvi.objective:.15g} "
            f"(relative {rel:.3g}, tolerance {rtol:g}), {mismatches.size} policy mismatch(es) "
            f"on visited states {mismatches[:10].tolist()}"
        )
    return out
