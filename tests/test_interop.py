"""python-control state-space systems of the ideal and redesigned closed loops."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
from pamix.examples import paper_example
from pamix.interop import closed_loop_matrices

control = pytest.importorskip("control")


@pytest.fixture(scope="module")
def res() -> pamix.RedesignResult:
    return paper_example(1).run()


def test_statespace_shapes_and_names(res: pamix.RedesignResult) -> None:
    new, ideal = res.statespace(), res.statespace("ideal")
    assert isinstance(new, control.StateSpace) and isinstance(ideal, control.StateSpace)
    assert (new.nstates, new.ninputs, new.noutputs) == (6, 3, 8)
    assert new.output_labels[-2:] == ["u1", "u2"] and new.input_labels == ["w1", "w2", "w3"]


def test_same_loop_same_states_different_effort(res: pamix.RedesignResult) -> None:
    new, ideal = res.statespace(), res.statespace("ideal")
    A0 = np.asarray(ideal.A)
    assert np.linalg.norm(np.asarray(new.A) - A0) <= 1e-12 * np.linalg.norm(A0)
    assert np.array_equal(np.asarray(new.B), np.asarray(ideal.B))
    # B = [0; M⁻¹] of the original structure (the redesign's X0 convention)
    M = res.plant("original").M
    assert np.allclose(np.asarray(ideal.B)[3:], np.linalg.inv(M))
    # the effort outputs differ: G H against Ga H
    C0, C1 = np.asarray(ideal.C), np.asarray(new.C)
    assert np.allclose(C0[6:], res.plant("original").G @ res.plant("original").H)
    assert np.allclose(C1[6:], res.Ga @ res.plant("original").H)
    # the power is the H2 norm² of the effort channel: U = trace(Ga H X Hᵀ Gaᵀ)
    from scipy.linalg import solve_continuous_lyapunov  # an independent Gramian

    for sys_, U in ((ideal, res.U0), (new, res.U)):
        A, B, C = (np.asarray(m) for m in (sys_.A, sys_.B, sys_.C))
        gram = solve_continuous_lyapunov(A, -B @ B.T)
        assert abs(np.trace(C[6:] @ gram @ C[6:].T) - U) <= 1e-9 * res.U0


def test_force_inputs_use_the_redesigned_mass(res: pamix.RedesignResult) -> None:
    _, B, _, _ = closed_loop_matrices(res, "redesigned", inputs="force")
    M2 = res.plant("redesigned").M
    assert np.allclose(B[3:], np.linalg.inv(M2))
    with pytest.raises(pamix.InputError, match="which"):
        res.statespace("other")
    with pytest.raises(pamix.InputError, match="inputs"):
        closed_loop_matrices(res, inputs="noise")
