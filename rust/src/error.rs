//! One error type for the whole core; `python.rs` maps each kind to a Python class.

use std::fmt;

/// What went wrong, coarsely: each kind becomes one Python exception class
/// (see `python/pamix/errors.py`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Bad argument: shape, finiteness, symmetry, sign, rank ... (Python `InputError`, a `ValueError`).
    Input,
    /// The equation has no unique solution, e.g. Lyapunov with λi + λj = 0 (`SingularProblemError`).
    Singular,
    /// No change meets the constraints (`InfeasibleError`).
    Infeasible,
    /// An iteration did not converge within its limits (`ConvergenceError`, a `RuntimeError`).
    Convergence,
    /// A numerical failure that is not the caller's fault (`NumericalError`, a `RuntimeError`).
    Numerical,
    /// The solve was cancelled ([`crate::guard`]; Python `KeyboardInterrupt`).
    Interrupted,
    /// The solve would need more memory than is available (Python `MemoryError`).
    Memory,
}

/// Error returned by every fallible function of the core.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    pub kind: ErrorKind,
    pub msg: String,
}

impl Error {
    pub fn new(kind: ErrorKind, msg: impl Into<String>) -> Self {
        Self {
            kind,
            msg: msg.into(),
        }
    }
    pub fn input(msg: impl Into<String>) -> Self {
        Self::new(ErrorKind::Input, msg)
    }
    pub fn singular(msg: impl Into<String>) -> Self {
        Self::new(ErrorKind::Singular, msg)
    }
    pub fn infeasible(msg: impl Into<String>) -> Self {
        Self::new(ErrorKind::Infeasible, msg)
    }
    pub fn convergence(msg: impl Into<String>) -> Self {
        Self::new(ErrorKind::Convergence, msg)
    }
    pub fn numerical(msg: impl Into<String>) -> Self {
        Self::new(ErrorKind::Numerical, msg)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.msg)
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;
