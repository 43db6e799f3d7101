"""Griffe extension for the API pages: the docstrings' Sphinx roles shown as code spans."""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:mod|class|func|meth|attr|data|obj|exc):`(?P<tilde>~?)(?P<target>[^`]+)`")


def _code(m: re.Match[str]) -> str:
    """``:class:`~a.b.C``` is `` `C` `` (the last name, as Sphinx shows it), ``:mod:`a.b``` is `` `a.b` ``."""
    target = m["target"]
    return f"`{target.rsplit('.', 1)[-1] if m['tilde'] else target}`"


class SphinxRoles(griffe.Extension):
    """Rewrites every docstring's ``:role:`target``` as a Markdown code span."""

    def on_instance(self, *, node: Any, obj: griffe.Object, agent: Any, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(_code, obj.docstring.value)
