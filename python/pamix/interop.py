r"""Interoperability: models from any FE code, and redesign results as python-control systems.

* :class:`MatrixModel` — a structure given by its matrices (M, K, dense or ``scipy.sparse``,
  e.g. exported from another FE code) and the element matrices that may change. Element
  ``e`` contributes :math:`K_e` (and :math:`M_e`) to K (and M); its design variable is a
  scale factor :math:`x_e` (currently 1):

  .. math:: K(x) = K + \sum_e (x_e - 1) K_e, \qquad M(x) = M + \sum_e (x_e - 1) M_e ,

  which is how a bar's area or a plate's thickness (for membrane action) acts. Each
  :math:`K_e` is split into rank-one terms by its eigendecomposition, so the model offers the
  same ``terms()`` / ``linking()`` / ``design_values()`` interface as :mod:`pamix.fem`.
* :func:`statespace` — the ideal or the redesigned closed loop as a ``control.StateSpace``.

Examples
--------
>>> import numpy as np, scipy.sparse as sp
>>> from pamix.interop import MatrixModel
>>> K = sp.csr_matrix(np.array([[2.0, -1.0], [-1.0, 1.0]]))
>>> mm = MatrixModel(M=sp.identity(2), K=K)
>>> mm.add_element("spring1", dofs=[0], K=[[1.0]])
>>> mm.add_element("spring2", dofs=[0, 1], K=[[1.0, -1.0], [-1.0, 1.0]])
>>> mm.terms().n_terms, mm.element_names
(2, ['spring1', 'spring2'])
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._validate import as_matrix, as_vector
from .errors import InputError
from .fem import ElementaryTerms, _Model

__all__ = ["MatrixModel", "redesign_matrix", "statespace", "closed_loop_matrices"]


def _to_dense(name: str, a: Any, n: int | None = None) -> np.ndarray:
    if hasattr(a, "toarray"):  # scipy.sparse matrix or array
        a = a.toarray()
    m = as_matrix(name, a)
    if m.shape[0] != m.shape[1]:
        raise InputError(f"{name}: must be square, found shape {m.shape}")
    if n is not None and m.shape[0] != n:
        raise InputError(f"{name}: expected shape ({n}, {n}), found {m.shape}")
    scale = max(float(np.abs(m).max(initial=0.0)), 1e-300)
    if np.abs(m - m.T).max(initial=0.0) > 1e-10 * scale:
        raise InputError(f"{name}: must be symmetric")
    return 0.5 * (m + m.T)


class MatrixModel:
    r"""A structure given by matrices: M, K (dense or scipy.sparse), optional fixed D, and
    the element matrices that the redesign may scale.

    Parameters
    ----------
    M : (n_q, n_q) array_like or scipy.sparse
        Mass matrix, symmetric positive definite.
    K : (n_q, n_q) array_like or scipy.sparse
        Stiffness matrix (symmetric), including every element's contribution.
    D : (n_q, n_q) array_like or scipy.sparse, optional
        Damping that does not change with the design (default zero).

    Notes
    -----
    Design variable ``e`` (named by :meth:`add_element`) is the scale factor of element
    e's matrices, currently 1 (``design_values()``); a lower bound 0 removes the element.
    ``terms()`` splits every element matrix into rank-one terms :math:`w_t a_t a_t^T`
    (eigenvectors with eigenvalues above 1e-12 of the largest); ``linking()`` is
    :math:`T_{te} = w_t` for the terms of element e (exact: the weights are linear in x).
    """

    _dir_names: tuple[str, ...] = ()

    def __init__(self, M: Any, K: Any, D: Any = None) -> None:
        self._M = _to_dense("M", M)
        n = self._M.shape[0]
        try:
            np.linalg.cholesky(self._M)
        except np.linalg.LinAlgError:
            raise InputError("M: must be positive definite") from None
        self._K = _to_dense("K", K, n)
        self.D: np.ndarray | None = None if D is None else _to_dense("D", D, n)
        self._vectors: list[np.ndarray] = []
        self._weights: list[float] = []
        self._kind: list[str] = []
        self._member: list[int] = []
        self.element_names: list[str] = []
        self._freq: np.ndarray | None = None
        self._modes: np.ndarray | None = None

    @property
    def M(self) -> np.ndarray:
        """Mass matrix (dense)."""
        return self._M

    @property
    def K(self) -> np.ndarray:
        """Stiffness matrix (dense)."""
        return self._K

    @property
    def n_dofs(self) -> int:
        return int(self._M.shape[0])

    def add_element(self, name: str, dofs: Any = None, K: Any = None, M: Any = None) -> MatrixModel:
        """Declare an element whose matrices scale with one design variable.

        Parameters
        ----------
        name : str
            Name of the design variable (used by bounds, e.g. ``lower = {bar3 = 0.5}``).
        dofs : list of int, optional
            The element's coordinates (0-based rows of M and K); then ``K``/``M`` are the
            small element matrices. Without ``dofs`` they are full n_q × n_q matrices
            (dense or scipy.sparse).
        K, M : array_like or scipy.sparse, optional
            The element's stiffness and mass contributions (symmetric positive semidefinite),
            at least one of them.

        Returns
        -------
        MatrixModel
            The model itself, so that calls chain.
        """
        if not isinstance(name, str) or not name:
            raise InputError("name: an element needs a non-empty name")
        if name in self.element_names:
            raise InputError(f"name: element {name!r} is declared twice")
        if K is None and M is None:
            raise InputError(f"{name}: give K, M or both")
        n = self.n_dofs
        if dofs is not None:
            idx = np.asarray(dofs)
            if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
                raise InputError(f"{name}: dofs must be a list of 0-based integer indices")
            if idx.min() < 0 or idx.max() >= n:
                raise InputError(f"{name}: dofs must lie in 0..{n - 1}, found {idx.tolist()}")
            if len(set(idx.tolist())) != idx.size:
                raise InputError(f"{name}: dofs repeat an index")
        e = len(self.element_names)
        new: list[tuple[np.ndarray, float, str]] = []
        for kind, mat in (("stiffness", K), ("mass", M)):
            if mat is None:
                continue
            if dofs is None:
                full = _to_dense(f"{name}.{kind[0].upper()}", mat, n)
                nz = np.flatnonzero(np.any(full != 0, axis=0))
                loc, idx = full[np.ix_(nz, nz)], nz
            else:
                loc = _to_dense(f"{name}.{kind[0].upper()}", mat, idx.size)
            lam, V = np.linalg.eigh(loc) if loc.size else (np.zeros(0), np.zeros((0, 0)))
            top = float(np.abs(lam).max(initial=0.0))
            if top == 0.0:
                raise InputError(f"{name}: the element's {kind} matrix is zero")
            if lam.min() < -1e-10 * top:
                raise InputError(
                    f"{name}: the element's {kind} matrix is not positive semidefinite "
                    f"(eigenvalue {lam.min():.3e}, largest {top:.3e})"
                )
            for j in np.flatnonzero(lam > 1e-12 * top):
                a = np.zeros(n)
                a[idx] = V[:, j]
                new.append((a, float(lam[j]), kind))
        for a, w, kind in new:
            self._vectors.append(a)
            self._weights.append(w)
            self._kind.append(kind)
            self._member.append(e)
        self.element_names.append(name)
        return self

    # same interface as pamix.fem models ------------------------------------------------
    def terms(self) -> ElementaryTerms:
        """The rank-one split of the element matrices (see :class:`pamix.fem.ElementaryTerms`)."""
        if not self._vectors:
            raise InputError("elements: the model declares no element that may change")
        return ElementaryTerms(
            vectors=np.column_stack(self._vectors),
            weights=np.array(self._weights),
            kind=np.array(self._kind),
            member=np.array(self._member, dtype=np.int64),
            prop=np.array(["A"] * len(self._weights)),
        )

    def design_values(self, variable: str = "scale") -> np.ndarray:
        """Current design variables: 1 (the scale factor) per element."""
        self._variable(variable)
        return np.ones(len(self.element_names))

    def linking(self, x: Any | None = None, variable: str = "scale") -> np.ndarray:
        """Linking matrix T (n_terms × n_elements): ∂w/∂x, exact (w is linear in x)."""
        self._variable(variable)
        if x is not None:
            as_vector("x", x, len(self.element_names))
        tr = self.terms()
        T = np.zeros((tr.n_terms, len(self.element_names)))
        T[np.arange(tr.n_terms), tr.member] = tr.weights
        return T

    def term_weights(self, x: Any, variable: str = "scale") -> np.ndarray:
        """Term weights for element scale factors ``x``."""
        self._variable(variable)
        xv = as_vector("x", x, len(self.element_names))
        tr = self.terms()
        return tr.weights * xv[tr.member]

    @staticmethod
    def _variable(variable: str) -> None:
        if variable != "scale":
            raise InputError(f"variable: a MatrixModel offers 'scale', got {variable!r}")

    # modal quantities and damping, as for pamix.fem models
    _eig = _Model._eig
    natural_frequencies = _Model.natural_frequencies
    mode_shapes = _Model.mode_shapes
    damping = _Model.damping
    damping_ratios = _Model.damping_ratios

    def _repr_html_(self) -> str:
        """What a notebook shows (:mod:`pamix.html`)."""
        from .html import model_html

        return model_html(self)

    def __repr__(self) -> str:
        return f"MatrixModel({self.n_dofs} DOFs, {len(self.element_names)} elements)"


def redesign_matrix(
    model: MatrixModel,
    B: Any,
    H: Any,
    G: Any,
    lower: Any = None,
    upper: Any = None,
    R: Any = None,
    X0: Any = None,
    method: str = "exact",
    D: Any = None,
    variables: str | None = None,
    members: Any = None,
    law: str = "linear",
    **options: Any,
) -> Any:
    """:func:`pamix.redesign` for a :class:`MatrixModel`: one scale factor per element.

    The arguments are those of :func:`pamix.redesign`; ``members`` selects elements (0-based
    indices or names), ``D`` defaults to the model's fixed damping, ``lower`` to 0 (an
    element may disappear, not turn negative). The weights are linear in the scale
    factors, so ``law="linear"`` is exact.
    """
    from .redesign import redesign_terms

    if variables not in (None, "scale"):
        raise InputError(f"variables: a MatrixModel offers 'scale', got {variables!r}")
    if law not in ("linear", "exact"):
        raise InputError(f"law: expected 'linear' or 'exact', got {law!r}")
    names = list(model.element_names)
    if members is None:
        idx = list(range(len(names)))
    else:
        idx = []
        for m in np.atleast_1d(np.asarray(members, dtype=object)):
            if isinstance(m, str):
                if m not in names:
                    raise InputError(f"members: unknown element {m!r} (known: {', '.join(names)})")
                idx.append(names.index(m))
            elif isinstance(m, (int, np.integer)) and 0 <= int(m) < len(names):
                idx.append(int(m))
            else:
                raise InputError(f"members: {m!r} is not an element index (0..{len(names) - 1})")
    tr = model.terms()
    kinds = np.array([{"stiffness": 0, "mass": 2}[str(k)] for k in tr.kind], dtype=np.int64)
    n = model.n_dofs
    Dm = D if D is not None else (model.D if model.D is not None else np.zeros((n, n)))
    return redesign_terms(
        model.M,
        _to_dense("D", Dm, n),
        model.K,
        B,
        H,
        G,
        terms=tr.vectors,
        kinds=kinds,
        s=model.design_values()[idx],
        T=model.linking()[:, idx],
        lower=0.0 if lower is None else lower,
        upper=upper,
        R=R,
        X0=X0,
        method=method,
        names=[names[i] for i in idx],
        _structure=model,
        **options,
    )


# --------------------------------------------------------------------------------------
# python-control
# --------------------------------------------------------------------------------------


def closed_loop_matrices(
    res: Any, which: str = "redesigned", inputs: str = "impulse"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""(A, B, C, D) of the ideal or the redesigned closed loop of a redesign result.

    State :math:`x = (q, \dot q)`; ``A`` is :math:`A_{cl} = [0, I; -M^{-1}K, -M^{-1}D] +
    [0; M^{-1}B_u] G H` (ideal: the given structure and G; redesigned: M', D', K' and Ga).

    Inputs ``w`` (one per coordinate):

    * ``inputs="impulse"`` (default): :math:`B_w = [0; M^{-1}]` with the **original** M for
      both loops. A unit impulse in :math:`w_i` starts the state at
      :math:`(0, M^{-1}e_i)`, the initial conditions behind the redesign's
      :math:`X_0 = B_w B_w^T` (DESIGN.md §2), so both loops have identical responses.
    * ``inputs="force"``: :math:`B_w = [0; M_\star^{-1}]` with the mass matrix of that loop
      (M' for the redesigned one): physical forces at the coordinates of that structure.

    Outputs: the states x, then the active control effort :math:`u = G H x` (ideal) or
    :math:`u_a = G_a H x` (redesigned); ``D`` is zero.
    """
    if which in ("ideal", "original"):
        p = res.plant("original")
    elif which == "redesigned":
        p = res.plant("redesigned")
    else:
        raise InputError(f"which: must be 'redesigned' or 'ideal', got {which!r}")
    if inputs not in ("impulse", "force"):
        raise InputError(f"inputs: must be 'impulse' or 'force', got {inputs!r}")
    n = p.M.shape[0]
    Minv = np.linalg.inv(p.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ p.K, -Minv @ p.D]])
    A = A + np.vstack([np.zeros((n, p.B.shape[1])), Minv @ p.B]) @ p.G @ p.H
    Mw = res.plant("original").M if inputs == "impulse" else p.M
    Bw = np.vstack([np.zeros((n, n)), np.linalg.inv(Mw)])
    C = np.vstack([np.eye(2 * n), p.G @ p.H])
    Dm = np.zeros((C.shape[0], n))
    return A, Bw, C, Dm


def statespace(res: Any, which: str = "redesigned", inputs: str = "impulse") -> Any:
    r"""The ideal (``which="ideal"``) or redesigned (default) closed loop as a
    ``control.StateSpace`` (needs python-control: ``pip install control``).

    Inputs ``w1..wn`` are disturbances at the coordinates, outputs ``q1..qn, v1..vn`` (the
    state) then ``u1..um`` (the active effort G H x, or Ga H x after redesign); see
    :func:`closed_loop_matrices` for ``inputs``. The two systems have the same A matrix and,
    with the default ``inputs="impulse"``, the same state responses; only the effort
    outputs differ.

    Examples
    --------
    >>> import pamix
    >>> from pamix.interop import statespace
    >>> ex = pamix.examples.paper_example(1)
    >>> res = ex.run()
    >>> sys_new, sys_ideal = statespace(res), statespace(res, "ideal")
    >>> sys_new.ninputs, sys_new.noutputs, sys_new.nstates
    (3, 8, 6)
    """
    try:
        import control
    except ImportError:
        raise ImportError(
            "statespace() needs python-control: pip install control (or pamix[control])"
        ) from None
    A, B, C, D = closed_loop_matrices(res, which, inputs)
    n = A.shape[0] // 2
    m = C.shape[0] - 2 * n
    names = {
        "inputs": [f"w{i + 1}" for i in range(n)],
        "outputs": [f"q{i + 1}" for i in range(n)]
        + [f"v{i + 1}" for i in range(n)]
        + [f"u{i + 1}" for i in range(m)],
        "states": [f"q{i + 1}" for i in range(n)] + [f"v{i + 1}" for i in range(n)],
    }
    try:
        return control.ss(A, B, C, D, name=f"{which} closed loop", **names)
    except TypeError:  # python-control < 0.9.1: no signal names
        return control.ss(A, B, C, D)
