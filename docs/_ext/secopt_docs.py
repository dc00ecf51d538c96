"""Directives that generate reference tables from the code, so the pages cannot drift.

``.. secopt-public-names::``
    one row per name of ``secopt.__all__``: the name, a link to the page of the object where
    it is defined (its ``__module__``; for data, the module ``secopt._EXPORTS``
    names), and its docstring's first line.
``.. secopt-module-doc:: MODULE``
    the module's docstring (its mathematics), section titles shown as rubrics, with a link
    to the module's API page: the theory pages quote the code's own statement of it.
``.. secopt-exit-codes::``
    the command line's exit codes, from the ``exit_code`` of every subclass of
    :class:`~secopt.base.errors.SecoptError` (and the codes the CLI returns itself).
"""

from __future__ import annotations

import importlib
import inspect
import re

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective


def _first_line(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    line = doc.strip().split("\n\n")[0].replace("\n", " ").strip()
    return line.replace("|", "\\|")


def _kind(obj) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if callable(obj):
        return "function"
    return "data"


class _TableDirective(SphinxDirective):
    has_content = False

    def rows(self) -> list[str]:  # pragma: no cover - overridden
        raise NotImplementedError

    def run(self) -> list[nodes.Node]:
        container = nodes.container()
        self.state.nested_parse(StringList(self.rows(), source="secopt_docs"), 0, container)
        return container.children


def public_name(name: str) -> tuple[object, str, str]:
    """``(object, kind, module)`` of a name of ``secopt.__all__``: ``module`` is where its
    page is, the defining module (a re-export has no page); for data, which has no
    ``__module__``, the module ``secopt._EXPORTS`` names."""
    import secopt

    module = secopt._EXPORTS[name]
    obj = getattr(importlib.import_module(module), name)
    kind = _kind(obj)
    return obj, kind, (module if kind == "data" else obj.__module__)


class PublicNames(_TableDirective):
    def rows(self) -> list[str]:
        import secopt

        lines = [".. list-table::", "   :header-rows: 1", "   :widths: 20 10 70", ""]
        lines += ["   * - name", "     - kind", "     - what it is"]
        for name in sorted(secopt.__all__, key=str.lower):
            obj, kind, module = public_name(name)
            role = {"class": "class", "exception": "exc", "function": "func"}.get(kind, "data")
            summary = _first_line(obj) if kind != "data" else f"defined in :mod:`{module}`"
            lines += [
                f"   * - :{role}:`secopt.{name} <{module}.{name}>`",
                f"     - {kind}",
                f"     - {summary}",
            ]
        return lines


class ExitCodes(_TableDirective):
    def rows(self) -> list[str]:
        from secopt.base import errors

        lines = [".. list-table::", "   :header-rows: 1", "   :widths: 10 30 60", ""]
        lines += ["   * - exit code", "     - raised as", "     - meaning"]
        lines += ["   * - 0", "     - —", "     - success"]
        import secopt.apps.sweep  # noqa: F401  (SweepInterrupted lives with the sweeps)

        def subclasses(cls):
            for sub in cls.__subclasses__():
                yield sub
                yield from subclasses(sub)

        classes = {errors.SecoptError, *subclasses(errors.SecoptError)}
        for cls in sorted(classes, key=lambda c: (c.exit_code, c.__mro__.__len__())):
            lines += [
                f"   * - {cls.exit_code}",
                f"     - :exc:`~{cls.__module__}.{cls.__name__}`",
                f"     - {_first_line(cls)}",
            ]
        lines += [
            "   * - 2",
            "     - argparse",
            "     - an unknown option or a missing argument (argparse's own message)",
            "   * - 141",
            "     - —",
            "     - standard output was closed early (``secopt ... | head``): stopped quietly",
        ]
        return lines


_SECTION = re.compile(r"^(?P<title>[^\n]+)\n(?P<rule>[-=~^]{3,})\s*$", re.M)


class ModuleDoc(_TableDirective):
    required_arguments = 1

    def rows(self) -> list[str]:
        name = self.arguments[0]
        module = importlib.import_module(name)
        text = inspect.cleandoc(module.__doc__ or "")
        text = _SECTION.sub(lambda m: f".. rubric:: {m['title'].strip()}\n", text)
        head, _, body = text.partition("\n")
        lines = [f"*{head.strip()}* (:mod:`{name}`)", ""]
        return lines + body.splitlines()


def setup(app):
    app.add_directive("secopt-module-doc", ModuleDoc)
    app.add_directive("secopt-public-names", PublicNames)
    app.add_directive("secopt-exit-codes", ExitCodes)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
