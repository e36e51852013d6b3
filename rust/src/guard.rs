//! Guards of long solves: cooperative cancellation (Ctrl-C) and a memory estimate checked
//! before the big allocations.
//!
//! **Cancellation.** A caller (the Python binding) runs a solve on a worker thread with a
//! token ([`with_token`]); the solve polls [`check`] at safe points (between the phases of the
//! redesign pipeline, between the stages of a Lyapunov solve, in every recursion step of the
//! quasi-triangular solve, in every iteration of the Schur form's QR, between Newton steps)
//! and returns an `Interrupted` error once the token is set. A single dense product or
//! Hessenberg reduction cannot be interrupted; the binding therefore returns to the user at
//! once and lets the worker stop at its next check.
//!
//! **Memory.** [`require`] compares an estimate of a solve's working memory with the memory
//! the machine has available (`MemAvailable` in /proc/meminfo; no limit where that is
//! unknown) and returns a `Memory` error naming both instead of letting the allocator abort
//! the process.

use crate::error::{Error, ErrorKind, Result};
use std::cell::RefCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

thread_local! {
    static TOKEN: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// Run `f` with `token` as this thread's cancellation token (the previous one is restored
/// afterwards).
pub fn with_token<T>(token: Arc<AtomicBool>, f: impl FnOnce() -> T) -> T {
    let before = TOKEN.with(|t| t.borrow_mut().replace(token));
    let out = f();
    TOKEN.with(|t| *t.borrow_mut() = before);
    out
}

/// This thread's cancellation token, for handing on to worker threads with [`with_token`]
/// (rayon's workers do not inherit it).
pub fn current() -> Option<Arc<AtomicBool>> {
    TOKEN.with(|t| t.borrow().clone())
}

/// `Err(Interrupted)` when this thread's token has been set.
pub fn check() -> Result<()> {
    let stop = TOKEN.with(|t| {
        t.borrow()
            .as_ref()
            .is_some_and(|tok| tok.load(Ordering::Relaxed))
    });
    if stop {
        Err(Error::new(ErrorKind::Interrupted, "interrupted"))
    } else {
        Ok(())
    }
}

/// Bytes of memory available to this process (None when unknown).
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

fn human(b: f64) -> String {
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else {
        format!("{:.0} MB", b / 1e6)
    }
}

/// Refuse a solve whose estimated working memory (`bytes`) exceeds what is available.
pub fn require(what: &str, bytes: f64) -> Result<()> {
    let Some(avail) = available_bytes() else {
        return Ok(());
    };
    if bytes.is_finite() && bytes <= avail as f64 {
        return Ok(());
    }
    Err(Error::new(
        ErrorKind::Memory,
        format!(
            "{what}: needs about {} of working memory, but only {} is available",
            human(bytes),
            human(avail as f64)
        ),
    ))
}

/// Working memory of a Lyapunov solve of size n beyond its A and Q: the balanced A, the
/// Schur form T and vectors U, the solution and one n × n workspace (the refinement step
/// frees the balanced A first and works in the residual's buffer; from 500 states on, its
/// single-precision copies of U and of the step's matrices, n²/2 doubles each, take that
/// buffer's place, never more than two of them beside Y).
pub fn lyap_bytes(n: usize) -> f64 {
    5.0 * 8.0 * (n as f64) * (n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn token_interrupts_only_its_thread() {
        assert!(check().is_ok());
        let tok = Arc::new(AtomicBool::new(true));
        let e = with_token(tok, check).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Interrupted);
        assert!(check().is_ok());
    }

    #[test]
    fn absurd_requests_are_refused() {
        if available_bytes().is_some() {
            let e = require("lyap", 1e30).unwrap_err();
            assert_eq!(e.kind, ErrorKind::Memory);
            assert!(e.msg.starts_with("lyap: needs about"), "{}", e.msg);
            assert!(require("lyap", 1.0).is_ok());
        }
    }
}
