//! In-tree fuzzing of coop's wire messages, run by CI for a bounded number of
//! payloads per message (`fuzz/tests/targets.rs`) and by hand for longer
//! (`cargo run --release -p coop-fuzz -- --target state --runs 1000000`).
//!
//! # Layout
//! - [`mutate`]: seeded byte-level and structure-aware (CBOR) mutations of valid
//!   messages.
//! - [`targets`]: one target per wire message, each feeding its real receiver (the
//!   coordinator core, an agent core) and checking the invariants after every
//!   payload: what decodes validates; no torque or command is ever non-finite or past
//!   its limit; the legitimate cell keeps running.

pub mod mutate;
pub mod targets;

pub use targets::{Finding, Harness, Report, Target};
