//! No build step. This script exists only so that the `[build-dependencies]` entry in
//! Cargo.toml (syn with pyo3's features) takes part in feature resolution: `cargo test`
//! (no Python) then builds the host proc-macro crates exactly as the extension build does,
//! and CI compiles faer once.
fn main() {}
