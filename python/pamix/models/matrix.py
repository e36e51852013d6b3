r"""Models from any FE code: :class:`MatrixModel`, a structure given by its matrices.

M, K (dense or ``scipy.sparse``, e.g. exported from another FE code) and the element
matrices that may change. Element ``e`` contributes :math:`K_e` (and :math:`M_e`) to K (and
M); its design variable is a scale factor :math:`x_e` (currently 1):

.. math:: K(x) = K + \sum_e (x_e - 1) K_e, \qquad M(x) = M + \sum_e (x_e - 1) M_e ,

which is how a bar's area or a plate's thickness (for membrane action) acts. Each
:math:`K_e` is split into rank-one terms by its eigendecomposition, so the model offers the
same ``terms()`` / ``linking()`` / ``design_values()`` interface as :mod:`pamix.fem`.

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

from .._validate import as_matrix, as_vector
from ..errors import InputError
from .base import MASS, STIFFNESS, DesignSpace, ModalModel, TermColumns
from .fem import ElementaryTerms

__all__ = ["MatrixModel", "to_dense"]


def to_dense(name: str, a: Any, n: int | None = None) -> np.ndarray:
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


class MatrixModel(ModalModel):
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
        self._M = to_dense("M", M)
        n = self._M.shape[0]
        try:
            np.linalg.cholesky(self._M)
        except np.linalg.LinAlgError:
            raise InputError("M: must be positive definite") from None
        self._K = to_dense("K", K, n)
        self.D: np.ndarray | None = None if D is None else to_dense("D", D, n)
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
                full = to_dense(f"{name}.{kind[0].upper()}", mat, n)
                nz = np.flatnonzero(np.any(full != 0, axis=0))
                loc, idx = full[np.ix_(nz, nz)], nz
            else:
                loc = to_dense(f"{name}.{kind[0].upper()}", mat, idx.size)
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
            columns=TermColumns.from_dense(np.column_stack(self._vectors)),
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

    def design_space(
        self, D: Any = None, variables: str | None = None, members: Any = None, law: str = "linear"
    ) -> DesignSpace:
        """The redesign's view of this model: one scale factor per element in ``members``
        (0-based indices or names; default all); ``D`` defaults to the model's fixed damping,
        the lower bound to 0 (an element may disappear, not turn negative). The weights are
        linear in the scale factors, so ``law="exact"`` is the first-order law."""
        if variables not in (None, "scale"):
            raise InputError(f"variables: a MatrixModel offers 'scale', got {variables!r}")
        names = list(self.element_names)
        if members is None:
            idx = list(range(len(names)))
        else:
            idx = []
            for m in np.atleast_1d(np.asarray(members, dtype=object)):
                if isinstance(m, str):
                    if m not in names:
                        raise InputError(
                            f"members: unknown element {m!r} (known: {', '.join(names)})"
                        )
                    idx.append(names.index(m))
                elif isinstance(m, (int, np.integer)) and 0 <= int(m) < len(names):
                    idx.append(int(m))
                else:
                    raise InputError(
                        f"members: {m!r} is not an element index (0..{len(names) - 1})"
                    )
        tr = self.terms()
        kinds = np.array(
            [{"stiffness": STIFFNESS, "mass": MASS}[str(k)] for k in tr.kind], dtype=np.int64
        )
        n = self.n_dofs
        Dm = D if D is not None else (self.D if self.D is not None else np.zeros((n, n)))
        return DesignSpace(
            M=self.M,
            D=to_dense("D", Dm, n),
            K=self.K,
            terms=tr.columns,
            kinds=kinds,
            T=self.linking()[:, idx],
            s=self.design_values()[idx],
            names=[names[i] for i in idx],
        )

    @staticmethod
    def _variable(variable: str) -> None:
        if variable != "scale":
            raise InputError(f"variable: a MatrixModel offers 'scale', got {variable!r}")

    # -- records (result files) -----------------------------------------------------------
    def record(self) -> dict[str, Any]:
        """Everything that rebuilds this model (:meth:`from_record`), as arrays and lists."""
        d: dict[str, Any] = {"type": "matrices", "M": self.M, "K": self.K}
        d.update({"elements": list(self.element_names), "vectors": np.array(self._vectors)})
        d.update({"weights": np.array(self._weights), "kinds": list(self._kind)})
        d.update({"members": list(self._member)})
        if self.D is not None:
            d["D"] = np.asarray(self.D)
        return d

    @classmethod
    def from_record(cls, d: dict[str, Any]) -> MatrixModel:
        """The model of :meth:`record` (also reads the older keys ``_vectors`` ...)."""
        older = {
            "vectors": "_vectors",
            "weights": "_weights",
            "kinds": "_kind",
            "members": "_member",
        }

        def entry(key: str) -> Any:
            v = d.get(key, d.get(older[key]))
            if v is None:
                raise InputError(f"record: the matrix model lacks {key!r}")
            return v

        st = cls(d["M"], d["K"])
        st.element_names = list(d["elements"])
        st._vectors = [np.asarray(v) for v in entry("vectors")]
        st._weights = [float(w) for w in entry("weights")]
        st._kind = [str(k) for k in entry("kinds")]
        st._member = [int(m) for m in entry("members")]
        if d.get("D") is not None:
            st.D = d["D"]
        return st

    def _repr_html_(self) -> str:
        """What a notebook shows (:mod:`pamix.html`)."""
        from ..html import model_html

        return model_html(self)

    def __repr__(self) -> str:
        return f"MatrixModel({self.n_dofs} DOFs, {len(self.element_names)} elements)"
