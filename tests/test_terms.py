"""Elementary terms as sparse columns: the FE models hand them to the redesign without a
dense n_q × n_t array, and every path gives the numbers of the dense form."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
from pamix import InputError
from pamix.generators import space_truss
from pamix.models.base import TermColumns, as_term_columns, sum_terms


def _truss(cells: int = 4) -> pamix.fem.Truss:
    g = space_truss(cells)
    return pamix.fem.Truss(g.nodes, g.members, E=70e9, rho=2700.0, A=1e-4, fixed=g.fixed)


def test_fem_terms_are_sparse_and_rebuild_K_and_M():
    tr = _truss()
    et = tr.terms()
    cols = et.columns
    assert isinstance(cols, TermColumns) and cols.shape == (tr.n_dofs, et.n_terms)
    assert np.diff(cols.indptr).max() <= 6  # a bar touches at most two nodes × 3 directions
    dense = et.vectors
    assert dense.shape == cols.shape and np.count_nonzero(dense) == cols.nnz
    for kind, full in (("stiffness", tr.K), ("mass", tr.M)):
        rebuilt = et.matrix(kind)
        assert np.abs(rebuilt - full).max() <= 1e-12 * np.abs(full).max()
        sel = et.kind == kind
        ref = (dense[:, sel] * et.weights[sel]) @ dense[:, sel].T
        assert np.abs(rebuilt - ref).max() <= 1e-12 * np.abs(ref).max()


def test_weighted_sum_signs_and_selection():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((9, 20))
    A[rng.random(A.shape) < 0.7] = 0.0
    tc = TermColumns.from_dense(A)
    w = rng.standard_normal(20)  # negative weights too (a change of the terms)
    sel = rng.random(20) < 0.6
    ref = (A[:, sel] * w[sel]) @ A[:, sel].T
    assert np.abs(sum_terms(tc, w, sel) - ref).max() <= 1e-14 * np.abs(ref).max()
    assert np.array_equal(np.asarray(tc), A) and tc == TermColumns.from_dense(A)


def test_as_term_columns_accepts_scipy_sparse_without_densifying():
    sp = pytest.importorskip("scipy.sparse")
    A = np.array([[1.0, 0.0, 2.0], [0.0, 3.0, 0.0]])
    tc = as_term_columns(sp.csc_array(A), 2)
    assert isinstance(tc, TermColumns) and np.array_equal(tc.toarray(), A)
    with pytest.raises(InputError, match="terms: expected 3 rows"):
        as_term_columns(sp.csc_array(A), 3)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (([0, 1], [0], [np.inf], 2), "non-finite"),
        (([0, 2], [0], [1.0], 2), "indptr"),
        (([0, 1], [5], [1.0], 2), "outside"),
        (([0, 1], [0, 1], [1.0], 2), "indptr"),
    ],
)
def test_bad_sparse_columns_are_refused(args, match):
    with pytest.raises(InputError, match=match):
        TermColumns(*args)


def test_redesign_same_with_sparse_and_dense_terms():
    tr = _truss(3)
    sp = tr.design_space(variables="area")
    assert isinstance(sp.terms, TermColumns)
    prob = pamix.studies.scaling.space_truss_problem(3)
    res = pamix.redesign(**prob)
    # the generic entry with the same terms given dense
    from pamix.redesign import redesign_terms

    dense = redesign_terms(
        res._in.M, res._in.D, res._in.K, res._in.B, "full state", res._in.G,
        terms=np.asarray(res._in.terms), kinds=res._in.kinds, T=res._in.T, s=res._in.s,
        lower=res._in.lower, upper=res._in.upper,
    )  # fmt: skip
    assert np.array_equal(dense.delta, res.delta) and dense.U == res.U
    assert res.check()
