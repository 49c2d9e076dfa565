//! What a Rust panic looks like to a user: one line on stderr and an exception, never a
//! backtrace (the CLI maps the exception, pyo3's `PanicException`, to exit code 70).
//! `LFSMC_BACKTRACE=1` keeps Rust's own hook (with `RUST_BACKTRACE=1`, a backtrace).

use std::io::Write;
use std::panic::{self, PanicHookInfo};

/// The environment variable that keeps Rust's default panic hook, for developers.
pub const KEEP_DEFAULT: &str = "LFSMC_BACKTRACE";

/// Installs the one-line hook, unless `LFSMC_BACKTRACE` is set (and not "0").
pub fn install() {
    if std::env::var_os(KEEP_DEFAULT).is_some_and(|v| !v.is_empty() && v != "0") {
        return;
    }
    panic::set_hook(Box::new(|info| {
        let line = report(info);
        // never panic in the hook: a closed stderr simply gets nothing
        let _ = writeln!(std::io::stderr().lock(), "{line}");
    }));
}

/// The line the hook prints for a panic.
fn report(info: &PanicHookInfo<'_>) -> String {
    let payload = info.payload();
    let message = payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("a panic without a message");
    let message = message.split_whitespace().collect::<Vec<_>>().join(" ");
    let at = info.location().map(|l| format!(" (at {}:{})", l.file(), l.line())).unwrap_or_default();
    format!("lfsmc: internal error: {message}{at}; please report it ({KEEP_DEFAULT}=1 shows a backtrace)")
}

/// Runs `f` with panics silenced (no hook output), returning whether it completed.
pub fn quietly<T>(f: impl FnOnce() -> T) -> Option<T> {
    let previous = panic::take_hook();
    panic::set_hook(Box::new(|_| {}));
    let result = panic::catch_unwind(panic::AssertUnwindSafe(f));
    panic::set_hook(previous);
    result.ok()
}
