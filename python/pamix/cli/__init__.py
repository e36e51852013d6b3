"""Command line of pamix.

Commands:

* ``pamix examples`` — the paper's Examples 1–4, one compact table per example (paper vs
  the exact solver vs Algorithms 1 and 2); ``--verbose`` for every number,
  ``--export DIR`` writes the examples as model files instead.
* ``pamix redesign MODEL.toml`` — solve a model file (docs/model-files.md); ``--out``
  saves the result as JSON, ``--json`` prints it, ``--plot`` draws it.
* ``pamix show RESULT.json`` — print, check and draw a saved result.
* ``pamix scaling`` — size sweep of the large-scale exact redesign.

Exit status: 0 success; 1 a check failed (closed loop not kept, bounds violated, not
converged, degenerate optimum, numerical failure); 2 bad input (command line, model file,
unreadable or unwritable files).
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from typing import Any

import numpy as np

from ..errors import InfeasibleError, InputError, PamixError, SingularProblemError

EXIT_OK, EXIT_CHECK, EXIT_INPUT = 0, 1, 2

_EPILOG = (
    "exit status: 0 success, 1 a check failed (closed loop not kept, bounds, convergence, "
    "degenerate or numerical failure), 2 bad input (arguments, model file, files)"
)


def _vec(v: object) -> str:
    return np.array2string(
        np.asarray(v, dtype=float), precision=4, suppress_small=True, floatmode="fixed", sign=" "
    )


class _Out:
    """Printing that honours --quiet (nothing but errors) and --json (stdout is JSON only)."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.quiet = bool(getattr(args, "quiet", False))
        self.json = bool(getattr(args, "json", False))

    def __call__(self, *a: Any) -> None:
        if not (self.quiet or self.json):
            print(*a)

    @property
    def show_progress(self) -> bool | None:
        return True if self.quiet else None  # tqdm's disable: True never, None on a terminal


# --------------------------------------------------------------------------------------
# pamix examples
# --------------------------------------------------------------------------------------


def _cells(label: str, U0: Any, U: Any, red: Any, it: Any, check: str, extra: str) -> list[str]:
    return [
        label,
        U0 if isinstance(U0, str) else ("—" if U0 is None else f"{U0:.6g}"),
        "—" if U is None else f"{U:.5e}",
        "—" if red is None else f"{100 * red:.2f} %",
        "—" if it is None else str(it),
        check,
        extra,
    ]


def _table(rows: list[list[str]], last: str) -> str:
    """Aligned table: label left, numbers right, check and the last column left."""
    head = ["", "U0", "U", "reduction", "iter.", "check", last]
    allr = [head] + rows
    w = [max(len(r[i]) for r in allr) for i in range(len(head))]
    w[0], w[1] = max(w[0], 24), max(w[1], 23)  # the same columns in every example's table
    out = []
    for r in allr:
        cells = [r[0].ljust(w[0])] + [r[i].rjust(w[i]) for i in range(1, 5)]
        cells += [r[5].ljust(w[5]), r[6]]
        out.append("  " + "  ".join(cells).rstrip())
    return "\n".join(out)


def cmd_examples(args: argparse.Namespace) -> int:
    """Run the paper's Examples 1–4 with every method; one table per example."""
    if args.export:
        return _export(args)
    if args.verbose:
        return _examples_verbose(args)
    from ..examples import METHODS, paper_example
    from ..progress import bar

    out = _Out(args)
    methods = METHODS if args.method == "all" else (args.method,)
    failed: list[str] = []
    rows_json: list[dict[str, Any]] = []
    with bar(total=3 * len(methods) + 1, desc="examples", disable=out.show_progress) as pb:
        for n in (1, 2, 3):
            ex = paper_example(n)
            p = ex.paper
            printed = np.concatenate([p["dk"], p["dd"], p["dm"]])
            note = "" if ex.reproducible else "  (the printed data do not reproduce: --verbose)"
            out(f"\nExample {n}{note}")
            u0 = f"{p['U0']:.4g}" + (f" (printed {p['U0_printed']})" if "U0_printed" in p else "")
            rows = [_cells("paper", u0, p["U"], p["reduction"], None, "", "")]
            for method in methods:
                pb.set_postfix_str(f"Example {n} {method}")
                t0 = time.perf_counter()
                res = ex.run(method)
                dt = time.perf_counter() - t0
                rep = res.check(raise_on_failure=False)
                err = float(np.max(np.abs(res.delta - printed)))
                ok = "ok" if rep.ok else "FAILED"
                rows.append(
                    _cells(method, res.U0, res.U, res.reduction, res.iterations, ok, f"{err:.1e}")
                )
                rows_json.append(
                    {
                        "example": n,
                        "method": method,
                        "U0": res.U0,
                        "U": res.U,
                        "reduction": res.reduction,
                        "iterations": res.iterations,
                        "check": rep.ok,
                        "max_delta_error": err,
                        "seconds": dt,
                    }
                )
                if not rep.ok:
                    failed.append(f"Example {n} / {method}")
                    if not out.quiet:
                        print(str(rep), file=sys.stderr)
                pb.update(1)
            out(_table(rows, "max |Δ − Δ_paper|"))
        pb.set_postfix_str("Example 4")
        ok4, rows4 = _example4_table(args, out)
        rows_json += rows4
        pb.update(1)
    if not ok4:
        failed.append("Example 4")
    if out.json:
        print(json.dumps({"rows": rows_json, "ok": not failed}, indent=1))
    if failed:
        print("error: checks failed for " + ", ".join(failed), file=sys.stderr)
        return EXIT_CHECK
    out("\nall checks passed (pamix examples --verbose for the element changes and residuals)")
    return EXIT_OK


def _example4_table(args: argparse.Namespace, out: _Out) -> tuple[bool, list[dict[str, Any]]]:
    from ..example4 import PAPER, build, redesign_frame, run_example4

    png = None if args.plot.lower() == "none" else args.plot
    buf = io.StringIO()
    ok = run_example4(png=png, out=buf) == 0  # draws the figure; its text is --verbose's
    out("\nExample 4  (the frame's geometry is a documented guess: Figure 3 is missing)")
    db = np.asarray(PAPER["db"])
    paper_changes = "  ".join(f"Δb{i + 1} {db[i]:+.4f}" for i in np.flatnonzero(db))
    cells = [_cells("paper", PAPER["U0"], PAPER["U"], PAPER["reduction"], None, "", paper_changes)]
    rows: list[dict[str, Any]] = []
    for geometry in ("frame", "braced"):
        ex = build(geometry=geometry)
        for law in ("first-order", "exact"):
            r = redesign_frame(ex, law)
            good = r.mismatch <= 1e-9
            label = f"{law} law" + (" (braced)" if geometry == "braced" else "")
            changed = "  ".join(
                f"Δb{i + 1} {r.db[i]:+.4f}" for i in np.flatnonzero(np.abs(r.db) > 1e-6)
            )
            check = "ok" if good else "FAILED"
            cells.append(_cells(label, r.U0, r.U, r.reduction, r.iterations, check, changed))
            rows.append(
                {
                    "example": 4,
                    "method": label,
                    "U0": r.U0,
                    "U": r.U,
                    "reduction": r.reduction,
                    "iterations": r.iterations,
                    "check": bool(good),
                    "mismatch": r.mismatch,
                }
            )
    out(_table(cells, "changed members"))
    for line in buf.getvalue().splitlines():
        if line.startswith("figure:"):
            out(line)
    return ok, rows


def _examples_verbose(args: argparse.Namespace) -> int:
    """Every number of Examples 1–3 per method, then Example 4 in full."""
    from ..examples import METHODS, paper_example

    methods = METHODS if args.method == "all" else (args.method,)
    failed = []
    for n in (1, 2, 3):
        ex = paper_example(n)
        p = ex.paper
        print(f"=== Example {n} " + "=" * 60)
        if not ex.reproducible:
            print("note: " + ex.note)
        for method in methods:
            t0 = time.perf_counter()
            res = ex.run(method)
            dt = time.perf_counter() - t0
            rep = res.check(raise_on_failure=False)
            printed = np.concatenate([p["dk"], p["dd"], p["dm"]])
            err = float(np.max(np.abs(res.delta - printed)))
            u0_note = f"  (Example 1 prints {p['U0_printed']})" if "U0_printed" in p else ""
            print(
                f"--- method {method}: {res.status}, {res.iterations} iterations, "
                f"{dt * 1e3:.1f} ms — {res.message}"
            )
            print(f"    {'':10s}{'paper':>14s}{'pamix':>16s}")
            print(f"    {'U0':10s}{p['U0']:>14.4f}{res.U0:>16.6f}{u0_note}")
            print(f"    {'U':10s}{p['U']:>14.4e}{res.U:>16.6e}")
            print(
                f"    {'reduction':10s}{100 * p['reduction']:>13.1f}%{100 * res.reduction:>15.2f}%"
            )
            for name, pv, cv in (
                ("dk", p["dk"], res.dk),
                ("dd", p["dd"], res.dd),
                ("dm", p["dm"], res.dm),
            ):
                print(f"    {name} paper {_vec(pv)}")
                print(f"    {name} pamix {_vec(cv)}")
            print(
                f"    max |Δ − Δ_paper| = {err:.1e}   closed-loop residual "
                f"{res.closed_loop_residual:.1e}   KKT stationarity "
                f"{res.kkt['stationarity']:.1e}, min multiplier {res.kkt['min_multiplier']:.1e}"
            )
            print(f"    check: {'ok' if rep.ok else 'FAILED'}")
            if not rep.ok:
                print(str(rep))
                failed.append(f"Example {n} / {method}")
    if _example4(None if args.plot.lower() == "none" else args.plot) != 0:
        failed.append("Example 4")
    if failed:
        print("error: checks failed for " + ", ".join(failed), file=sys.stderr)
        return EXIT_CHECK
    print("all checks passed")
    return EXIT_OK


def _example4(png: str | None) -> int:
    """Example 4 (finite-element two-bay frame): runs after Examples 1-3; draws ``png``."""
    from ..example4 import run_example4

    return run_example4(png=png)


def _export(args: argparse.Namespace) -> int:
    from ..io.modelfile import export_examples

    out = _Out(args)
    paths = export_examples(args.export)
    if out.json:
        print(json.dumps({"exported": [str(p) for p in paths]}))
    out("wrote " + ", ".join(str(p) for p in paths))
    out(f"next: pamix redesign {paths[0]} --out result.json --plot result.png")
    return EXIT_OK


# --------------------------------------------------------------------------------------
# pamix redesign
# --------------------------------------------------------------------------------------


def cmd_redesign(args: argparse.Namespace) -> int:
    """Solve a model file; print, save and draw the result."""
    from ..io.modelfile import load_model
    from ..result import save_result, summary_dict

    out = _Out(args)
    mf = load_model(args.model)
    overrides = {} if args.method is None else {"method": args.method}
    t0 = time.perf_counter()
    res = mf.redesign(**overrides)
    seconds = time.perf_counter() - t0
    summary = summary_dict(res)
    ok = bool(summary["check"]["ok"])
    files: dict[str, str] = {}
    if args.out:
        save_result(res, args.out, model=mf.model)
        files["result"] = args.out
    if args.plot:
        _plot(res, args.plot, mf.model)
        files["plot"] = args.plot
    if args.plots:
        for i, path in enumerate(_plots(res, args.plots, mf.model)):
            files[f"picture {i + 1}"] = path
    robust = None
    if getattr(args, "robustness", False):
        from ..analysis.robustness import robustness_cli_report

        robust = robustness_cli_report(res)
    dynamic = res.ideal_controller.n_states > 0
    if out.json:
        doc = {"model": mf.path, "title": mf.title, **summary, "seconds": seconds, "files": files}
        if dynamic:
            doc["controller"] = {"states": res.ideal_controller.n_states, **res.effort()}
        if robust is not None:
            doc["robustness"] = robust
        print(json.dumps(doc, indent=1, allow_nan=False))
    out(f"{mf.title or mf.path}")
    out(res.summary())
    if dynamic:
        out(_effort_text(res))
    out(_changes_table(res))
    if robust is not None:
        out(robust)
    out(f"check: {'ok' if ok else 'FAILED'}  ({seconds:.3g} s)")
    if not ok and not out.quiet:
        print("\n".join(summary["check"]["failures"]), file=sys.stderr)
    for what, path in files.items():
        out(f"{what}: {path}")
    return EXIT_OK if ok else EXIT_CHECK


def _effort_text(res: Any) -> str:
    """Where the active power comes from: the controller states (Cc xc) and the direct
    feedback of the measurements (Dc y), before and after the redesign."""
    e = res.effort()
    n = res.ideal_controller.n_states
    lines = [f"  controller: {n} states (Ac, Bc kept; Cc, Dc redesigned)"]
    for tag, name in (("U0", "ideal"), ("U", "redesigned")):
        cross = e[tag] - e[f"{tag}_states"] - e[f"{tag}_measurements"]
        lines.append(
            f"    {name:10s} power {e[tag]:.6g} = states {e[f'{tag}_states']:.6g} + "
            f"measurements {e[f'{tag}_measurements']:.6g} + cross {cross:.3g}"
        )
    return "\n".join(lines)


def cmd_show(args: argparse.Namespace) -> int:
    """Print (and draw) a result saved by ``pamix redesign --out``; re-run its check."""
    from ..result import load_result, summary_dict

    out = _Out(args)
    res = load_result(args.result)
    summary = summary_dict(res)
    ok = bool(summary["check"]["ok"])
    pictures = []
    if args.plot:
        _plot(res, args.plot)
        pictures.append(args.plot)
    if args.plots:
        pictures += _plots(res, args.plots)
    if out.json:
        print(json.dumps({"result": args.result, **summary}, indent=1, allow_nan=False))
    out(res.summary())
    out(_changes_table(res))
    out(f"check: {'ok' if ok else 'FAILED'}")
    for path in pictures:
        out(f"picture: {path}")
    return EXIT_OK if ok else EXIT_CHECK


def _changes_table(res: Any) -> str:
    lines = [f"  {'variable':<10s}{'value':>12s}{'change':>13s}{'new value':>12s}{'bounds':>22s}"]
    # slacks relative to a scale in each variable's own units (unit-free)
    slack_lo, slack_hi = res.bound_slacks()
    rows = zip(res.names, res.s, res.delta, res.lower, res.upper, slack_lo, slack_hi)
    for name, s, d, lo, hi, sl, su in rows:
        v = s + d
        at = ""
        if abs(sl) <= 1e-7:
            at = "  at lower bound"
        elif abs(su) <= 1e-7:
            at = "  at upper bound"
        b = f"[{lo:.4g}, {hi:.4g}]"
        lines.append(f"  {name:<10s}{s:>12.5g}{d:>+13.5g}{v:>12.5g}{b:>22s}{at}")
    return "\n".join(lines)


def _pyplot(option: str, res: Any) -> Any:
    try:
        import matplotlib
    except ImportError:
        raise InputError(
            f"{option}: needs matplotlib (pip install 'pamix[plot]' or pip install matplotlib)"
        ) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _plot(res: Any, path: str, model: Any = None) -> None:
    plt = _pyplot("--plot", res)
    from ..plots import plot_overview

    fig = plot_overview(res, path, model=model)
    plt.close(fig)


def _plots(res: Any, directory: str, model: Any = None) -> list[str]:
    """The three pictures as DIR/changes.png, DIR/structure.png, DIR/response.png."""
    from pathlib import Path

    plt = _pyplot("--plots", res)
    from ..plots import plot_changes, plot_response, plot_structure

    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--plots: cannot create {directory!r} ({exc.strerror or exc})") from None
    written = []
    for name, draw in (
        ("changes", lambda: plot_changes(res).figure),
        ("structure", lambda: plot_structure(res, model=model).figure),
        ("response", lambda: plot_response(res)),
    ):
        try:
            fig = draw()
        except InputError as exc:  # e.g. a matrix model has no geometry to draw
            print(f"warning: --plots: {name}: {exc}", file=sys.stderr)
            continue
        path = d / f"{name}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        written.append(str(path))
    return written


# --------------------------------------------------------------------------------------
# pamix scaling
# --------------------------------------------------------------------------------------


def add_scaling_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``pamix scaling``: size sweep of the exact redesign at scale."""
    sc = sub.add_parser(
        "scaling",
        help="size sweep of the large-scale exact redesign: CSV, JSON and a log-log PNG",
        description="Size sweep of the exact redesign on generated structures: prints a "
        "table of seconds and resident memory per phase and writes STEM.csv, STEM.json and "
        "STEM.png (log-log, with fitted exponents). --model space-truss: 3-D aluminium space "
        "trusses in SI units as FE models (sizes = cells; 185 cells = 10,000 states); "
        "--model planar: planar truss towers as lumped models (sizes = BAYSxSTORIES).",
        epilog=_EPILOG,
    )
    sc.add_argument(
        "--model",
        choices=("planar", "space-truss"),
        default="planar",
        help="the family of generated problems (default planar)",
    )
    sc.add_argument(
        "--sizes",
        default=None,
        help="comma-separated sizes: BAYSxSTORIES for planar (default "
        f"{_SCALING_DEFAULTS['planar']}, up to 1,980 states), cells for space-truss (default "
        f"{_SCALING_DEFAULTS['space-truss']}: about 500 to 10,000 states)",
    )
    sc.add_argument("--out", default="scaling", help="output stem (writes STEM.csv/.json/.png)")
    sc.add_argument("--no-plot", action="store_true", help="skip the PNG (no matplotlib needed)")
    sc.add_argument(
        "--gemm",
        action="store_true",
        help="also time one numpy n x n matrix product per size and report the redesign's "
        "time as a multiple of it",
    )
    sc.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    sc.set_defaults(func=cmd_scaling)


_SCALING_DEFAULTS = {
    "planar": "2x2,3x4,4x8,6x12,8x20,10x30,10x45",
    "space-truss": "10,19,37,74,111,148,185",
}


def cmd_scaling(args: argparse.Namespace) -> int:
    """Run the sweep, print a table, write the files."""
    from ..studies.scaling import PHASES, sweep, write_outputs

    text = args.sizes or _SCALING_DEFAULTS[args.model]
    sizes: list[object]
    try:
        if args.model == "planar":
            sizes = [tuple(int(v) for v in s.lower().split("x")) for s in text.split(",")]
            if any(len(t) != 2 or min(t) < 1 for t in sizes):  # type: ignore[arg-type]
                raise ValueError
        else:
            sizes = [int(s) for s in text.split(",")]
            if any(c < 1 for c in sizes):  # type: ignore[operator]
                raise ValueError
    except ValueError:
        want = "e.g. 2x2,4x8" if args.model == "planar" else "cell counts, e.g. 19,37,74"
        raise InputError(f"--sizes: expected {want}, got {text!r}") from None
    rows = sweep(sizes, progress=not args.quiet, model=args.model, gemm=args.gemm)
    head = ["states", "terms", "d"] + [p[:8] for p in PHASES] + ["total", "peak MiB", "model MiB"]
    head += ["x GEMM"] if args.gemm else []
    print(" ".join(f"{h:>9}" for h in head))
    for r in rows:
        vals = [r["n_states"], r["n_terms"], r["null_dim"]] + [r[p] for p in PHASES]
        vals += [r["total"], max(r[f"{p}_mib"] for p in PHASES), r["before_mib"]]
        vals += [r["total_per_gemm"]] if args.gemm else []
        print(" ".join(f"{v:>9}" if isinstance(v, int) else f"{v:>9.3f}" for v in vals))
    title = (
        "pamix exact redesign at scale (planar truss towers, 3 point actuators)"
        if args.model == "planar"
        else "pamix exact redesign at scale (3-D SI space trusses, 9 collocated actuators)"
    )
    files = write_outputs(rows, args.out, plot=not args.no_plot, title=title)
    print("wrote " + ", ".join(files.values()))
    bad = [r for r in rows if not r["closed_loop_residual"] <= 1e-9]
    if bad:
        print("error: closed-loop check failed for some sizes", file=sys.stderr)
        return EXIT_CHECK
    return EXIT_OK


# --------------------------------------------------------------------------------------
# the parser
# --------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    from .._core import __version__
    from ..redesign import METHODS

    p = argparse.ArgumentParser(
        prog="pamix",
        description="Optimal mix of passive and active control in structures (Lu & Skelton): "
        "redesign a structure so that a given closed loop needs the least active power.",
        epilog=_EPILOG,
    )
    p.add_argument("--version", action="version", version=f"pamix {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    ex = sub.add_parser(
        "examples",
        help="run the paper's examples and compare with its numbers",
        description="Run the paper's Examples 1-3 with every method and Example 4 (FE frame); "
        "print one table per example: the paper's numbers, then each method's U0, U, "
        "reduction, iterations and check.",
        epilog=_EPILOG,
    )
    ex.add_argument(
        "--method",
        default="all",
        choices=["all", *METHODS],
        help="which solver (default: all three)",
    )
    ex.add_argument(
        "--plot",
        default="example4.png",
        metavar="PNG",
        help="where to draw Example 4's frame and redesign (default: example4.png; 'none' skips it)",
    )
    ex.add_argument(
        "-v", "--verbose", action="store_true", help="every element change, residual and note"
    )
    ex.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    ex.add_argument("--json", action="store_true", help="print the tables as JSON on stdout")
    ex.add_argument(
        "--export",
        metavar="DIR",
        help="write the examples as model files (example1.toml ... example4.toml) into DIR "
        "and stop",
    )
    ex.set_defaults(func=cmd_examples)

    rd = sub.add_parser(
        "redesign",
        help="redesign the structure of a model file (TOML) for least active power",
        description="Read a model file (docs/model-files.md; `pamix examples --export DIR` "
        "writes four), solve the redesign, print the changes and check the result.",
        epilog=_EPILOG,
    )
    rd.add_argument("model", metavar="MODEL.toml", help="the model file")
    rd.add_argument(
        "--method",
        choices=list(METHODS),
        help="solver (default: the file's [redesign] method, else exact)",
    )
    rd.add_argument("--out", metavar="RESULT.json", help="save the result (pamix.load_result)")
    rd.add_argument(
        "--json",
        action="store_true",
        help="print the result as JSON on stdout (U0, U, reduction, delta by name, converged, ...)",
    )
    rd.add_argument(
        "--plot",
        metavar="PNG",
        help="draw the changes, the structure and the impulse responses (needs matplotlib)",
    )
    rd.add_argument(
        "--plots",
        metavar="DIR",
        help="the three pictures as DIR/changes.png, DIR/structure.png, DIR/response.png",
    )
    rd.add_argument(
        "--robustness",
        action="store_true",
        help="also measure robustness before and after (gain margin, Monte-Carlo element "
        "errors, H2/H-inf; pamix.robustness, needs scipy)",
    )
    rd.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    rd.set_defaults(func=cmd_redesign)

    sh = sub.add_parser(
        "show",
        help="print, check and draw a result saved by `pamix redesign --out`",
        description="Load a result file (JSON), re-run its independent check, print the "
        "summary and the changes; --plot draws the three pictures.",
        epilog=_EPILOG,
    )
    sh.add_argument("result", metavar="RESULT.json", help="a file written by --out")
    sh.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    sh.add_argument("--plot", metavar="PNG", help="draw the pictures (needs matplotlib)")
    sh.add_argument("--plots", metavar="DIR", help="the three pictures as separate PNGs in DIR")
    sh.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    sh.set_defaults(func=cmd_show)
    add_scaling_parser(sub)
    from .sweep import add_parser as add_sweep_parser

    add_sweep_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``pamix``; returns the exit status: 0 ok; 1 a check failed or the solve
    failed numerically (or ran out of memory); 2 bad input (arguments, files, a problem with
    no unique solution); 130 interrupted. Every error is one ``error:`` line on stderr."""
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help / --version (0), a usage error (2)
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_INPUT
    try:
        return int(args.func(args))
    except (InputError, InfeasibleError, SingularProblemError) as exc:  # the problem posed
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except PamixError as exc:  # degenerate optimum, no convergence, numerical failure
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_CHECK
    except MemoryError as exc:  # the core's estimate before allocating, or a real shortage
        print(f"error: {exc or 'out of memory'}", file=sys.stderr)
        return EXIT_CHECK
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `pamix examples | head`: the reader left, nothing is wrong
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:  # a model, result or picture file that cannot be read or written
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
