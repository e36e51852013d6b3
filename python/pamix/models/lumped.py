r"""Lumped structures: springs, dampers and masses with their connectivity (the paper's
setting, Eqs. 10–15)."""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector
from ..errors import InputError
from .base import DAMPING, MASS, STIFFNESS, DesignSpace

__all__ = ["LumpedStructure"]


class LumpedStructure:
    r"""Springs, dampers and masses with their connectivity (paper Eqs. 10–15).

    :math:`K = B_k \operatorname{diag}(k) B_k^T`, :math:`D = B_d \operatorname{diag}(d) B_d^T`,
    :math:`M = B_m \operatorname{diag}(m) B_m^T`.

    Parameters
    ----------
    Bk, Bd, Bm : (n_q, n_k), (n_q, n_d), (n_q, n_m) array_like
        Connectivity matrices: column i says which coordinates element i joins.
    k, d, m : array_like
        Element values (spring stiffnesses, damper coefficients, masses), all >= 0;
        M must be positive definite.

    Examples
    --------
    >>> import numpy as np, pamix
    >>> s = pamix.LumpedStructure(Bk=[[1.0, -1.0], [0.0, 1.0]], k=[2.0, 1.0],
    ...                           Bd=[[1.0], [0.0]], d=[0.1], Bm=np.eye(2), m=[1.0, 2.0])
    >>> s.K
    array([[ 3., -1.],
           [-1.,  1.]])
    """

    def __init__(self, Bk: object, k: object, Bd: object, d: object, Bm: object, m: object) -> None:
        bk = as_matrix("Bk", Bk)
        nq = bk.shape[0]
        bd = as_matrix("Bd", Bd)
        bm = as_matrix("Bm", Bm)
        for name, b in (("Bd", bd), ("Bm", bm)):
            if b.shape[0] != nq:
                raise InputError(
                    f"{name}: expected {nq} rows (the coordinates of Bk), found {b.shape[0]}"
                )
        if nq == 0:
            raise InputError("Bk: the structure has no coordinates")
        kv = as_vector("k", k, bk.shape[1])
        dv = as_vector("d", d, bd.shape[1])
        mv = as_vector("m", m, bm.shape[1])
        for name, v in (("k", kv), ("d", dv), ("m", mv)):
            neg = np.flatnonzero(v < 0)
            if neg.size:
                i = int(neg[0])
                raise InputError(f"{name}: element values must be >= 0, but {name}{i + 1} = {v[i]}")
        self._Bk, self._Bd, self._Bm = bk, bd, bm
        self._k, self._d, self._m = kv, dv, mv
        for name, sym, b, v in (
            ("k", "K = Bk", bk, kv),
            ("d", "D = Bd", bd, dv),
            ("m", "M = Bm", bm, mv),
        ):
            with np.errstate(over="ignore", invalid="ignore"):
                bad = not np.all(np.isfinite((b * v) @ b.T))
            if bad:
                raise InputError(
                    f"{name}: the element values overflow the assembled matrix {sym} "
                    f"diag({name}) {sym[-2:]}ᵀ (largest {name} = {float(np.max(v)):.3e}; "
                    "the entries exceed the float64 range): rescale the units"
                )
        M = self.M
        floor = 1e-13 * max(np.abs(M).max(), 1e-300)
        diag = np.diag(M)
        if np.count_nonzero(M) == np.count_nonzero(diag):
            # point masses on their own coordinates: M is diagonal, its diagonal is its spectrum
            ok = bool(diag.min() > floor)
        else:
            try:
                ok = bool(np.linalg.eigvalsh(M).min() > floor)
            except np.linalg.LinAlgError:
                ok = False
        if not ok:
            raise InputError(
                "m: the masses give a mass matrix M = Bm diag(m) Bmᵀ that is not positive "
                "definite (every coordinate needs mass)"
            )

    # connectivity and values -------------------------------------------------------
    @property
    def Bk(self) -> np.ndarray:
        return self._Bk.copy()

    @property
    def Bd(self) -> np.ndarray:
        return self._Bd.copy()

    @property
    def Bm(self) -> np.ndarray:
        return self._Bm.copy()

    @property
    def k(self) -> np.ndarray:
        return self._k.copy()

    @property
    def d(self) -> np.ndarray:
        return self._d.copy()

    @property
    def m(self) -> np.ndarray:
        return self._m.copy()

    @property
    def n_q(self) -> int:
        """Number of coordinates."""
        return int(self._Bk.shape[0])

    @property
    def sizes(self) -> tuple[int, int, int]:
        """(n_k, n_d, n_m): numbers of springs, dampers, masses."""
        return (self._Bk.shape[1], self._Bd.shape[1], self._Bm.shape[1])

    # assembled matrices -------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """Stiffness matrix Bk diag(k) Bkᵀ."""
        return (self._Bk * self._k) @ self._Bk.T

    @property
    def D(self) -> np.ndarray:
        """Damping matrix Bd diag(d) Bdᵀ."""
        return (self._Bd * self._d) @ self._Bd.T

    @property
    def M(self) -> np.ndarray:
        """Mass matrix Bm diag(m) Bmᵀ."""
        return (self._Bm * self._m) @ self._Bm.T

    # the generic description --------------------------------------------------------
    @property
    def values(self) -> np.ndarray:
        """All element values ordered (k, d, m)."""
        return np.concatenate([self._k, self._d, self._m])

    @property
    def terms(self) -> np.ndarray:
        """Elementary terms [Bk Bd Bm] (n_q × (n_k+n_d+n_m))."""
        return np.hstack([self._Bk, self._Bd, self._Bm])

    @property
    def kinds(self) -> np.ndarray:
        """Kind of each term: 0 stiffness, 1 damping, 2 mass."""
        nk, nd, nm = self.sizes
        return np.concatenate(
            [np.full(nk, STIFFNESS), np.full(nd, DAMPING), np.full(nm, MASS)]
        ).astype(np.int64)

    @property
    def names(self) -> list[str]:
        """Element names k1.., d1.., m1.. in the order of :attr:`values`."""
        nk, nd, nm = self.sizes
        return (
            [f"k{i + 1}" for i in range(nk)]
            + [f"d{i + 1}" for i in range(nd)]
            + [f"m{i + 1}" for i in range(nm)]
        )

    def design_space(
        self,
        D: object = None,
        variables: object = None,
        members: object = None,
        law: str = "linear",
    ) -> DesignSpace:
        """The redesign's view of this structure: every spring, damper and mass is a design
        variable (k, d, m order), each its own term (T = I). ``D``, ``variables``,
        ``members`` and ``law="exact"`` are for finite-element models and refused here."""
        for name, v in (("D", D), ("variables", variables), ("members", members)):
            if v is not None:
                raise InputError(
                    f"{name}: only for finite-element models (a LumpedStructure's design "
                    "variables are its springs, dampers and masses)"
                )
        if law != "linear":
            raise InputError("law: 'exact' is for finite-element section laws")
        return DesignSpace(
            self.M, self.D, self.K, self.terms, self.kinds, None, self.values, self.names
        )

    def with_changes(self, delta: object) -> LumpedStructure:
        """A new structure with element values ``values + delta`` (ordered k, d, m).

        Tiny negative values from rounding (``>= -1e-12`` times the largest value) are
        clipped to zero; larger ones raise :class:`InputError`.
        """
        n = sum(self.sizes)
        dv = as_vector("delta", delta, n)
        v = self.values + dv
        tiny = 1e-12 * max(1.0, float(np.abs(self.values).max()))
        v = np.where((v < 0) & (v >= -tiny), 0.0, v)
        nk, nd, _ = self.sizes
        return LumpedStructure(self._Bk, v[:nk], self._Bd, v[nk : nk + nd], self._Bm, v[nk + nd :])

    # -- what a redesign result asks its model (see models/base.py, "the model protocol") --
    def redesigned(self, delta: object) -> LumpedStructure | None:
        """The structure after the change ``delta`` (k, d, m order), or None when the values
        leave the physical range by more than rounding (a non-converged iterate)."""
        dv = as_vector("delta", delta, sum(self.sizes))
        v = self.values + dv
        if not np.all(v >= -1e-12 * np.abs(self.values).max()):
            return None
        return self.with_changes(dv)

    def change_parts(self, delta: object) -> dict[str, np.ndarray]:
        """The change split by element type: ``{"dk": Δk, "dd": Δd, "dm": Δm}``."""
        nk, nd, nm = self.sizes
        dv = as_vector("delta", delta, nk + nd + nm)
        return {"dk": dv[:nk], "dd": dv[nk : nk + nd], "dm": dv[nk + nd :]}

    def matrices_after(self, values: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M', D', K') assembled from element values (k, d, m order) through Bm, Bd, Bk —
        not through the redesign's terms, so that a check of the result is independent."""
        nk, nd, nm = self.sizes
        v = as_vector("values", values, nk + nd + nm)
        return (
            (self._Bm * v[nk + nd :]) @ self._Bm.T,
            (self._Bd * v[nk : nk + nd]) @ self._Bd.T,
            (self._Bk * v[:nk]) @ self._Bk.T,
        )

    def _repr_html_(self) -> str:
        """What a notebook shows (:mod:`pamix.html`)."""
        from ..html import model_html

        return model_html(self)

    def __repr__(self) -> str:
        nk, nd, nm = self.sizes
        return (
            f"LumpedStructure(n_q={self.n_q}, springs={nk}, dampers={nd}, masses={nm}, "
            f"k={_fmt(self._k)}, d={_fmt(self._d)}, m={_fmt(self._m)})"
        )


def _fmt(v: np.ndarray, n: int = 6) -> str:
    v = np.asarray(v)
    s = ", ".join(f"{x:.4g}" for x in v[:n])
    return f"[{s}{', ...' if v.size > n else ''}]"
