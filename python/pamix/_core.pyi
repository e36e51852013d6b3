"""Type stubs of the Rust extension ``pamix._core`` (rust/src/python.rs).

Checked against the built module by ``python -m mypy.stubtest pamix._core`` (CI); the public,
documented API is the Python layer (pamix.redesign, pamix.lyap, pamix.fem, pamix.control).
Every function raises ``ValueError`` (pamix.InputError and friends) on bad input and
``RuntimeError`` subclasses on numerical failure.
"""

from typing import Any, final

import numpy as np
from numpy.typing import NDArray

_F = NDArray[np.float64]
_I = NDArray[np.int64]

__all__ = [
    "__version__",
    "lyap",
    "LyapunovSolver",
    "lyap_residual",
    "schur",
    "redesign_terms",
    "redesign_defaults",
    "RedesignOutput",
    "Status",
    "LyapInfo",
    "REDESIGN_METHODS",
    "REDESIGN_OPTIONS",
    "SUBSPACE_STRATEGIES",
    "PRODUCTS_STRATEGIES",
    "STATUSES",
    "assemble_power_qp",
    "fem_truss",
    "fem_frame2d",
    "care",
    "eigenvalues",
    "stability_interval",
    "stability_interval_w",
    "element_flags",
    "gain_flags",
]

__version__: str
REDESIGN_METHODS: list[str]
REDESIGN_OPTIONS: list[str]
SUBSPACE_STRATEGIES: list[str]
PRODUCTS_STRATEGIES: list[str]
STATUSES: list[str]

@final
class LyapInfo:
    """The quality and timings of a Lyapunov solve (getters, and a read-only mapping)."""

    @property
    def residual(self) -> float: ...
    @property
    def digits(self) -> float: ...
    @property
    def condition(self) -> float: ...
    @property
    def separation(self) -> float: ...
    @property
    def refined(self) -> bool: ...
    @property
    def max_re_eig(self) -> float: ...
    def __getitem__(self, key: str, /) -> Any: ...
    def __len__(self) -> int: ...
    def __contains__(self, key: str, /) -> bool: ...
    def __iter__(self) -> Any: ...
    def keys(self) -> list[str]: ...
    def items(self) -> list[tuple[str, Any]]: ...
    def values(self) -> list[Any]: ...
    def get(self, key: str, default: Any = None) -> Any: ...

@final
class Status:
    """How a redesign ended (the core's status)."""

    Optimal: Status
    NotConverged: Status
    FailedCheck: Status
    Degenerate: Status
    @property
    def value(self) -> str: ...
    def __int__(self) -> int: ...

@final
class RedesignOutput:
    """The outcome of the redesign pipeline, read through getters."""

    FIELDS: list[str]
    @property
    def law_iterations(self) -> int: ...
    @property
    def method(self) -> str: ...
    @property
    def status(self) -> Status: ...
    @property
    def g(self) -> _F: ...
    @property
    def w(self) -> _F: ...
    @property
    def U0(self) -> float: ...
    @property
    def U(self) -> float: ...
    @property
    def U_qp(self) -> float: ...
    @property
    def Ga(self) -> _F: ...
    @property
    def Cc(self) -> _F | None: ...
    @property
    def ctrl_scale(self) -> _F: ...
    @property
    def lyapunov(self) -> str: ...
    @property
    def lyap_condition(self) -> float | None: ...
    @property
    def lyap_digits(self) -> float | None: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def message(self) -> str: ...
    @property
    def history(self) -> _F: ...
    @property
    def null_dim(self) -> int: ...
    @property
    def largest_null(self) -> float: ...
    @property
    def smallest_kept(self) -> float: ...
    @property
    def rank_tol(self) -> float: ...
    @property
    def rank_gap(self) -> float: ...
    @property
    def subspace(self) -> str: ...
    @property
    def subspace_iterations(self) -> int: ...
    @property
    def products(self) -> str: ...
    @property
    def basis(self) -> _F: ...
    @property
    def movable(self) -> list[bool]: ...
    @property
    def kkt(self) -> dict[str, Any]: ...
    @property
    def checks(self) -> dict[str, Any]: ...
    @property
    def closed_loop_residual(self) -> float: ...
    @property
    def mass_min_eig(self) -> float: ...
    @property
    def degenerate(self) -> bool: ...
    @property
    def degenerate_reason(self) -> str: ...
    @property
    def X(self) -> _F: ...
    @property
    def P(self) -> _F | None: ...
    @property
    def q(self) -> _F | None: ...
    @property
    def EtE(self) -> _F | None: ...
    @property
    def scales(self) -> dict[str, Any]: ...
    @property
    def timings(self) -> dict[str, float]: ...

def lyap(a: _F, q: _F, full_output: bool = False, refine: bool | None = None) -> Any:
    """X solving A X + X Aᵀ + Q = 0 (Bartels–Stewart on faer); (X, info) with full_output."""

@final
class LyapunovSolver:
    """The real Schur form of one A, for many Lyapunov right-hand sides."""

    def __new__(cls, a: _F) -> LyapunovSolver: ...
    @property
    def n(self) -> int: ...
    @property
    def max_re_eig(self) -> float: ...
    def solve(self, q: _F, full_output: bool = False) -> Any: ...

def schur(a: _F) -> tuple[_F, _F, dict[str, float]]:
    """(T, Z, times): real Schur form A = Z T Zᵀ (pamix's multishift QR)."""

def lyap_residual(a: _F, x: _F, q: _F) -> float:
    """‖AX + XAᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F)."""

def redesign_defaults() -> dict[str, Any]:
    """The default redesign options (method, rank_tol, max_iter, alpha, eps, printed, ...)."""

def redesign_terms(
    m: _F,
    d: _F,
    k: _F,
    b: _F,
    h: _F | None,
    g: _F,
    n_q: int,
    terms_ptr: _I,
    terms_idx: _I,
    terms_val: _F,
    kinds: _I,
    t_rows: _I,
    t_cols: _I,
    t_vals: _F,
    n_vars: int,
    identity: bool,
    s: _F,
    lower: _F,
    upper: _F,
    r: _F | None = None,
    x0: _F | None = None,
    names: list[str] | None = None,
    method: str = "exact",
    rank_tol: float | None = None,
    max_iter: int | None = None,
    alpha: float | None = None,
    eps: float | None = None,
    printed: bool | None = None,
    rho0: float | None = None,
    rho_max: float | None = None,
    check_stability: bool | None = None,
    subspace: str | None = None,
    products: str | None = None,
    check_tol: float | None = None,
    accept_failed: bool | None = None,
    law_member: _I | None = None,
    law_power: _F | None = None,
    law_w0: _F | None = None,
    law_x0: _F | None = None,
    law_vars: _I | None = None,
    law_max_iter: int = 30,
    x_ideal: _F | None = None,
    controller: tuple[_F, _F, _F] | None = None,
    con_a: _F | None = None,
    con_lower: _F | None = None,
    con_upper: _F | None = None,
    con_names: list[str] | None = None,
) -> RedesignOutput:
    """The redesign pipeline over elementary terms (with ``law_*``: the exact section law by
    re-linearisation); the output behind pamix.RedesignResult."""

def assemble_power_qp(ahat: _F, lam: _F, y: _F, r: _F, g: _F) -> tuple[_F, _F, float]:
    """(P, q, U0) of the Hadamard assembly P = (ÂᵀRÂ) ∘ (Λ Y Λᵀ)."""

def fem_truss(
    nodes: _F,
    members: _I,
    e: _F,
    rho: _F,
    a: _F,
    fixed: _I,
    consistent: NDArray[np.bool_],
    node_mass: _F,
) -> dict[str, Any]:
    """Truss element matrices, assembly and rank-one terms (see pamix.fem.Truss)."""

def fem_frame2d(
    nodes: _F,
    members: _I,
    e: _F,
    rho: _F,
    a: _F,
    inertia: _F,
    fixed: _I,
    consistent: NDArray[np.bool_],
    node_mass: _F,
) -> dict[str, Any]:
    """Plane frame element matrices, assembly and rank-one terms (see pamix.fem.Frame2D)."""

def care(
    a: _F,
    b: _F,
    q: _F,
    r: _F,
    k0: _F | None,
    tol: float,
    max_iter: int,
    sign: bool = True,
) -> tuple[_F, _F, int, int, float, float, str, bool]:
    """(P, K, iterations, sign_iterations, residual, step, start, certified) of the CARE;
    ``certified``: P proves A − BK stable with Re λ ≤ −1e-8 ρ (a Lyapunov certificate)."""

def eigenvalues(a: _F) -> NDArray[np.complex128]:
    """Eigenvalues of A without eigenvectors (diagonal balancing, the core's Hessenberg form and QR)."""

def stability_interval(a: _F, b: _F, c: _F, kappa_max: float) -> tuple[float, float, int, int]:
    """(κ_lo, κ_hi, frequencies, checks): the gain interval of A + κ B C by the loop transfer."""

def stability_interval_w(a: _F, w: _F, kappa_max: float) -> tuple[float, float, int, int]:
    """``stability_interval`` of A + κ W, W factored by its singular value decomposition."""

def element_flags(
    vectors: _F,
    kinds: _I,
    groups: _I,
    m_fix: _F,
    d_fix: _F,
    k_fix: _F,
    w: _F,
    xi: _F,
    errors: _F,
    bgh: _F,
    clip: bool,
) -> NDArray[np.bool_]:
    """Unstable flags (levels × samples) of element-error samples."""

def gain_flags(a_open: _F, mb: _F, g: _F, h: _F, xg: _F, errors: _F) -> NDArray[np.bool_]:
    """Unstable flags (levels × samples) of gain-error samples (xg: samples × m·p)."""
