"""``secopt evaluate`` and ``secopt simulate``: threshold policies, exact and simulated
(docs/output.md). Errors are raised; :mod:`secopt.apps.cli` turns them into exit codes.
The io and model layers are imported by each command (``secopt --help`` loads none).
"""

from __future__ import annotations

import math
import sys
import warnings

from secopt.base.errors import InputError
from secopt.models.extension import estimation
from secopt.models.results import as_estimation

__all__ = ["evaluate", "simulate", "parse_policy"]


def parse_policy(text: str, allow_optimal: bool = False, per_state: int = 0):
    """``threshold:T`` (an int), ``threshold:T1,...`` (a tuple of ``per_state`` ints, when
    ``per_state > 1``) or ``optimal``."""
    if allow_optimal and text == "optimal":
        return "optimal"
    kind, _, arg = text.partition(":")
    if kind != "threshold" or not arg:
        expected = "threshold:T" + (" or optimal" if allow_optimal else "")
        raise InputError(f"--policy must be {expected}, found {text!r}")
    values = _int_list(arg, "--policy threshold:T", minimum=0)
    if len(values) == 1:
        return values[0]
    if per_state <= 1 or len(values) != per_state:
        want = f"1 or {per_state}" if per_state > 1 else "1"
        raise InputError(
            f"--policy threshold: needs {want} value(s) (one per channel state), found "
            f"{len(values)} in {arg!r}"
        )
    return tuple(values)


def _int_list(text: str, name: str, minimum: int) -> list[int]:
    out = []
    for part in text.split(","):
        try:
            v = int(part)
        except ValueError:
            raise InputError(f"{name} needs integers, found {part!r}") from None
        if v < minimum:
            raise InputError(f"{name} needs values >= {minimum}, found {v}")
        out.append(v)
    return out


def evaluate(args) -> int:
    """``secopt evaluate``: exact metrics of a threshold policy (no truncation)."""
    from secopt.io.contract import jsonable_float, print_json
    from secopt.io.formulation import load
    from secopt.mdp.evaluate import evaluate_policy
    from secopt.plant.threshold import evaluate_threshold

    problem = load(args.file, args.overrides)
    if problem.sends != "estimate" or problem.horizon != "infinite":
        raise InputError("evaluate applies to sends = 'estimate' with horizon = 'infinite'")
    if problem.markov:
        return _evaluate_link(args, problem)
    if args.levels is not None:
        raise InputError("--levels applies to a link with power levels (a [power] table)")
    T = parse_policy(args.policy)
    ex = evaluate_threshold(problem.system, problem.channel, T)
    model = problem.model()
    n = model.layout.coordinate("n")
    tr = evaluate_policy(model, (n >= T).astype(float))
    out = {
        "policy": f"threshold:{T}",
        "metrics": {m: jsonable_float(v) for m, v in ex.metrics.items()},
        "infinite": ex.reasons,
        "paper_condition": ex.paper_condition,
        "truncated": _truncated(problem, model, tr),
    }
    if args.json:
        print_json(out)
        return 0
    print(
        f"policy: transmit iff n >= {T} (exact, no truncation; known and unknown eavesdropper alike)"
    )
    for m, v in ex.metrics.items():
        why = f"   ({ex.reasons[m]})" if m in ex.reasons else ""
        print(
            f"  {m:<20s} {v:.12g}{why}   [truncated N={problem.truncation}: {tr.metrics[m]:.12g}]"
        )
    pc = ex.paper_condition
    print(
        f"paper's sufficient condition for E[tr P_e] = inf (eq. (14) (lambda_e_condition_infinite_horizon)): "
        f"{'holds' if pc['holds'] else 'does not hold'} at T={T}; it holds for T >= {pc['min_T']}"
    )
    return 0


def _truncated(problem, model, evaluation) -> dict:
    """The ``truncated`` block of ``evaluate --json``: the policy on the file's model."""
    return {
        "N": problem.truncation,
        "metrics": evaluation.metrics,
        "boundary_mass": estimation(model).boundary_mass(evaluation.distribution),
    }


def _evaluate_link(args, problem) -> int:
    """``evaluate`` on a Markov link or with power levels: exact via the model's tails."""
    from secopt.io.contract import jsonable_float, print_json
    from secopt.mdp.evaluate import evaluate_policy
    from secopt.models.link_theory import evaluate_link_threshold, threshold_policy

    link = problem.channel
    T = parse_policy(args.policy, per_state=link.n_states)
    levels = None
    if args.levels is not None:
        levels = _int_list(args.levels, "--levels", minimum=1)
        if len(levels) == 1:
            levels = levels[0]
    ex = evaluate_link_threshold(problem.system, link, T, levels)
    model = problem.model()
    tr = evaluate_policy(model, threshold_policy(model, ex.thresholds, ex.levels))
    names = link.states
    out = {
        "policy": "threshold:" + ",".join(str(t) for t in ex.thresholds),
        "thresholds": dict(zip(names, ex.thresholds, strict=True)),
        "levels": dict(zip(names, ex.levels, strict=True)),
        "metrics": {m: jsonable_float(v) for m, v in ex.metrics.items()},
        "metric_status": ex.status,
        "infinite": ex.reasons,
        "truncated": _truncated(problem, model, tr),
    }
    if args.json:
        print_json(out)
        return 0
    rule = "; ".join(
        f"{c}: n >= {t}" + (f" at level {lv}" if link.n_levels > 1 else "")
        for c, t, lv in zip(names, ex.thresholds, ex.levels, strict=True)
    )
    print(f"policy: transmit iff ({rule}) (exact, no truncation)")
    for m, v in ex.metrics.items():
        st = ex.status[m]
        why = f"   ({ex.reasons[m]})" if m in ex.reasons else ""
        mark = "" if st in ("exact", "inf") else f" ({st})"
        print(
            f"  {m:<20s} {v:.12g}{mark}{why}   [truncated N={problem.truncation}: "
            f"{tr.metrics[m]:.12g}]"
        )
    return 0


#: the longest run ``secopt simulate`` starts without ``--force`` (by its pilot's estimate)
MAX_SIMULATE_SECONDS = 3600.0
#: requests of more run-steps than this are timed by a pilot first (:func:`_check_duration`)
PILOT_STEPS = 1_000_000


def _check_duration(args, problem, grid, model, executor) -> None:
    """Refuse a simulation whose pilot estimates more than :data:`MAX_SIMULATE_SECONDS`,
    unless ``--force``. The pilot runs as many runs as the request (up to 64): a first call
    of :data:`~secopt.analysis.along_time.TABLE_CAP` steps builds the counter tables (the
    run reuses them), a second of as many steps is timed, and a third of ten times more
    if the second took under 0.2 s, whose difference to the second is the cost per step
    (a call's fixed cost cancels). Requests of at most :data:`PILOT_STEPS` run-steps run
    no pilot."""
    import time

    from secopt.analysis.along_time import TABLE_CAP
    from secopt.analysis.simulate import simulate

    total = args.steps * args.runs
    if total <= PILOT_STEPS or args.force:
        return
    batches = max(2, args.batches)
    runs = min(args.runs, 64)
    first = -(-(TABLE_CAP + 1) // batches) * batches

    def timed(steps: int) -> float:
        t0 = time.process_time()
        simulate(problem.system, problem.channel, grid, steps=steps, runs=runs,
                 seed=args.seed, mode=args.mode, batches=batches, model=model)  # fmt: skip
        return time.process_time() - t0

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        timed(first)
        t1 = timed(first)
        per_run_step = t1 / (first * runs)
        if t1 < 0.2:
            t2 = timed(10 * first)
            per_run_step = max(t2 - t1, t2 / 10) / (9 * first * runs)
    workers = getattr(executor, "workers", 1) or 1
    estimate = per_run_step * total / workers
    if estimate > MAX_SIMULATE_SECONDS:
        raise InputError(
            f"--steps {args.steps:,} x --runs {args.runs:,} would take about "
            f"{estimate / 3600:.3g} h on {workers} worker(s) (by a pilot of {runs} x "
            f"{first:,} steps: {per_run_step:.3g} s per run-step); use fewer steps, or --force"
        )


def simulate(args, executor=None) -> int:
    """``secopt simulate``: Monte Carlo of a threshold or the optimal policy; ``executor``
    runs the blocks of runs (:mod:`secopt.base.executor`)."""
    from secopt.analysis.simulate import simulate
    from secopt.io.contract import jsonable_float, print_json
    from secopt.io.formulation import load
    from secopt.plant.threshold import evaluate_threshold

    problem = load(args.file, args.overrides)
    if problem.sends != "estimate" or problem.horizon != "infinite":
        raise InputError("simulate applies to sends = 'estimate' with horizon = 'infinite'")
    link = problem.channel if problem.markov else None
    pol = parse_policy(
        args.policy, allow_optimal=True, per_state=0 if link is None else link.n_states
    )
    model = None
    if pol == "optimal":
        from secopt.apps.progress import working

        with working("secopt: solving (for --policy optimal)", sys.stderr.isatty()):
            res = problem.solve()
        if res.status != "optimal":
            raise InputError(f"--policy optimal: the problem's status is {res.status!r}")
        model = res.model
        if link is None:
            grid = as_estimation(res).grid()
        else:  # action probabilities over the model's layout (n, n_e or belief[, c])
            grid = res.policy.reshape(model.layout.shape + (model.n_actions,))
        ref = res.metrics
        ref_name = (
            "exact, untruncated"
            if set(res.metric_status.values()) <= {"exact", "converged"}
            else (
                "untruncated ("
                + ", ".join(f"{m} {s}" for m, s in res.metric_status.items() if s != "exact")
                + ")"
            )
        )
    elif link is None:
        grid = pol
        ref, ref_name = evaluate_threshold(problem.system, problem.channel, pol).metrics, "exact"
    else:
        from secopt.models.link_theory import evaluate_link_threshold

        grid = pol
        ref, ref_name = evaluate_link_threshold(problem.system, link, pol).metrics, "exact"
    _check_duration(args, problem, grid, model, executor)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = simulate(
            problem.system,
            problem.channel,
            grid,
            steps=args.steps,
            runs=args.runs,
            seed=args.seed,
            mode=args.mode,
            batches=args.batches,
            model=model,
            progress=sys.stderr.isatty() and args.steps * args.runs >= 10**7,
            executor=executor,
        )
    for w in caught:
        sys.stderr.write(f"secopt: warning: {w.category.__name__}: {w.message}\n")
    if sim.interrupted:  # Ctrl-C: what the runs completed (docs/output.md, "simulate")
        sys.stderr.write(
            f"secopt: warning: interrupted: the estimates cover the {sim.runs} run(s) x "
            f"{sim.steps:,} steps completed\n"
        )
    code = 130 if sim.interrupted else 0
    policy = res.policy if pol == "optimal" else None
    transient = _transient_reference(problem, pol, model, policy, sim.steps)
    if transient is None:
        far = [
            k
            for k in sim.mean
            if math.isfinite(ref[k])
            and not sim.heavy_tail[k]
            and sim.half_width[k] > 0
            and abs(sim.mean[k] - ref[k]) > FAR_HALF_WIDTHS * sim.half_width[k]
        ]
        if far:
            sys.stderr.write(
                f"secopt: warning: {', '.join(far)} differ from the long-run values by more "
                f"than {FAR_HALF_WIDTHS} half-widths: runs of {sim.steps} steps from n = "
                "n_e = 0 average the transient too; use more --steps\n"
            )
    if args.json:
        out = {
            "policy": args.policy,
            "mode": args.mode,
            "steps": sim.steps,
            "runs": sim.runs,
            "seed": sim.seed,
            "interrupted": sim.interrupted,
            "mean": sim.mean,
            "half_width_95": sim.half_width,
            "heavy_tail": sim.heavy_tail,
            "reference": {k: jsonable_float(v) for k, v in ref.items()},
            "reference_kind": ref_name,
            "transient_reference": None
            if transient is None
            else {k: jsonable_float(v) for k, v in transient.items()},
        }
        print_json(out)
        return code
    print(
        f"Monte Carlo ({args.mode}): {sim.runs} run(s) x {sim.steps} steps, seed {sim.seed}, "
        f"95% batch-means intervals" + (" (interrupted)" if sim.interrupted else "")
    )
    for k in sim.mean:
        flag = "  (heavy tail: interval not reliable)" if sim.heavy_tail[k] else ""
        exact = f"[{ref_name}: {ref[k]:.8g}]"
        if transient is not None:
            exact = (
                f"[exact over {sim.steps} steps from the start: {transient[k]:.8g}; "
                f"long run, {ref_name}: {ref[k]:.8g}]"
            )
        print(f"  {k:<20s} {sim.mean[k]:.8g} +- {sim.half_width[k]:.2g}   {exact}{flag}")
    return code


#: a Monte Carlo mean this many half-widths from its reference is reported
FAR_HALF_WIDTHS = 5
#: the longest runs whose expected average is computed exactly for a threshold policy
#: (on the model truncated at the run length: (K+1)^2 states, K sparse products)
MAX_TRANSIENT_STEPS = 400


def _transient_reference(problem, pol, model, policy, steps: int) -> dict | None:
    """The exact expectation of what a run of ``steps`` steps from the start averages,
    where the model holds every state such a run reaches (docs/output.md, "simulate");
    ``None`` where it would not (long runs: the long-run value is the reference)."""
    from secopt.mdp.evaluate import transient_average

    if pol == "optimal":
        exact = model.hint("exact_horizon")
        if exact is None or steps > exact:
            return None
        return transient_average(model, policy, steps)
    if steps > MAX_TRANSIENT_STEPS:
        return None
    from secopt.models.known import known_model
    from secopt.models.link_theory import threshold_policy

    try:  # counters reach at most steps - 1 in steps steps: N = steps clips nothing
        m = known_model(problem.system, problem.channel, steps)
    except InputError:  # beyond the system's largest counter: no exact model
        return None
    return transient_average(m, threshold_policy(m, pol), steps)
