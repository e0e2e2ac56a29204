//! The coordinator core as a recording shell holds it: [`Recorded::handle`] is the
//! only way in, and it writes each input to the [`InputLog`] before the core sees it,
//! so an input that reaches the core without reaching the record cannot be written.

use std::ops::Deref;

use coop_protocol::ArmCommand;
use coop_protocol::task::TaskRequest;

use crate::core::CoordinatorCore;
use crate::core::events::Event;
use crate::core::input::{CoordinatorInput, Handled};
use crate::task::ValidationInput;

/// Where a [`Recorded`] core writes each input, with its time (coordinator clock),
/// before the core handles it.
pub trait InputLog {
    /// `input`, about to be handled at `now_ns`.
    fn input(&mut self, now_ns: u64, input: &CoordinatorInput);
}

/// No log: a core that records nothing.
impl InputLog for () {
    fn input(&mut self, _now_ns: u64, _input: &CoordinatorInput) {}
}

/// A log that may be absent (a shell recording only when asked).
impl<L: InputLog> InputLog for Option<L> {
    fn input(&mut self, now_ns: u64, input: &CoordinatorInput) {
        if let Some(l) = self {
            l.input(now_ns, input);
        }
    }
}

/// A coordinator core whose every input is written to `L` as it arrives, before it
/// is handled. Reading the core goes through `Deref`; its outputs through the
/// `poll_*` methods here; its inputs only through [`handle`](Self::handle).
#[derive(Debug)]
pub struct Recorded<L> {
    core: CoordinatorCore,
    log: L,
}

impl<L: InputLog> Recorded<L> {
    /// `core`, logging to `log` from now on.
    pub fn new(core: CoordinatorCore, log: L) -> Self {
        Self { core, log }
    }

    /// Writes `input` to the log, then hands it to the core
    /// ([`CoordinatorCore::handle`]).
    pub fn handle(&mut self, now_ns: u64, input: &CoordinatorInput) -> Handled {
        self.log.input(now_ns, input);
        self.core.handle(now_ns, input)
    }

    /// [`CoordinatorCore::poll_command`].
    pub fn poll_command(&mut self) -> Option<ArmCommand> {
        self.core.poll_command()
    }

    /// [`CoordinatorCore::poll_event`].
    pub fn poll_event(&mut self) -> Option<Event> {
        self.core.poll_event()
    }

    /// [`CoordinatorCore::poll_revalidation`].
    pub fn poll_revalidation(&mut self) -> Option<(u64, TaskRequest, ValidationInput)> {
        self.core.poll_revalidation()
    }

    /// The log.
    pub fn log(&self) -> &L {
        &self.log
    }

    /// The log (to write the core's outputs beside its inputs).
    pub fn log_mut(&mut self) -> &mut L {
        &mut self.log
    }

    /// The core and the log.
    pub fn into_parts(self) -> (CoordinatorCore, L) {
        (self.core, self.log)
    }
}

impl<L> Deref for Recorded<L> {
    type Target = CoordinatorCore;
    fn deref(&self) -> &CoordinatorCore {
        &self.core
    }
}
