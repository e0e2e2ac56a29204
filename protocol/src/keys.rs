//! Key expressions of a cell: `<prefix>/<cell>/…`. Every process builds its keys here.
//!
//! | key | publisher | payload |
//! |---|---|---|
//! | `<prefix>/<cell>/arm/<id>/state` | arm agent `<id>` | `ArmState` (CBOR) |
//! | `<prefix>/<cell>/arm/<id>/command` | coordinator | `ArmCommand` (CBOR) |
//! | `<prefix>/<cell>/coordinator/status` | coordinator | status (CBOR) |
//! | `<prefix>/<cell>/task` | coordinator (queryable) | `TaskRequest` → `TaskReply` |
//! | `<prefix>/<cell>/task/control` | coordinator (queryable) | `TaskControl` → `TaskReply` |
//! | `<prefix>/<cell>/task/events` | coordinator | `TaskEnded` (CBOR), one per task |
//! | `<prefix>/<cell>/obstacles` | coordinator (queryable) | `ObstacleRequest` → `ObstacleReply` |
//! | `<prefix>/<cell>/alive/arm/<id>` | arm agent `<id>` | liveliness token |
//! | `<prefix>/<cell>/alive/coordinator` | coordinator | liveliness token |
//! | `<prefix>/<cell>/sim/arm/<id>/sensors` | simulated world | `SimSensors` (CBOR) |
//! | `<prefix>/<cell>/sim/arm/<id>/torque` | arm agent `<id>` (sim driver) | `SimTorque` (CBOR) |

/// Names of one cell's keys.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CellKeys {
    base: String,
}

/// A prefix or cell name that cannot be part of a key expression.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{name}` is not a valid {what}: use letters, digits, '-', '_' and '.' (no '/', '*', '$', '?', '#', spaces)"
)]
pub struct BadName {
    /// The rejected name.
    pub name: String,
    /// "prefix" or "cell name".
    pub what: &'static str,
}

fn check(name: &str, what: &'static str) -> Result<(), BadName> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(BadName {
            name: name.to_string(),
            what,
        })
    }
}

impl CellKeys {
    /// Keys under `<prefix>/<cell>`; the default prefix is `coop`.
    pub fn new(prefix: &str, cell: &str) -> Result<Self, BadName> {
        check(prefix, "prefix")?;
        check(cell, "cell name")?;
        Ok(Self {
            base: format!("{prefix}/{cell}"),
        })
    }
    /// Where arm `id` publishes its state.
    pub fn state(&self, id: u16) -> String {
        format!("{}/arm/{id}/state", self.base)
    }
    /// Where the coordinator publishes arm `id`'s command.
    pub fn command(&self, id: u16) -> String {
        format!("{}/arm/{id}/command", self.base)
    }
    /// Where the coordinator publishes arm `id`'s calibration (a
    /// [`crate::calibration::ArmCalibration`], CBOR: its wrist or its base) when a
    /// `calibrate wrist` or `bases` task ends `done`: the agent believes it from then
    /// on.
    pub fn calibration(&self, id: u16) -> String {
        format!("{}/arm/{id}/calibration", self.base)
    }
    /// All arms' states (for the coordinator's subscriber).
    pub fn all_states(&self) -> String {
        format!("{}/arm/*/state", self.base)
    }
    /// The coordinator's status.
    pub fn status(&self) -> String {
        format!("{}/coordinator/status", self.base)
    }
    /// Where the coordinator takes tasks (a queryable: `TaskRequest` → `TaskReply`).
    pub fn task(&self) -> String {
        format!("{}/task", self.base)
    }
    /// Where the coordinator takes cancel, pause and resume (`TaskControl`).
    pub fn task_control(&self) -> String {
        format!("{}/task/control", self.base)
    }
    /// Where the coordinator takes obstacles declared at run time (a queryable:
    /// `ObstacleRequest` → `ObstacleReply`).
    pub fn obstacles(&self) -> String {
        format!("{}/obstacles", self.base)
    }
    /// Where the coordinator tells that a task ended (`TaskEnded`).
    pub fn task_events(&self) -> String {
        format!("{}/task/events", self.base)
    }
    /// Liveliness token of arm `id`'s agent.
    pub fn agent_alive(&self, id: u16) -> String {
        format!("{}/alive/arm/{id}", self.base)
    }
    /// All agents' liveliness tokens.
    pub fn all_agents_alive(&self) -> String {
        format!("{}/alive/arm/*", self.base)
    }
    /// Liveliness token of the coordinator.
    pub fn coordinator_alive(&self) -> String {
        format!("{}/alive/coordinator", self.base)
    }
    /// Where the simulated world publishes arm `id`'s sensors.
    pub fn sim_sensors(&self, id: u16) -> String {
        format!("{}/sim/arm/{id}/sensors", self.base)
    }
    /// Where arm `id`'s agent sends torques to the simulated world.
    pub fn sim_torque(&self, id: u16) -> String {
        format!("{}/sim/arm/{id}/torque", self.base)
    }
    /// All simulated arms' torques (the world's subscriber).
    pub fn all_sim_torques(&self) -> String {
        format!("{}/sim/arm/*/torque", self.base)
    }
    /// The cell's emergency stop ([`crate::EmergencyStop`]).
    pub fn estop(&self) -> String {
        format!("{}/estop", self.base)
    }
    /// Where the simulated world publishes its ground truth (for recorders and tests).
    pub fn sim_truth(&self) -> String {
        format!("{}/sim/truth", self.base)
    }
    /// All commands (for recorders).
    pub fn all_commands(&self) -> String {
        format!("{}/arm/*/command", self.base)
    }
    /// The arm id in a key of the form `…/arm/<id>/…`, if it is one of this cell's.
    pub fn arm_of(&self, key: &str) -> Option<u16> {
        let rest = key.strip_prefix(&self.base)?.strip_prefix("/")?;
        let mut parts = rest.split('/');
        match (parts.next(), parts.next(), parts.next()) {
            (Some("arm"), Some(id), _) | (Some("alive" | "sim"), Some("arm"), Some(id)) => {
                id.parse().ok()
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_built_in_one_place_and_parsed_back() {
        let k = CellKeys::new("coop", "lab-1").unwrap();
        assert_eq!(k.state(3), "coop/lab-1/arm/3/state");
        assert_eq!(k.command(0), "coop/lab-1/arm/0/command");
        assert_eq!(k.calibration(1), "coop/lab-1/arm/1/calibration");
        assert_eq!(k.status(), "coop/lab-1/coordinator/status");
        assert_eq!(k.task(), "coop/lab-1/task");
        assert_eq!(k.task_control(), "coop/lab-1/task/control");
        assert_eq!(k.agent_alive(2), "coop/lab-1/alive/arm/2");
        assert_eq!(k.arm_of(&k.state(12)), Some(12));
        assert_eq!(k.arm_of(&k.agent_alive(5)), Some(5));
        assert_eq!(k.arm_of(&k.sim_torque(4)), Some(4));
        assert_eq!(k.arm_of("coop/other/arm/1/state"), None);
        assert_eq!(k.arm_of("coop/lab-1/arm/x/state"), None);
    }

    #[test]
    fn names_that_would_break_key_expressions_are_refused() {
        for bad in ["", "a/b", "cell*", "$x", "two words", "q?"] {
            assert!(CellKeys::new("coop", bad).is_err(), "{bad}");
        }
        assert!(
            CellKeys::new("my/prefix", "c")
                .unwrap_err()
                .to_string()
                .contains("prefix")
        );
    }
}
