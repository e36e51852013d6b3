"""Model files (pamix.modelfile): the shipped examples, every structure type, bad files."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import pamix
import pamix.control as pc
import pamix.fem as fem
from pamix import modelfile
from pamix.examples import paper_example
from pamix.interop import MatrixModel


@pytest.mark.parametrize("n", [1, 2, 3])
def test_shipped_lumped_examples_are_the_paper_data(n: int) -> None:
    kw = modelfile.load(modelfile.example_path(n))
    ex = paper_example(n)
    st, st0 = kw["model"], ex.structure
    for name in ("Bk", "k", "Bd", "d", "Bm", "m"):
        assert np.array_equal(getattr(st, name), getattr(st0, name)), name
    for name in ("B", "H", "G"):
        assert np.array_equal(kw[name], getattr(ex, name)), name
    # lower is a dict by name in the file; it resolves to the example's bounds
    lower = np.zeros(len(st.names))
    for key, v in kw["lower"].items():
        lower[st.names.index(key)] = v
    assert np.array_equal(lower, ex.lower)
    assert "D" not in kw and kw["method"] == "exact"
    res = pamix.redesign(kw.pop("model"), **kw)
    ref = ex.run()
    assert res.U == ref.U and np.array_equal(res.delta, ref.delta)


@pytest.fixture(scope="module")
def ex4_file() -> modelfile.ModelFile:
    return modelfile.load_model(modelfile.example_path(4))


def test_shipped_example4_is_example4_build(ex4_file: modelfile.ModelFile) -> None:
    from pamix.example4 import build

    kw = ex4_file.kwargs
    ex = build()
    assert isinstance(kw["model"], fem.Frame2D)
    for name in ("M", "K"):
        assert np.array_equal(getattr(kw["model"], name), getattr(ex.model, name)), name
    assert np.array_equal(kw["D"], ex.D)
    assert np.array_equal(kw["B"], ex.B) and np.array_equal(kw["H"], ex.H)
    assert np.allclose(kw["G"], ex.G, rtol=0, atol=1e-12 * np.abs(ex.G).max())
    assert kw["variables"] == "depth" and kw["law"] == "linear"
    assert ex4_file.controller["type"] == "ovc" and ex4_file.controller["result"].converged


def test_example4_file_redesign_matches_redesign_frame(ex4_file: modelfile.ModelFile) -> None:
    from pamix.example4 import build, redesign_frame

    ex = build()
    ref = redesign_frame(ex, "first-order")
    # redesign_frame passes X0 = [0; M⁻¹][0; M⁻¹]ᵀ computed in numpy: the same here is exact
    res = ex4_file.redesign(X0=ex.X0)
    assert res.check()
    assert abs(res.U - ref.U) <= 1e-12 * ref.U
    assert np.allclose(res.delta, ref.db, rtol=0, atol=1e-12)
    assert res.names[0] == "b1" and abs(res.delta[0]) > 1e-3
    # the core's own default X0 (same formula, other rounding) agrees to the conditioning
    res2 = ex4_file.redesign()
    assert abs(res2.U - ref.U) <= 1e-7 * ref.U
    assert np.allclose(res2.delta, ref.db, rtol=0, atol=1e-6)


def _write(tmp_path: Path, text: str, name: str = "m.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text).lstrip(), encoding="utf-8")
    return p


_TRUSS = """
    title = "a small truss with two sections"
    [structure]
    type = "truss"
    nodes = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 1.0]]
    members = [[0, 1, "chord"], [1, 2, "chord"], [3, 4, "chord"], [4, 5, "chord"],
               [0, 4, "brace"], [1, 5, "brace"], [1, 4, "post"], [2, 5, "post"]]
    E = 70.0
    rho = 2.7
    supports = [0, 3]
    [structure.sections.chord]
    A = 1.0
    [structure.sections.brace]
    A = 0.5
    [structure.sections.post]
    A = 0.8
    E = 100.0
    [damping]
    type = "modal"
    zeta = 0.02
    [actuators]
    at = [[1, "x"], [1, "y"], [4, "x"], [4, "y"]]
    [controller]
    type = "lqr"
    Q = {displacement = 100.0, velocity = 1.0}
    R = 0.01
    [bounds]
    lower = 0.1
    upper = {A1 = 2.0}
    [redesign]
    variables = "area"
"""


def test_truss_file_sections_lqr_and_redesign(tmp_path: Path) -> None:
    mf = modelfile.load_model(_write(tmp_path, _TRUSS))
    kw = mf.kwargs
    t = kw["model"]
    assert isinstance(t, fem.Truss)
    assert np.array_equal(t.A, [1, 1, 1, 1, 0.5, 0.5, 0.8, 0.8])
    assert np.array_equal(t.E, [70] * 6 + [100] * 2)
    # the same truss by hand, and the same LQR gain
    ref = fem.Truss(t.nodes, t.members, E=t.E, rho=2.7, A=t.A, fixed=[0, 3], mass="lumped")
    assert np.array_equal(ref.K, t.K) and np.array_equal(ref.M, t.M)
    D = ref.damping(0.02, method="modal")
    assert np.allclose(kw["D"], D, rtol=0, atol=1e-14 * np.abs(D).max())
    B = pamix.generators.point_actuators(ref, [(1, 0), (1, 1), (4, 0), (4, 1)])
    assert np.array_equal(kw["B"], B)
    A, Bs = pc.state_space(ref.M, D, ref.K, B)
    nq = ref.n_dofs
    K = pc.lqr(A, Bs, np.diag([100.0] * nq + [1.0] * nq), 0.01 * np.eye(4)).K
    assert np.allclose(kw["G"], -K, rtol=1e-9, atol=1e-12 * np.abs(K).max())
    res = mf.redesign()
    assert res.check()
    assert res.names == [f"A{i + 1}" for i in range(8)]
    assert np.all(res.values >= 0.1 - 1e-9) and res.values[0] <= 2.0 + 1e-9
    # an independent call of the generic entry gives the same optimum
    tr = ref.terms()
    direct = pamix.redesign_terms(
        ref.M,
        D,
        ref.K,
        B,
        np.eye(2 * nq),
        kw["G"],
        terms=tr.vectors,
        kinds=np.where(tr.kind == "mass", 2, 0),
        s=ref.A,
        T=ref.linking(variable="area"),
        lower=0.1,
        upper=np.r_[2.0, np.full(7, np.inf)],
    )
    assert abs(direct.U - res.U) <= 1e-10 * direct.U
    assert res.U < res.U0


def test_members_subset(tmp_path: Path) -> None:
    text = _TRUSS.replace('variables = "area"', 'variables = "area"\n    members = [4, 5]')
    sub = text.replace("upper = {A1 = 2.0}", "upper = {A5 = 2.0}")
    res = modelfile.load_model(_write(tmp_path, sub)).redesign()
    assert res.names == ["A5", "A6"] and res.check()
    # a bound on a member that may not change is refused, naming the key
    with pytest.raises(pamix.InputError, match=r"\[bounds\] upper: unknown design variable 'A1'"):
        modelfile.load(_write(tmp_path, text))


def _lumped_chain() -> pamix.LumpedStructure:
    Bk = np.array([[1.0, -1.0, 0.0], [0.0, 1.0, -1.0], [0.0, 0.0, 1.0]])
    return pamix.LumpedStructure(
        Bk=Bk, k=[3.0, 2.0, 1.0], Bd=Bk, d=[0.05, 0.04, 0.03], Bm=np.eye(3), m=[1.0, 1.5, 2.0]
    )


def test_matrix_model_equals_lumped_springs(tmp_path: Path) -> None:
    """Springs as MatrixModel elements ≡ the lumped structure with dampers/masses frozen."""
    import scipy.sparse as sp

    st = _lumped_chain()
    B = np.eye(3)[:, :2]  # forces on masses 1 and 2: springs 1 (ground–1) and 2 (1–2) may change
    A, Bs = pc.state_space(st.M, st.D, st.K, B)
    G = -pc.lqr(A, Bs, np.eye(6), np.eye(2)).K
    H = np.eye(6)
    vals = st.values
    fix = {n: v for n, v in zip(st.names, vals) if not n.startswith("k")}
    lo = {**{f"k{i + 1}": 0.2 * st.k[i] for i in range(3)}, **fix}
    ref = pamix.redesign(st, B=B, H=H, G=G, lower=lo, upper=fix)
    mm = MatrixModel(sp.csr_matrix(st.M), sp.csr_matrix(st.K), D=sp.csr_matrix(st.D))
    for i in range(3):
        b = st.Bk[:, i]
        mm.add_element(f"k{i + 1}", K=sp.csr_matrix(st.k[i] * np.outer(b, b)))
    res = modelfile._solve({"model": mm, "B": B, "H": H, "G": G, "lower": 0.2})
    assert res.check()
    assert ref.U < (1 - 1e-4) * ref.U0 and res.U0 == pytest.approx(ref.U0, rel=1e-12)
    assert abs(res.U - ref.U) <= 1e-9 * ref.U
    assert abs(res.delta[2]) < 1e-12 and abs(res.delta[0]) > 1e-3  # spring 3 cannot change
    assert np.allclose(res.delta * st.k, ref.dk, rtol=1e-7, atol=1e-10)
    # the same as a model file with the matrices in a .npz and elements by dofs
    np.savez(tmp_path / "chain.npz", M=st.M, K=st.K)
    els = "".join(
        f"""
        [[structure.elements]]
        name = "k{i + 1}"
        dofs = {np.flatnonzero(st.Bk[:, i]).tolist()}
        K = {(st.k[i] * np.outer(b, b))[np.ix_(nz, nz)].tolist()}
        """
        for i, b in enumerate(st.Bk.T)
        for nz in [np.flatnonzero(b)]
    )
    text = f"""
        [structure]
        type = "matrices"
        M = {{file = "chain.npz", key = "M"}}
        K = {{file = "chain.npz", key = "K"}}
        {els}
        [damping]
        type = "matrix"
        D = {st.D.tolist()}
        [actuators]
        coordinates = [0, 1]
        [controller]
        G = {G.tolist()}
        [bounds]
        lower = 0.2
    """
    mf = modelfile.load_model(_write(tmp_path, text))
    res2 = mf.redesign()
    assert abs(res2.U - ref.U) <= 1e-9 * ref.U and res2.names == ["k1", "k2", "k3"]


def test_matrix_model_rejects_bad_elements() -> None:
    mm = MatrixModel(np.eye(2), np.eye(2))
    with pytest.raises(pamix.InputError, match="positive semidefinite"):
        mm.add_element("bad", dofs=[0, 1], K=[[1.0, 2.0], [2.0, 1.0]])
    with pytest.raises(pamix.InputError, match="dofs must lie"):
        mm.add_element("far", dofs=[5], K=[[1.0]])
    mm.add_element("ok", dofs=[0], K=[[1.0]])
    with pytest.raises(pamix.InputError, match="twice"):
        mm.add_element("ok", dofs=[1], K=[[1.0]])
    with pytest.raises(pamix.InputError, match="M: must be positive definite"):
        MatrixModel(np.zeros((2, 2)), np.eye(2))


_EX1 = modelfile.example_path(1).read_text(encoding="utf-8")


def _line(text: str, start: str) -> int:
    return next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith(start))


@pytest.mark.parametrize(
    ("old", "new", "key", "msg"),
    [
        (
            "k = [2.0, 2.0, 4.0, 1.0, 3.0, 1.0]",
            "k = [2.0, 2.0, 4.0]",
            "[structure] k",
            "expected 6",
        ),
        (
            "k = [2.0, 2.0, 4.0, 1.0, 3.0, 1.0]",
            "k = [2.0, -2.0, 4.0, 1.0, 3.0, 1.0]",
            "[structure] k",
            ">= 0",
        ),
        ('type = "lumped"', 'type = "lumpy"', "[structure] type", "expected 'lumped'"),
        ('Bm = "identity"', 'Bm = "identity"\nkk = 1', "[structure] kk", "unknown key"),
        ("coordinates = [1, 2]", "coordinates = [1, 7]", "[actuators] coordinates", "coordinate 7"),
        ('type = "gain"', 'type = "pid"', "[controller] type", "expected 'gain'"),
        (
            "lower = { m3 = 5.0 }",
            "lower = { m9 = 5.0 }",
            "[bounds] lower",
            "unknown design variable 'm9'",
        ),
        ('method = "exact"', 'method = "newton"', "[redesign] method", "expected one of"),
        ("lower = { m3 = 5.0 }", "lower = [0.0, 1.0]", "[bounds] lower", "one value per design"),
        ('H = "full state"', "H = [[1.0, 0.0]]", "[sensors] H", "expected 6 columns"),
    ],
)
def test_bad_files_name_file_line_and_key(
    tmp_path: Path, old: str, new: str, key: str, msg: str
) -> None:
    assert old in _EX1
    text = _EX1.replace(old, new)
    p = _write(tmp_path, text, "bad.toml")
    with pytest.raises(pamix.InputError) as info:
        modelfile.load(p)
    err = str(info.value)
    line = _line(text, new.split("\n")[-1])
    assert err.startswith(f"{p}:{line}: {key}:"), err
    assert msg in err, err


def test_bad_gain_shape_names_G(tmp_path: Path) -> None:
    text = _EX1.replace("    [0.0845, 0.0062, -0.1701, -0.0454, -0.0393, -1.2739],\n", "")
    p = _write(tmp_path, text, "g.toml")
    with pytest.raises(pamix.InputError, match=r"g.toml:\d+: \[controller\] G: expected 2 rows"):
        modelfile.load(p)


def test_toml_syntax_error_has_the_line(tmp_path: Path) -> None:
    text = _EX1.replace("m = [4.0, 2.0, 10.0]", "m = [4.0, 2.0, 10.0")
    p = _write(tmp_path, text, "syntax.toml")
    with pytest.raises(pamix.InputError, match=r"syntax.toml:\d+: not valid TOML"):
        modelfile.load(p)


def test_missing_file_and_missing_table(tmp_path: Path) -> None:
    with pytest.raises(pamix.InputError, match="nothere.toml: cannot read"):
        modelfile.load(tmp_path / "nothere.toml")
    text = _EX1[: _EX1.index("[controller]")]
    with pytest.raises(
        pamix.InputError, match=r"\(top level\) controller: the table \[controller\] is missing"
    ):
        modelfile.load(_write(tmp_path, text))


def test_fe_errors(tmp_path: Path) -> None:
    bad_dir = _TRUSS.replace('at = [[1, "x"], [1, "y"], [4, "x"], [4, "y"]]', 'at = [[2, "rz"]]')
    with pytest.raises(pamix.InputError, match=r"\[actuators\] at: unknown direction 'rz'"):
        modelfile.load(_write(tmp_path, bad_dir))
    bad_member = _TRUSS.replace('[2, 5, "post"]]', '[2, 9, "post"]]')
    with pytest.raises(pamix.InputError, match="member 7 names node 9"):
        modelfile.load(_write(tmp_path, bad_member))
    bad_sec = _TRUSS.replace('[2, 5, "post"]]', '[2, 5, "pole"]]')
    with pytest.raises(pamix.InputError, match="section 'pole' is not defined"):
        modelfile.load(_write(tmp_path, bad_sec))
    no_damp = _TRUSS.replace('[damping]\n    type = "modal"\n    zeta = 0.02\n', "")
    with pytest.raises(pamix.InputError, match=r"need \[damping\]"):
        modelfile.load(_write(tmp_path, no_damp))
    partial = _TRUSS.replace(
        "[controller]", '[sensors]\n    at = [[2, "y", "velocity"]]\n    [controller]'
    )
    with pytest.raises(pamix.InputError, match=r"\[sensors\] H: an LQR controller is full-state"):
        modelfile.load(_write(tmp_path, partial))


def test_export_examples(tmp_path: Path) -> None:
    paths = modelfile.export_examples(tmp_path / "models")
    assert [p.name for p in paths] == modelfile.example_names()
    for n, p in enumerate(paths, start=1):
        assert p.read_text(encoding="utf-8") == modelfile.example_path(n).read_text(
            encoding="utf-8"
        )


def test_exact_section_law_from_the_file(ex4_file: modelfile.ModelFile) -> None:
    from pamix.example4 import build, redesign_frame

    res = ex4_file.redesign(law="exact")
    ref = redesign_frame(build(), "exact")
    assert res.check() and res.law == "exact"
    assert abs(res.reduction - ref.reduction) <= 1e-6
    assert np.allclose(res.delta, ref.db, rtol=0, atol=1e-6)
