//! Panics: a bug in a handler must cost one request, never the connection,
//! the daemon or memory that stays. [`layer`] answers a panicking request
//! with a 500 problem+json (the connection keeps serving); [`install_hook`]
//! replaces the standard panic hook with one log line in our format and no
//! backtrace (with `RUST_BACKTRACE=1` the standard hook symbolises one, which
//! loads the binary's debug info into memory that is never given back: about
//! 100 MB on the first panic).

use crate::error::{ApiError, problem_response};
use axum::response::Response;
use std::any::Any;
use tower_http::catch_panic::CatchPanicLayer;

/// The panic's message, when it is a string (as `panic!` makes it).
fn message(payload: &(dyn Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(a panic payload that is not a string)")
}

/// The answer to a request whose handler panicked: 500, problem+json.
fn answer(payload: Box<dyn Any + Send + 'static>) -> Response {
    tracing::error!(
        panic = message(&*payload),
        "a request handler panicked: answered 500, serving on"
    );
    problem_response(&ApiError::Internal.problem())
}

/// The layer that turns a panic anywhere below it into [`answer`]'s 500.
#[must_use]
pub fn layer() -> CatchPanicLayer<fn(Box<dyn Any + Send + 'static>) -> Response> {
    CatchPanicLayer::custom(answer as fn(Box<dyn Any + Send + 'static>) -> Response)
}

/// Replaces the process's panic hook: one ERROR line through `tracing`
/// (thread, location, message), and no backtrace, whatever `RUST_BACKTRACE`
/// says. For the binary (the hook is process-wide).
pub fn install_hook() {
    std::panic::set_hook(Box::new(|info| {
        let thread = std::thread::current();
        let at = info
            .location()
            .map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column()))
            .unwrap_or_default();
        tracing::error!(
            thread = thread.name().unwrap_or("unnamed"),
            at,
            panic = message(info.payload()),
            "panic (no backtrace is captured)"
        );
    }));
}
