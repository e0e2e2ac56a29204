//! The wrench cancellation of eq. (32), at a bounded age.
//!
//! The coordinator's command d = Λa + μ − h̃ cancels the wrench h̃ of the state it
//! answers, so on a slow link the cancellation is a round trip old. A cancellation
//! that lags the measurement by τ leaves h(t) − h(t − τ) ≈ τ ḣ on the end-effector:
//! damping of the object's vibration on its grasps while τ is a small part of that
//! mode's period, a push in phase with it once τ nears half of it (50 Hz grasps:
//! 10 ms). The command says which wrench it cancelled (`cancelled`) and the oldest
//! cancellation it allows (`cancel_age_ns`); when the state it answers is older than
//! that, the agent cancels its own wrench sampled that long ago instead:
//! `d + cancelled − h̃(t − age)`. The cancellation's lag is then a designed constant,
//! whatever the network does (docs/robustness.md, "The grasp mode").

use std::collections::VecDeque;

use coop_protocol::ArmCommand;
use nalgebra::Vector6;

/// Samples kept: enough for a 100 ms age at 1 kHz, bounded at any rate.
const CAPACITY: usize = 128;

/// The agent's recent wrench samples (world frame), newest first.
#[derive(Debug, Clone)]
pub struct WrenchHistory {
    samples: VecDeque<(u64, Vector6<f64>)>,
}

impl Default for WrenchHistory {
    /// Empty, with room for every sample it keeps (the cycle never allocates).
    fn default() -> Self {
        Self {
            samples: VecDeque::with_capacity(CAPACITY),
        }
    }
}

impl WrenchHistory {
    /// Notes the wrench sampled at `t_ns` (agent clock).
    pub fn push(&mut self, t_ns: u64, wrench: Vector6<f64>) {
        if self.samples.len() == CAPACITY {
            self.samples.pop_back();
        }
        self.samples.push_front((t_ns, wrench));
    }

    /// The newest wrench sampled at least `age_ns` before `now_ns`, or the oldest
    /// kept when none is that old yet (a start).
    pub fn at_least(&self, now_ns: u64, age_ns: u64) -> Option<&Vector6<f64>> {
        self.samples
            .iter()
            .find(|(t, _)| now_ns.saturating_sub(*t) >= age_ns)
            .or(self.samples.back())
            .map(|(_, h)| h)
    }

    /// Forgets every sample (a new start, e.g. after safe mode).
    pub fn clear(&mut self) {
        self.samples.clear();
    }
}

/// The task-space command to apply at `now_ns`: the command's `d`, or — when the
/// state it answers is older than its `cancel_age_ns` — `d` with the agent's own
/// wrench of that age cancelled instead of the command's (true in the second field).
pub fn bounded_cancellation(
    command: &ArmCommand,
    now_ns: u64,
    history: &WrenchHistory,
) -> (Vector6<f64>, bool) {
    let d = Vector6::from_column_slice(&command.d);
    let age = command.cancel_age_ns;
    if age == 0 || now_ns.saturating_sub(command.state_sample_time_ns) <= age {
        return (d, false);
    }
    match history.at_least(now_ns, age) {
        Some(h) => (d + Vector6::from_column_slice(&command.cancelled) - h, true),
        None => (d, false),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn command(sample_ns: u64, age_ns: u64) -> ArmCommand {
        ArmCommand {
            state_sample_time_ns: sample_ns,
            d: [1.0, 2.0, 3.0, 0.0, 0.0, 0.0],
            cancelled: [0.0, 0.0, -5.0, 0.0, 0.0, 0.0],
            cancel_age_ns: age_ns,
            ..ArmCommand::zero(0)
        }
    }

    fn history() -> WrenchHistory {
        let mut h = WrenchHistory::default();
        for k in 0..10u64 {
            // A wrench that grows 1 N per ms along z.
            h.push(k * MS, Vector6::new(0.0, 0.0, -(k as f64), 0.0, 0.0, 0.0));
        }
        h
    }

    #[test]
    fn a_fresh_enough_command_is_applied_as_it_is() {
        let (d, replaced) = bounded_cancellation(&command(7 * MS, 4 * MS), 9 * MS, &history());
        assert!(!replaced);
        assert_eq!(d, Vector6::new(1.0, 2.0, 3.0, 0.0, 0.0, 0.0));
        let (_, replaced) = bounded_cancellation(&command(0, 0), 9 * MS, &history());
        assert!(
            !replaced,
            "age 0: the command's cancellation, whatever its age"
        );
    }

    /// d = Λa + μ − h̃: the command's −h̃ is undone (+cancelled) and the local wrench
    /// of the allowed age subtracted. A sign flip of either term fails here.
    #[test]
    fn an_old_command_cancels_the_local_wrench_of_the_allowed_age() {
        let (d, replaced) = bounded_cancellation(&command(2 * MS, 4 * MS), 9 * MS, &history());
        assert!(replaced);
        // Sample of 5 ms (age 4 ms): h_z = −5; the command had cancelled h_z = −5 too.
        assert_eq!(d, Vector6::new(1.0, 2.0, 3.0, 0.0, 0.0, 0.0));
        let (d, _) = bounded_cancellation(&command(2 * MS, 3 * MS), 9 * MS, &history());
        // Sample of 6 ms: h_z = −6, so fz = 3 + (−5) − (−6) = 4.
        assert_eq!(d, Vector6::new(1.0, 2.0, 4.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn the_history_is_bounded_and_falls_back_to_its_oldest() {
        let mut h = WrenchHistory::default();
        assert!(h.at_least(0, MS).is_none());
        for k in 0..(CAPACITY as u64 + 50) {
            h.push(k * MS, Vector6::repeat(k as f64));
        }
        assert_eq!(h.samples.len(), CAPACITY);
        let oldest = h.at_least(1_000 * MS, 10_000 * MS).unwrap()[0];
        assert_eq!(oldest, 50.0);
        let (d, replaced) =
            bounded_cancellation(&command(0, 4 * MS), 200 * MS, &WrenchHistory::default());
        assert!(!replaced, "nothing to cancel with: the command as it is");
        assert_eq!(d[2], 3.0);
    }
}
