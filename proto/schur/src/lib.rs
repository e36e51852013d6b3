//! Feasibility prototype for pamix issue 11: own real Schur factorisation (small-bulge
//! multishift QR with AED) and Bartels–Stewart Lyapunov solver on faer 0.24.
pub mod matgen;
pub mod lahqr;
pub mod lyap;
pub mod multishift;
pub mod reorder;
pub mod schur;
pub mod small;
pub mod sylv;
