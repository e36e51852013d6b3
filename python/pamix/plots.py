r"""Pictures of a redesign (needs matplotlib: ``pip install "pamix[plot]"``).

* :func:`plot_changes` — the change of every design variable as a bar, with the admissible
  range ``[lower − s, upper − s]`` from its bounds; bars at a bound are marked.
* :func:`plot_response` — impulse responses of the ideal and the redesigned closed loop
  overlaid (they coincide: that is what the redesign keeps) and the active effort
  :math:`u(t) = G H x(t)` of the original controller against :math:`u_a(t) = G_a H x(t)`.
* :func:`plot_structure` — the structure with its elements coloured by their change: FE
  models through their own ``plot()``, lumped structures as masses on a line with springs
  (arcs above) and dampers (arcs below).
* :func:`plot_overview` — the three in one figure (``pamix redesign --plot out.png``).

:func:`impulse_responses` returns the numbers behind :func:`plot_response`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .analysis.statespace import closed_loop_matrices
from .errors import InputError
from .models.base import member_variable_names
from .models.lumped import LumpedStructure

__all__ = [
    "plot_changes",
    "plot_response",
    "plot_structure",
    "plot_overview",
    "impulse_responses",
]


def _plt() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise ImportError(
            "pamix plots need matplotlib: pip install 'pamix[plot]' (or pip install matplotlib)"
        ) from None
    return plt


def _kinds(res: Any) -> np.ndarray:
    """Per design variable: 'k', 'd', 'm' for lumped structures, else 'member'."""
    st = getattr(res, "_original", None)
    if isinstance(st, LumpedStructure):
        nk, nd, nm = st.sizes
        return np.array(["k"] * nk + ["d"] * nd + ["m"] * nm)
    return np.array(["member"] * len(res.names))


_COL = {"k": "tab:blue", "d": "tab:orange", "m": "tab:green", "member": "tab:purple"}
_LAB = {"k": "springs Δk", "d": "dampers Δd", "m": "masses Δm", "member": "members"}


def plot_changes(res: Any, ax: Any = None, relative: bool = False) -> Any:
    """Bars of the changes Δ of the design variables against their bounds.

    Each bar is Δ_i; the grey band spans the admissible changes ``lower_i − s_i`` …
    ``upper_i − s_i`` (clipped to the plot where a bound is infinite); a black edge marks a
    variable that ends at a bound. ``relative=True`` divides by the current values s
    (variables with s = 0 keep their absolute change). Returns the axes.
    """
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(res.names) + 2), 4))
    s = np.asarray(res.s, dtype=float)
    scale = np.where((np.abs(s) > 0) & relative, np.abs(s), 1.0)
    d = np.asarray(res.delta) / scale
    lo = (np.asarray(res.lower) - s) / scale
    hi = (np.asarray(res.upper) - s) / scale
    x = np.arange(d.size)
    span = float(
        np.max(np.abs(np.concatenate([d, lo[np.isfinite(lo)], hi[np.isfinite(hi)]])), initial=0)
    )
    span = span or 1.0
    lo_c = np.where(np.isfinite(lo), lo, -1.15 * span)
    hi_c = np.where(np.isfinite(hi), hi, 1.15 * span)
    ax.bar(x, hi_c - lo_c, bottom=lo_c, width=0.8, color="0.88", zorder=0, label="admissible")
    tol = 1e-7 * np.maximum(
        1.0,
        np.abs(np.concatenate([lo, hi])[np.isfinite(np.concatenate([lo, hi]))]).max(initial=1.0),
    )
    at_bound = (np.isfinite(lo) & (np.abs(d - lo) <= tol)) | (
        np.isfinite(hi) & (np.abs(d - hi) <= tol)
    )
    kinds = _kinds(res)
    for kd in dict.fromkeys(kinds):
        sel = kinds == kd
        ax.bar(
            x[sel],
            d[sel],
            width=0.55,
            color=_COL[kd],
            edgecolor=np.where(at_bound[sel], "k", "none").tolist(),
            linewidth=1.5,
            label=_LAB[kd],
            zorder=2,
        )
    for xi, lv, hv in zip(x, lo, hi):
        for b in (lv, hv):
            if np.isfinite(b):
                ax.plot([xi - 0.4, xi + 0.4], [b, b], color="0.35", lw=1.2, zorder=1)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels(list(res.names), rotation=90 if d.size > 16 else 0)
    ax.set_ylabel("relative change Δ/s" if relative else "change Δ")
    ax.set_title(
        f"changes of the design variables (black edge: at a bound); "
        f"{100 * res.reduction:.2f} % less active power"
    )
    ax.set_ylim(-1.2 * span, 1.2 * span)
    ax.legend(loc="best", fontsize=8)
    return ax


def _expm(a: np.ndarray) -> np.ndarray:
    try:
        from scipy.linalg import expm

        return np.asarray(expm(a))
    except ImportError:  # no scipy: eigendecomposition (closed loops are diagonalisable)
        w, V = np.linalg.eig(a)
        return np.real(V @ np.diag(np.exp(w)) @ np.linalg.inv(V))


def _propagate(A: np.ndarray, x0: np.ndarray, tv: np.ndarray) -> np.ndarray:
    """x(t_k) = e^{A t_k} x0 on equally spaced times (exact steps e^{A Δt})."""
    Phi = _expm(A * float(tv[1] - tv[0]))
    x = np.empty((tv.size, A.shape[0]))
    x[0] = _expm(A * tv[0]) @ x0 if tv[0] != 0 else x0
    for k in range(1, tv.size):
        x[k] = Phi @ x[k - 1]
    return x


def impulse_responses(
    res: Any, t: Any = None, input: int | None = 0, n_points: int = 1500
) -> dict[str, np.ndarray]:
    r"""Impulse responses of the ideal and the redesigned closed loops.

    The impulse is a unit force at coordinate ``input`` (0-based; ``None``: at every
    coordinate at once), i.e. the initial state :math:`(0, M^{-1}e_i)` of the redesign's
    :math:`X_0` (see :func:`pamix.interop.closed_loop_matrices`). Both loops are propagated
    separately and exactly (:math:`x_{k+1} = e^{A\,\Delta t}x_k`).

    Returns a dict with ``t``, ``x_ideal``, ``x_redesigned`` (n_t × 2n_q), ``u`` (G H x of
    the ideal loop) and ``u_a`` (Ga H x of the redesigned loop), n_t × n_u each. With a
    dynamic controller ``u`` and ``u_a`` are Cc x_c + Dc H x, and ``u_states``,
    ``u_a_states`` their controller states' parts Cc x_c.
    ``t`` defaults to the time until the active effort u stays below 2 % of its peak
    (searched over 5 time constants of the slowest closed-loop mode, at most 60 periods of
    its slowest oscillation), plus 15 %.
    """
    A0, Bw, C0, _ = closed_loop_matrices(res, "ideal")
    A1, _, C1, _ = closed_loop_matrices(res, "redesigned")
    nq = Bw.shape[1]
    n2 = 2 * nq  # the effort rows of C follow the states x (a controller's x_c are extra)
    nu = res.inputs.B.shape[1]
    if input is None:
        x0 = Bw @ np.ones(nq)
    else:
        if isinstance(input, bool) or not 0 <= int(input) < nq:
            raise InputError(f"input: a coordinate 0..{nq - 1} or None, got {input!r}")
        x0 = Bw[:, int(input)]
    if t is None:
        lam = np.linalg.eigvals(A0)
        sigma = float(np.min(-lam.real))
        if not sigma > 0:
            raise InputError("impulse_responses: the ideal closed loop is not stable")
        t_end = 5.0 / sigma
        osc = np.abs(lam.imag[np.abs(lam.imag) > 1e-12 * np.abs(lam).max()])
        if osc.size:
            t_end = min(t_end, 60 * 2 * np.pi / float(osc.min()))
        tv = np.linspace(0.0, t_end, n_points)
        x_probe = _propagate(A0, x0, tv)
        # the active effort is what the picture compares: show it until it has died out
        # (below 2 % of its peak; a lightly damped mode the controller leaves alone may ring on)
        env = np.abs(x_probe @ C0[n2 : n2 + nu].T).max(axis=1)
        if not env.max() > 0:
            env = np.abs(x_probe[:, :nq]).max(axis=1)
        above = np.flatnonzero(env > 0.02 * env.max())
        t_cut = float(tv[min(int(above[-1] * 1.15) + 1, tv.size - 1)]) if above.size else t_end
        tv = np.linspace(0.0, t_cut, n_points)
    else:
        tv = np.asarray(t, dtype=float)
        if tv.ndim != 1 or tv.size < 2 or np.any(np.diff(tv) <= 0):
            raise InputError("t: an increasing 1-D array of at least two times")
        if not np.allclose(np.diff(tv), tv[1] - tv[0], rtol=1e-9, atol=0):
            raise InputError("t: times must be equally spaced")
    out = {}
    for key, A in (("ideal", A0), ("redesigned", A1)):
        out[key] = _propagate(A, x0, tv)
    r = {
        "t": tv,
        "x_ideal": out["ideal"][:, :n2],
        "x_redesigned": out["redesigned"][:, :n2],
        "u": out["ideal"] @ C0[n2 : n2 + nu].T,
        "u_a": out["redesigned"] @ C1[n2 : n2 + nu].T,
    }
    if A0.shape[0] > n2:  # a dynamic controller: the controller states' part Cc x_c
        r["u_states"] = out["ideal"] @ C0[n2 + nu :].T
        r["u_a_states"] = out["redesigned"] @ C1[n2 + nu :].T
    return r


def plot_response(
    res: Any, fig: Any = None, t: Any = None, input: int | None = 0, max_states: int = 6
) -> Any:
    """Impulse responses of the ideal (solid) and redesigned (dashed) loops, and the effort.

    Top: displacements q_i(t) of the ``max_states`` coordinates that move most. Bottom: the
    active effort u(t) = G H x(t) of the original controller (solid) and u_a(t) = Ga H x(t)
    after redesign (dashed). ``input`` as in :func:`impulse_responses`. Returns the figure.
    """
    plt = _plt()
    r = impulse_responses(res, t=t, input=input)
    if fig is None:
        fig = plt.figure(figsize=(8, 6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    _draw_response(res, r, ax1, ax2, max_states)
    return fig


def _draw_response(res: Any, r: dict[str, np.ndarray], ax1: Any, ax2: Any, max_states: int) -> None:
    nq = r["x_ideal"].shape[1] // 2
    peak = np.abs(r["x_ideal"][:, :nq]).max(axis=0)
    show = np.argsort(-peak)[:max_states]
    cyc = [f"C{i}" for i in range(10)]
    for k, i in enumerate(sorted(show)):
        c = cyc[k % 10]
        ax1.plot(r["t"], r["x_ideal"][:, i], "-", color=c, lw=1.8, label=f"q{i + 1} ideal")
        ax1.plot(r["t"], r["x_redesigned"][:, i], "--", color="k", lw=0.9)
    ax1.plot([], [], "--", color="k", lw=0.9, label="redesigned (dashed)")
    scale = float(np.abs(r["x_ideal"]).max()) or 1.0
    diff = float(np.abs(r["x_ideal"] - r["x_redesigned"]).max()) / scale
    ax1.set_ylabel("displacement q(t)")
    ax1.set_title(
        f"impulse response: ideal and redesigned loops coincide (max rel. diff {diff:.1e})"
    )
    ax1.legend(fontsize=7, ncol=2, loc="upper right")
    dyn = "u_a_states" in r
    ideal_lab, new_lab = ("Cc x_c + Dc y", "Cc' x_c + Dc' y") if dyn else ("G H x", "Ga H x")
    for j in range(r["u"].shape[1]):
        c = cyc[j % 10]
        ax2.plot(
            r["t"], r["u"][:, j], "-", color=c, lw=1.8, label=f"u{j + 1} = ({ideal_lab}){j + 1}"
        )
        ax2.plot(
            r["t"],
            r["u_a"][:, j],
            "--",
            color=c,
            lw=1.4,
            label=f"u{j + 1} after redesign ({new_lab})",
        )
    if "u_a_states" in r:  # the controller states' effort Cc' x_c after the redesign
        for j in range(r["u_a_states"].shape[1]):
            ax2.plot(
                r["t"],
                r["u_a_states"][:, j],
                ":",
                color=cyc[j % 10],
                lw=1.2,
                label=f"u{j + 1}: controller states' part (Cc' x_c)",
            )
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_xlabel("time t")
    ax2.set_ylabel("active effort")
    ax2.set_title(f"active effort: U0 = {res.U0:.4g} → U = {res.U:.4g}")
    ax2.legend(fontsize=7, ncol=2, loc="upper right")


def _member_changes(res: Any, model: Any) -> np.ndarray:
    """Change of every member of an FE model (0 for members that were not design variables)."""
    nm = np.asarray(model.members).shape[0]
    for var in ("depth", "area"):
        full = member_variable_names(model, var)
        if set(res.names) <= set(full):
            out = np.zeros(nm)
            for name, dv in zip(res.names, res.delta):
                out[full.index(name)] = dv
            return out
    if len(res.names) == nm:
        return np.asarray(res.delta, dtype=float)
    raise InputError(
        f"model: cannot match the result's variables ({', '.join(res.names[:4])}, ...) to "
        f"the model's {nm} members"
    )


def plot_structure(res: Any, model: Any = None, ax: Any = None) -> Any:
    """The structure with its elements coloured by their change; returns the axes.

    ``model`` defaults to the structure the result was computed for. FE models
    (:class:`pamix.fem.Truss`, :class:`pamix.fem.Frame2D`) are drawn by their ``plot()``
    with the members' changes; lumped structures as masses (squares, coloured by Δm/m) on a
    line, springs as arcs above and dampers as arcs below (coloured by Δ/value; ground links
    go down to the hatched ground line).
    """
    plt = _plt()
    model = model if model is not None else getattr(res, "_original", None)
    if model is None:
        raise InputError("model: the result does not carry its structure; pass model=...")
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 5))
    if isinstance(model, LumpedStructure):
        _draw_lumped(res, model, ax)
        return ax
    if not hasattr(model, "plot") or not hasattr(model, "members"):
        raise InputError(
            f"model: a {type(model).__name__} has no geometry to draw (use plot_changes)"
        )
    vals = _member_changes(res, model)
    vals = np.where(np.abs(vals) <= 1e-12 * max(1.0, float(np.abs(vals).max())), 0.0, vals)
    unit = "Δb" if any(n.startswith("b") for n in res.names) else "ΔA"
    model.plot(ax=ax, values=vals, label=f"{unit} (change of the member variable)")
    ax.set_title(f"members coloured by their change ({100 * res.reduction:.2f} % less power)")
    return ax


def _draw_lumped(res: Any, st: Any, ax: Any) -> None:
    from matplotlib import colors
    from matplotlib.patches import Arc, Rectangle

    plt = _plt()
    nk, nd, nm = st.sizes
    s = np.asarray(res.s, dtype=float)
    rel = np.where(s > 0, np.asarray(res.delta) / np.where(s > 0, s, 1.0), np.sign(res.delta))
    vmax = max(1.0, float(np.abs(rel).max(initial=0.0)))
    norm = colors.TwoSlopeNorm(vmin=-vmax, vcenter=0.0, vmax=vmax)
    cm = plt.get_cmap("coolwarm")
    nq = st.n_q
    xs = np.arange(nq, dtype=float) * 2.0
    ground = -0.45 - (0.8 + 0.5 * (nq - 1)) - 0.6
    ax.plot([xs[0] - 1.5, xs[-1] + 1.5], [ground, ground], "k-", lw=2)
    for xg in np.linspace(xs[0] - 1.5, xs[-1] + 1.5, 4 * nq + 4):
        ax.plot([xg, xg - 0.2], [ground, ground - 0.25], "k-", lw=0.8)

    def link(cols: np.ndarray, base: int, up: bool, dashed: bool, label: str) -> None:
        for j in range(cols.shape[1]):
            nz = np.flatnonzero(np.abs(cols[:, j]) > 1e-12)
            c = cm(norm(rel[base + j]))
            ls = "--" if dashed else "-"
            name = f"{label}{j + 1}"
            if nz.size == 1:
                i = int(nz[0])
                off = -0.3 if not dashed else 0.3
                ax.plot([xs[i] + off, xs[i] + off], [-0.45, ground], ls, color=c, lw=3)
                ax.text(
                    xs[i] + off,
                    0.5 * (ground - 0.45),
                    name,
                    fontsize=7,
                    ha="center",
                    bbox={"boxstyle": "round", "fc": "w", "alpha": 0.7},
                )
            else:
                a, b = int(nz.min()), int(nz.max())
                w = xs[b] - xs[a]
                h = 0.8 + 0.5 * (b - a)
                y0 = 0.45 if up else -0.45
                arc = Arc(
                    ((xs[a] + xs[b]) / 2, y0),
                    w,
                    2 * h,
                    theta1=0 if up else 180,
                    theta2=180 if up else 360,
                    color=c,
                    lw=3,
                    ls=ls,
                )
                ax.add_patch(arc)
                for i in nz[1:-1]:  # an element joining more than two coordinates
                    ax.plot([xs[i], xs[i]], [y0, y0 + (0.35 if up else -0.35)], ls, color=c, lw=2)
                ym = y0 + (h if up else -h)
                ax.text(
                    (xs[a] + xs[b]) / 2,
                    ym,
                    name,
                    fontsize=7,
                    ha="center",
                    va="center",
                    bbox={"boxstyle": "round", "fc": "w", "alpha": 0.7},
                )

    link(st.Bk, 0, True, False, "k")
    link(st.Bd, nk, False, True, "d")
    for j in range(nm):
        nz = np.flatnonzero(np.abs(st.Bm[:, j]) > 1e-12)
        for i in nz:
            ax.add_patch(
                Rectangle(
                    (xs[i] - 0.45, -0.45),
                    0.9,
                    0.9,
                    fc=cm(norm(rel[nk + nd + j])),
                    ec="k",
                    lw=1.2,
                    zorder=3,
                )
            )
            ax.text(xs[i], 0.0, f"m{j + 1}", ha="center", va="center", fontsize=8, zorder=4)
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cm)
    ax.figure.colorbar(sm, ax=ax, label="relative change Δ/value")
    ax.plot([], [], "-", color="0.4", lw=3, label="spring (above)")
    ax.plot([], [], "--", color="0.4", lw=3, label="damper (below)")
    ax.legend(fontsize=7, loc="upper right")
    top = 0.45 + 0.8 + 0.5 * (nq - 1) + 0.4
    ax.set_xlim(xs[0] - 1.8, xs[-1] + 1.8)
    ax.set_ylim(min(ground - 0.5, -0.45 - 0.8 - 0.5 * (nq - 1) - 0.4), top)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"elements coloured by their change ({100 * res.reduction:.2f} % less power)")


def plot_overview(
    res: Any,
    path: str | Path | None = None,
    model: Any = None,
    input: int | None = 0,
    dpi: int = 110,
) -> Any:
    """The three pictures in one figure; saved to ``path`` (PNG, PDF, SVG…) when given.

    Top left: :func:`plot_changes`; top right: :func:`plot_structure` (skipped for models
    without geometry); bottom: :func:`plot_response`. Returns the figure.
    """
    plt = _plt()
    fig = plt.figure(figsize=(14, 10), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[1, 1.1])
    axl, axr = top.subplots(1, 2)
    plot_changes(res, ax=axl)
    try:
        plot_structure(res, model=model, ax=axr)
    except InputError as exc:
        axr.axis("off")
        axr.text(0.5, 0.5, str(exc), ha="center", va="center", wrap=True)
    ax1, ax2 = bottom.subplots(2, 1, sharex=True)
    _draw_response(res, impulse_responses(res, input=input), ax1, ax2, 6)
    if path is not None:
        try:
            fig.savefig(str(path), dpi=dpi)
        except OSError as exc:
            raise InputError(
                f"--plot: cannot write {str(path)!r} ({exc.strerror or exc})"
            ) from None
    return fig
