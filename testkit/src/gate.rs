//! Accuracy bounds that mean something only on a machine that did not stall: a test
//! asserts them when the [`Canary`](crate::machine::Canary) found the run quiet and
//! skips them otherwise. Every gated assertion leaves one line in the gate log —
//! `asserted` or `skipped` with the canary's verdict — which `.ci/run` summarises
//! (and fails when more than three quarters were skipped). Safety bounds are never gated.

use std::io::Write;
use std::path::PathBuf;

use crate::machine::CanaryReport;

/// The gate log: `$COOP_GATE_LOG`, else `coop-gates.log` in the system's temporary
/// folder.
pub fn log_path() -> PathBuf {
    std::env::var_os("COOP_GATE_LOG")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("coop-gates.log"))
}

fn log(line: &str) {
    // One short append per line: lines of parallel tests do not interleave.
    let appended = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log_path())
        .and_then(|mut f| f.write_all(format!("{line}\n").as_bytes()));
    if let Err(e) = appended {
        eprintln!("gate: cannot write {}: {e}", log_path().display());
    }
}

/// Runs `check` (the assertions of `what`, in test `test`) when `canary` found the
/// machine quiet; otherwise skips it. Either way the gate log gets a line, and a
/// skip is printed (shown by `cargo test` with the test's output).
pub fn when_quiet(test: &str, what: &str, canary: &CanaryReport, check: impl FnOnce()) {
    gated(test, what, canary, canary.quiet(), check);
}

/// Like [`when_quiet`], for a bound that a single stall at the wrong moment breaks by
/// itself: only on a machine the canary found without any stall.
pub fn when_steady(test: &str, what: &str, canary: &CanaryReport, check: impl FnOnce()) {
    gated(test, what, canary, canary.steady(), check);
}

fn gated(test: &str, what: &str, canary: &CanaryReport, ok: bool, check: impl FnOnce()) {
    let clean = |s: &str| s.replace(['\t', '\n'], " ");
    if ok {
        check();
        log(&format!("asserted\t{}\t{}", clean(test), clean(what)));
    } else {
        let why = canary.verdict();
        eprintln!("SKIPPED ({test}: {what}): the host stalled — {why}");
        log(&format!(
            "skipped\t{}\t{}\t{}",
            clean(test),
            clean(what),
            clean(&why)
        ));
    }
}

/// Records that `what` of `test` was not checked at all, and why (a tool this machine
/// lacks, a privilege it does not give): printed and logged like a skipped bound.
pub fn skip(test: &str, what: &str, why: &str) {
    let clean = |s: &str| s.replace(['\t', '\n'], " ");
    eprintln!("SKIPPED ({test}: {what}): {why}");
    log(&format!(
        "skipped\t{}\t{}\t{}",
        clean(test),
        clean(what),
        clean(why)
    ));
}
