"""Formulation files (``formulations/*.toml``, docs/formulations.md): load, validate, override.

Every key is checked: unknown keys are rejected by their dotted name, values by type and
range, and each error is an :class:`~secopt.base.errors.InputError` naming the key.
``--set KEY=VALUE`` overrides use dotted keys (``model.truncation=40``,
``objective.minimize.information=0.9``, ``constraint.0.at_most=5``), parsed and set by
:mod:`secopt.io.keys`.

The system, channel and problem modules (scipy, the solvers) are imported only once the
file has been read and its keys checked, so a missing file or a misspelt key is answered
at once.
"""

from __future__ import annotations

import stat
from pathlib import Path
from typing import TYPE_CHECKING

from secopt.base import validate
from secopt.base.errors import InputError, UnknownKeyError
from secopt.io.keys import apply_overrides, apply_values, parse
from secopt.mdp.objective import Constraint, Objective
from secopt.plant.metrics import check_metric

if TYPE_CHECKING:
    from secopt.plant.channel import Channel
    from secopt.plant.link import MarkovChannel
    from secopt.plant.system import System
    from secopt.problem import Problem

__all__ = [
    "load",
    "read",
    "parse",
    "apply_overrides",
    "apply_values",
    "to_problem",
    "to_formulation",
]

_SCHEMA = {
    "name": str,
    "description": str,
    "system": {"A": list, "C": list, "Q": list, "R": list},
    "channel": {
        "reception": (float, list),
        "eavesdrop": (float, list),
        "states": list,
        "transition": list,
        "observed": str,
        "initial": str,
        "receiver": dict,
        "eavesdropper": dict,
    },
    "power": {"levels": list, "reception": list, "eavesdrop": list},
    "model": {"sends": str, "eavesdropper": str, "horizon": (str, int), "truncation": int},
    "objective": {"minimize": dict, "maximize": dict},
    "constraint": list,
    "solve": {"method": str},
}
_CONSTRAINT_KEYS = {"metric", "at_most", "at_least"}


#: largest formulation file read (a formulation is a few hundred bytes)
MAX_FILE_BYTES = 1 << 20


def objective_table(table) -> Objective:
    """The :class:`Objective` of an ``[objective]`` table: exactly one of ``minimize``
    and ``maximize``, each a table of metric weights.

    Examples
    --------
    >>> objective_table({"maximize": {"reward": 1.0}}).sense
    'max'
    """
    if not isinstance(table, dict):
        raise InputError(f"objective must be a table, found {validate.describe(table)}")
    check_keys(table, _SCHEMA["objective"], "objective")
    given = [k for k in ("minimize", "maximize") if k in table]
    if len(given) != 1:
        found = "both" if given else "neither"
        raise InputError(
            f"objective needs exactly one of 'objective.minimize' and 'objective.maximize', "
            f"found {found}"
        )
    (key,) = given
    weights = _get(table, key, dict, f"objective.{key}", required=True)
    return Objective(weights, sense="max" if key == "maximize" else "min")


def load(path: str | Path, overrides: list[str] | tuple = ()) -> Problem:
    """Load a formulation file, apply ``KEY=VALUE`` overrides and build the :class:`Problem`.

    Examples
    --------
    >>> p = load("formulations/paper-infinite-information-known.toml")  # doctest: +SKIP
    """
    data = apply_overrides(read(path), overrides)
    return to_problem(data)


def read(path: str | Path) -> dict:
    """The parsed formulation file ``path`` (a TOML text file), before any override."""
    if not isinstance(path, (str, Path)):
        raise InputError(f"path must be a file path (str or Path), found {validate.describe(path)}")
    path = Path(path)
    try:
        info = path.stat()
    except OSError as exc:
        raise InputError(
            f"cannot read formulation file {str(path)!r}: {exc.strerror or exc}"
        ) from None
    if not stat.S_ISREG(info.st_mode):
        what = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise InputError(f"formulation file {str(path)!r} is {what} (a TOML file was expected)")
    if info.st_size > MAX_FILE_BYTES:
        raise InputError(
            f"formulation file {str(path)!r} has {info.st_size:,} bytes, more than "
            f"{MAX_FILE_BYTES:,} (a formulation is a few hundred)"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(
            f"cannot read formulation file {str(path)!r}: {exc.strerror or exc}"
        ) from None
    except UnicodeDecodeError:
        raise InputError(
            f"formulation file {str(path)!r} is not UTF-8 text (a TOML file was expected)"
        ) from None
    return parse(text, source=str(path))


def check_keys(table, schema, prefix: str) -> dict:
    """``table`` if it is a table whose keys are all in ``schema`` (a dict or a set), else
    an error naming the key (:class:`UnknownKeyError`) or the table."""
    if not isinstance(table, dict):
        raise InputError(f"{prefix} must be a table, found {table!r}")
    for k in table:
        if k not in schema:
            where = f"{prefix}.{k}" if prefix else k
            raise UnknownKeyError(
                f"unknown key {where!r}; expected one of {', '.join(sorted(schema))}"
            )
    return table


def _get(table: dict, key: str, types, where: str, default=None, required=False):
    if key not in table:
        if required:
            raise UnknownKeyError(f"missing required key {where!r}")
        return default
    v = table[key]
    types = types if isinstance(types, tuple) else (types,)
    if float in types and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    if isinstance(v, bool) or not isinstance(v, types):
        names = " or ".join(t.__name__ for t in types)
        raise InputError(f"{where} must be {names}, found {v!r}")
    return v


def to_problem(data: dict, system: System | None = None) -> Problem:
    """Validate a parsed formulation dictionary and build the :class:`Problem`.

    ``system`` replaces the one ``data["system"]`` describes (a sweep reuses one built
    system, with its Kalman filter and covariance chains, across the points that share
    it; the caller guarantees they match)."""
    check_keys(data, _SCHEMA, "")
    name = _get(data, "name", str, "name", default="")
    description = _get(data, "description", str, "description", default="")

    md = _get(data, "model", dict, "model", default={})
    check_keys(md, _SCHEMA["model"], "model")
    horizon = _get(md, "horizon", (str, int), "model.horizon", default="infinite")
    if isinstance(horizon, str) and horizon != "infinite":
        raise InputError(f"model.horizon must be 'infinite' or an integer >= 1, found {horizon!r}")

    ob = _get(data, "objective", dict, "objective", required=True)
    objective = objective_table(ob)

    cons = []
    for i, c in enumerate(_get(data, "constraint", list, "constraint", default=[])):
        where = f"constraint.{i}"
        if not isinstance(c, dict):
            raise InputError(f"{where} must be a table, found {c!r}")
        for k in c:
            if k not in _CONSTRAINT_KEYS:
                raise UnknownKeyError(
                    f"unknown key '{where}.{k}'; expected one of {', '.join(sorted(_CONSTRAINT_KEYS))}"
                )
        metric = _get(c, "metric", str, f"{where}.metric", required=True)
        check_metric(metric, f"{where}.metric")
        bounds = {}
        for side in ("at_most", "at_least"):
            v = _get(c, side, float, f"{where}.{side}")
            bounds[side] = None if v is None else validate.real(v, f"{where}.{side}")
        cons.append(Constraint(metric, **bounds))

    sv = _get(data, "solve", dict, "solve", default={})
    check_keys(sv, _SCHEMA["solve"], "solve")
    method = _get(sv, "method", str, "solve.method", default=None)
    sends = _get(md, "sends", str, "model.sends", default="estimate")
    eavesdropper = _get(md, "eavesdropper", str, "model.eavesdropper", default="known")
    truncation = _get(md, "truncation", int, "model.truncation", default=None)

    # the sections above are checked without the model library (scipy); now build
    sysd = _get(data, "system", dict, "system", required=True)
    check_keys(sysd, _SCHEMA["system"], "system")
    for k in ("A", "C", "Q", "R"):
        if k not in sysd:
            raise UnknownKeyError(f"missing required key 'system.{k}'")
    from secopt.plant.system import System

    if system is None:
        system = System(sysd["A"], sysd["C"], sysd["Q"], sysd["R"])
    else:
        validate.instance(system, "system", System)

    channel = _channel(data)

    from secopt.problem import Problem

    return Problem(
        system=system,
        channel=channel,
        objective=objective,
        constraints=tuple(cons),
        sends=sends,
        eavesdropper=eavesdropper,
        horizon=horizon,
        truncation=truncation,
        method=method,
        name=name,
        description=description,
    )


_SUBLINK = {
    "receiver": {"states": list, "transition": list, "reception": (float, list)},
    "eavesdropper": {"states": list, "transition": list, "eavesdrop": (float, list)},
}


def _channel(data: dict) -> Channel | MarkovChannel:
    """The link of a formulation: ``[channel]`` (i.i.d., Markov joint or product form) and
    ``[power]`` (docs/formulations.md, "Markov channels and power levels")."""
    from secopt.plant.channel import Channel
    from secopt.plant.link import MarkovChannel

    pw = _get(data, "power", dict, "power", default=None)
    ch = _get(data, "channel", dict, "channel", required=pw is None, default={})
    check_keys(ch, _SCHEMA["channel"], "channel")
    product = "receiver" in ch or "eavesdropper" in ch
    joint = "transition" in ch or "states" in ch
    lists = [k for k in ("reception", "eavesdrop") if isinstance(ch.get(k), list)]
    if product and (joint or "reception" in ch or "eavesdrop" in ch):
        clash = next(k for k in ("transition", "states", "reception", "eavesdrop") if k in ch)
        raise InputError(
            f"channel.{clash} (joint form) cannot be combined with channel.receiver / "
            "channel.eavesdropper (product form); give the link one way"
        )
    if lists and not joint:
        raise InputError(
            f"channel.{lists[0]} is a list (one value per channel state) but channel.transition "
            "is missing: a Markov channel needs channel.transition"
        )
    if pw is not None:
        check_keys(pw, _SCHEMA["power"], "power")
        for key in ("reception", "eavesdrop"):
            if key in ch:
                raise InputError(
                    f"channel.{key} and power.{key} both give {key} probabilities; with a "
                    f"[power] table give them in power.{key} only ([level][channel state])"
                )
        levels = _get(pw, "levels", list, "power.levels", required=True)
        rec = _get(pw, "reception", list, "power.reception", required=True)
        eav = _get(pw, "eavesdrop", list, "power.eavesdrop", required=True)
    else:
        levels = None
    observed = _get(ch, "observed", str, "channel.observed", default="current")
    initial = _get(ch, "initial", str, "channel.initial", default=None)
    if product:
        parts = []
        for name in ("receiver", "eavesdropper"):
            sub = _get(ch, name, dict, f"channel.{name}", required=True)
            check_keys(sub, _SUBLINK[name], f"channel.{name}")
            key = "reception" if name == "receiver" else "eavesdrop"
            if pw is not None and key in sub:
                raise InputError(
                    f"channel.{name}.{key} and power.{key} both give {key} probabilities; give "
                    f"them in power.{key} only ([level][{name} state])"
                )
            probs = (rec if name == "receiver" else eav) if pw is not None else None
            if probs is None:
                probs = _get(sub, key, (float, list), f"channel.{name}.{key}", required=True)
            parts.append(
                (
                    _get(sub, "states", list, f"channel.{name}.states", default=None),
                    _get(sub, "transition", list, f"channel.{name}.transition", required=True),
                    probs,
                )
            )
        return MarkovChannel.product(*parts, observed=observed, powers=levels, initial=initial)
    if joint:
        transition = _get(ch, "transition", list, "channel.transition", required=True)
        if pw is None:
            rec = _get(ch, "reception", (float, list), "channel.reception", required=True)
            eav = _get(ch, "eavesdrop", (float, list), "channel.eavesdrop", required=True)
        return MarkovChannel(
            transition,
            rec,
            eav,
            states=_get(ch, "states", list, "channel.states", default=None),
            observed=observed,
            powers=levels,
            initial=initial,
        )
    for key in ("observed", "initial"):
        if key in ch:
            raise InputError(
                f"channel.{key} applies to a Markov channel (channel.transition), found it on "
                "an i.i.d. link"
            )
    if pw is not None:
        return MarkovChannel.iid(rec, eav, powers=levels)
    return Channel(
        _get(ch, "reception", float, "channel.reception", required=True),
        _get(ch, "eavesdrop", float, "channel.eavesdrop", required=True),
    )


def to_formulation(problem: Problem) -> dict:
    """The formulation dictionary of ``problem`` (``to_problem`` of it is the same problem).

    Examples
    --------
    >>> p = load("formulations/paper-infinite-information-known.toml")  # doctest: +SKIP
    >>> to_problem(to_formulation(p)).objective == p.objective  # doctest: +SKIP
    True
    """
    from secopt.plant.channel import Channel
    from secopt.problem import Problem

    validate.instance(problem, "problem", Problem)
    s = problem.system
    data = {
        "name": problem.name,
        "description": problem.description,
        "system": {k: getattr(s, k).tolist() for k in ("A", "C", "Q", "R")},
        "model": {
            "sends": problem.sends,
            "eavesdropper": problem.eavesdropper,
            "horizon": problem.horizon,
        },
        "objective": {
            ("maximize" if problem.objective.maximizes else "minimize"): dict(
                problem.objective.weights
            )
        },
    }
    if problem.truncation is not None:
        data["model"]["truncation"] = problem.truncation
    ch = problem.channel
    if isinstance(ch, Channel):
        data["channel"] = {"reception": ch.reception, "eavesdrop": ch.eavesdrop}
    else:
        data["channel"] = {
            "states": list(ch.states),
            "transition": ch.transition.tolist(),
            "observed": ch.observed,
            "initial": ch.initial,
        }
        if ch.powers is None:
            data["channel"]["reception"] = ch.reception[0].tolist()
            data["channel"]["eavesdrop"] = ch.eavesdrop[0].tolist()
        else:
            data["power"] = {
                "levels": list(ch.powers),
                "reception": ch.reception.tolist(),
                "eavesdrop": ch.eavesdrop.tolist(),
            }
    cons = []
    for c in problem.constraints:
        entry = {"metric": c.metric}
        if c.at_most is not None:
            entry["at_most"] = c.at_most
        if c.at_least is not None:
            entry["at_least"] = c.at_least
        cons.append(entry)
    if cons:
        data["constraint"] = cons
    if problem.method is not None:
        data["solve"] = {"method": problem.method}
    return data
