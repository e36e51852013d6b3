"""MkDocs hook: keep math-like bracket pairs literal, drop reST role prefixes.

Docstrings and pages write X0 = [0; M⁻¹][0; M⁻¹]ᵀ, which Markdown reads as a reference link
``[text][label]``; mkdocs-autorefs then warns that it cannot find the target ``0; M⁻¹`` (and
``--strict`` fails). Labels that cannot be Python identifiers are turned back into the text
they were, before autorefs resolves the real cross-references.
"""

from __future__ import annotations

import re
from typing import Any

from mkdocs.plugins import event_priority

_TAG = re.compile(r"<autoref (?P<attrs>[^>]*?)>(?P<title>.*?)</autoref>", re.S)
_ID = re.compile(r'identifier="(?P<id>[^"]*)"')
_PYID = re.compile(r"[A-Za-z_][\w.]*")
# reST roles in the numpy-style docstrings (:math:`x`, :func:`f`) render as ":math:<code>x</code>"
_ROLE = re.compile(r":(?:math|func|class|data|meth|attr|mod|obj):(?=<code>)")


def _literal(m: re.Match[str]) -> str:
    idm = _ID.search(m.group("attrs"))
    if idm and not _PYID.fullmatch(idm.group("id")):
        return f"[{m.group('title')}][{idm.group('id')}]"
    return m.group(0)


@event_priority(100)  # before mkdocs-autorefs' on_env
def on_env(env: Any, config: Any, files: Any) -> Any:
    for f in files:
        if f.page is not None and f.page.content:
            f.page.content = _ROLE.sub("", _TAG.sub(_literal, f.page.content))
    return env
