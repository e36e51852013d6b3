//! pamix core: optimal mix of passive and active control in structures.
//!
//! Pure Rust (no Python): `cargo test` exercises everything here. The Python
//! binding lives in `python.rs` behind the `python` feature.

pub mod analysis;
pub mod assembly;
pub mod check;
pub mod error;
pub mod fem;
pub mod guard;
pub mod lyapunov;
pub mod redesign;
pub mod riccati;
pub mod schur;
mod split;
pub mod structure;
pub mod sylvester;
#[cfg(test)]
mod testutil;

#[cfg(feature = "python")]
mod python;

pub use error::{Error, ErrorKind, Result};
