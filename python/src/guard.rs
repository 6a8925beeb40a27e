//! Work done with the GIL released, with any panic caught: a bug in the crates becomes an
//! `InternalError`, never a Rust panic unwinding into the interpreter.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::prelude::*;

use crate::errors::InternalError;

/// Runs `f` without the GIL; a panic in it becomes an [`InternalError`] naming `what`.
pub fn detached<T: Send, F: FnOnce() -> T + Send>(py: Python<'_>, what: &str, f: F) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(f)))
        .map_err(|p| InternalError::new_err(format!("{what}: internal error: {}", panic_text(&p))))
}

/// The message of a caught panic.
fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".into()
    }
}
