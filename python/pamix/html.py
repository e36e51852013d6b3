"""HTML views for notebooks: what Jupyter shows for a result, a robustness report or a model.

``RedesignResult._repr_html_``, ``RobustnessReport._repr_html_`` and the models'
``_repr_html_`` call these functions: the summary table and the changes, with every value
escaped. They only read public attributes.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

__all__ = ["result_html", "robustness_html", "model_html"]

_STYLE = "border-collapse:collapse;font-family:monospace;font-size:90%"
_CELL = "padding:2px 8px;border-bottom:1px solid #ddd;text-align:"


def _table(head: Sequence[str], rows: Iterable[Sequence[Any]], caption: str = "") -> str:
    def cell(v: Any, tag: str = "td") -> str:
        align = "right" if isinstance(v, (int, float, np.number)) else "left"
        text = f"{v:.6g}" if isinstance(v, (float, np.floating)) else str(v)
        return f'<{tag} style="{_CELL}{align}">{html.escape(text)}</{tag}>'

    out = [f'<table style="{_STYLE}">']
    if caption:
        out.append(f'<caption style="text-align:left"><b>{html.escape(caption)}</b></caption>')
    out.append("<tr>" + "".join(cell(h, "th") for h in head) + "</tr>")
    out.extend("<tr>" + "".join(cell(v) for v in r) + "</tr>" for r in rows)
    out.append("</table>")
    return "".join(out)


def result_html(res: Any, max_rows: int = 40) -> str:
    """The summary (powers, status, subspace, self-check) and the changes of a result."""
    c = res.checks
    summary = _table(
        ("", ""),
        [
            ("method", res.method),
            ("status", f"{res.status}, {res.iterations} iterations"),
            ("U0 (before)", float(res.U0)),
            ("U (after)", float(res.U)),
            ("reduction", f"{100 * res.reduction:.2f} %"),
            ("feasible subspace", f"dimension {res.feasible_dim}"),
            ("closed-loop residual", f"{c['closed_loop_residual']:.1e}"),
            ("self-check", "passed" if c["passed"] else "FAILED: " + "; ".join(c["failures"])),
        ],
        caption="pamix redesign",
    )
    rows = []
    for k, name in enumerate(res.names):
        s = float(res.values[k] - res.delta[k])
        rows.append((name, s, float(res.delta[k]), float(res.values[k]), float(res.lower[k])))
    shown = rows[:max_rows]
    changes = _table(("variable", "before", "change", "after", "lower bound"), shown)
    more = (
        f"<p>… {len(rows) - max_rows} more variables (res.names, res.delta)</p>"
        if len(rows) > max_rows
        else ""
    )
    return f"<div>{summary}<br>{changes}{more}</div>"


def robustness_html(rep: Any) -> str:
    """Before and after, figure by figure, as the text table of the report."""
    lines = [ln for ln in rep.table().splitlines() if ln.strip()]
    head, body = lines[:2], lines[2:]
    return (
        f"<div><p>{html.escape(head[0])}</p>"
        f'<pre style="font-size:90%">{html.escape(chr(10).join([head[1], *body]))}</pre></div>'
    )


def model_html(model: Any) -> str:
    """A model's size, and for FE models its members (names, nodes, E, A) and node masses."""
    rows: list[tuple[Any, ...]] = [("type", type(model).__name__), ("repr", repr(model))]
    if hasattr(model, "natural_frequencies"):
        w = model.natural_frequencies()
        rows.append(("lowest ω (rad/s)", ", ".join(f"{x:.4g}" for x in w[:4])))
    out = _table(("", ""), rows, caption="pamix model")
    members = getattr(model, "members", None)
    if members is not None and hasattr(model, "member_label"):
        mrows = [
            (
                model.member_label(e),
                model.node_label(int(i)),
                model.node_label(int(j)),
                float(model.E[e]),
                float(model.A[e]),
            )
            for e, (i, j) in enumerate(members[:40])
        ]
        out += "<br>" + _table(("member", "node i", "node j", "E", "A"), mrows)
        nm = getattr(model, "node_masses", None)
        if nm is not None and np.any(nm):
            nrows = [
                (model.node_label(k), ", ".join(f"{x:.4g}" for x in nm[k]))
                for k in np.flatnonzero(np.any(nm != 0, axis=1))
            ]
            out += "<br>" + _table(("node", "fixed node mass (per DOF)"), nrows)
    return f"<div>{out}</div>"
