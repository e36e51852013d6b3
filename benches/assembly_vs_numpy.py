"""Hadamard assembly of the redesign QP: pamix (Rust, faer) vs the same products in numpy.

    P = (ÂᵀRÂ) ∘ (Λ Y Λᵀ),   q_t = (ÂᵀRG · ΛY)_tt,   U0 = trace(R G Y Gᵀ)

(paper Lemma 3, Eqs. 42–43) for n_t = 3,000 parameters and n_x = 2,000
states (H = I, so n_z = 2,000), n_u = 6 actuators. numpy does it the obvious way: two GEMMs
(Λ Y, then (ΛY) Λᵀ) and a Hadamard product. Inputs are random but structurally valid; Y is
a random SPD matrix (no Lyapunov solve at this size). Both run in this process, on the same
arrays, best of ``--repeat`` runs each; pamix's time includes copying the arrays in and out.

Two inputs: "dense" (every row of Λ random dense) and "structured" (a chain: one third
stiffness terms, one third damping terms — each row of Λ = l_tᵀ H⁺ has two nonzeros, as for
springs and dampers between neighbouring coordinates — and one third mass terms, whose rows
a_tᵀ M⁻¹(BGH − [K D]) are dense). numpy does dense GEMMs on both; pamix skips the zeros of
the sparse rows.

    python benches/assembly_vs_numpy.py [--nt 3000] [--nx 2000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from pamix import _core


def numpy_assembly(Ahat, Lam, Y, R, G):  # noqa: ANN001, ANN201
    LY = Lam @ Y
    P = (Ahat.T @ R @ Ahat) * (LY @ Lam.T)
    q = np.einsum("ij,ij->i", Ahat.T @ (R @ G), LY)
    U0 = float(np.einsum("ij,ij->", R @ G, G @ Y))
    return P, q, U0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nt", type=int, default=3000)
    ap.add_argument("--nx", type=int, default=2000)
    ap.add_argument("--nu", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    nt, nz, nu = a.nt, a.nx, a.nu
    nq = nz // 2
    Ahat = rng.standard_normal((nu, nt))
    W = rng.standard_normal((nz, nz)) / np.sqrt(nz)
    Y = W @ W.T + 0.1 * np.eye(nz)
    R = np.eye(nu)
    G = rng.standard_normal((nu, nz))
    dense = rng.standard_normal((nt, nz)) / np.sqrt(nz)
    structured = dense.copy()
    third = nt // 3
    structured[: 2 * third] = 0.0
    for t in range(2 * third):
        i = t % (nq - 1)
        off = 0 if t < third else nq  # stiffness acts on q, damping on q'
        structured[t, off + i], structured[t, off + i + 1] = 1.0, -1.0

    def best(f):  # noqa: ANN001, ANN202
        ts, out = [], None
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            out = f()
            ts.append(time.perf_counter() - t0)
        return min(ts), out

    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"numpy {np.__version__}; n_t = {nt} parameters, n_x = n_z = {nz} states, "
        f"n_u = {nu}, best of {a.repeat}"
    )
    print(
        f"{'input':12s}{'numpy [s]':>11s}{'pamix [s]':>11s}{'ratio':>8s}{'dP/P':>10s}{'dq/q':>10s}"
    )
    for name, Lam in (("dense", dense), ("structured", structured)):
        t_np, (P0, q0, u0) = best(lambda Lam=Lam: numpy_assembly(Ahat, Lam, Y, R, G))
        t_rs, (P1, q1, u1) = best(lambda Lam=Lam: _core.assemble_power_qp(Ahat, Lam, Y, R, G))
        err = np.linalg.norm(P1 - P0) / np.linalg.norm(P0)
        qerr = np.linalg.norm(q1 - q0) / np.linalg.norm(q0)
        print(f"{name:12s}{t_np:11.3f}{t_rs:11.3f}{t_rs / t_np:8.2f}{err:10.1e}{qerr:10.1e}")
    print("target: ratio pamix/numpy <= 1.5")


if __name__ == "__main__":
    main()
