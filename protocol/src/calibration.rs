//! Calibrations as tasks (`docs/calibration.md`, `docs/tasks.md`): what a user asks
//! ([`Calibrate`] in a [`crate::task::TaskRequest`]: which procedure, for which arms)
//! and what the cell reports when the task ends ([`CalibrationReport`] in its
//! [`crate::task::TaskEnded`]): each estimate with its standard deviation and the
//! fit's residual. The cell chooses the poses it visits; a request names none.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{MessageError, Pose};

/// How far a measured tool mass may be from the one a process was configured with
/// before it is refused, as a fraction (a wrong gripper, or a sensor that does not
/// feel it): by a calibration file's check and by an agent handed a wrist
/// calibration.
pub const TOOL_MASS_DOUBT: f64 = 0.5;

/// The largest base correction an agent believes while it runs, position (m) and
/// rotation (rad): above a hand-measured mounting's errors (a few millimetres and
/// milliradians) and the 20 mm / 3° a bases calibration recovers, below what would be
/// another mounting.
pub const BASE_DOUBT: [f64; 2] = [0.025, 0.06];

/// Which calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Procedure {
    /// Each named arm's wrist sensor bias and tool (mass, centre of mass), from
    /// static wrist orientations; the object not held.
    Wrist,
    /// Every arm's base relative to arm 0's, from the object held at poses.
    Bases,
    /// The object's mass, centre of mass and inertia, from a short excitation
    /// while it is held.
    Payload,
}

impl Procedure {
    /// Its name on the wire.
    pub fn name(self) -> &'static str {
        match self {
            Procedure::Wrist => "wrist",
            Procedure::Bases => "bases",
            Procedure::Payload => "payload",
        }
    }
}

/// A task that calibrates instead of carrying.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Calibrate {
    /// The procedure.
    pub procedure: Procedure,
    /// The arms it calibrates (`wrist` only; empty: every arm).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub arms: Vec<u16>,
}

impl Calibrate {
    /// Arms named once each and in range (`arms` = K); only `wrist` names arms.
    pub fn validate(&self, arms: usize) -> Result<(), MessageError> {
        if self.procedure != Procedure::Wrist && !self.arms.is_empty() {
            return Err(MessageError::Invalid {
                field: "calibrate.arms".into(),
                reason: format!(
                    "names arms; `{}` calibrates the whole cell and takes none",
                    self.procedure.name()
                ),
            });
        }
        for (k, &a) in self.arms.iter().enumerate() {
            if usize::from(a) >= arms {
                return Err(MessageError::Invalid {
                    field: format!("calibrate.arms[{k}]"),
                    reason: format!("is {a}; the cell has arms 0 to {}", arms - 1),
                });
            }
            if self.arms[..k].contains(&a) {
                return Err(MessageError::Invalid {
                    field: format!("calibrate.arms[{k}]"),
                    reason: format!("names arm {a} twice"),
                });
            }
        }
        Ok(())
    }

    /// The arms a wrist calibration moves: those named, or every one of `arms`.
    pub fn wrist_arms(&self, arms: usize) -> Vec<usize> {
        if self.arms.is_empty() {
            (0..arms).collect()
        } else {
            self.arms.iter().map(|&a| usize::from(a)).collect()
        }
    }
}

/// What the controller believes (a coordinator's status): which entries of a
/// calibration file it applied at start, and whether it has measured the payload
/// since.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CalibrationStatus {
    /// The arms whose wrist sensor zero and tool are calibrated.
    pub wrist: Vec<u16>,
    /// The arms whose base is corrected (relative to arm 0).
    pub bases: Vec<u16>,
    /// The payload's mass and inertia are measured: from the file, or by a payload
    /// calibration since the coordinator started (its tasks are validated with the
    /// measured mass from then on).
    pub payload: bool,
    /// When the file's oldest entry was made, s since the Unix epoch (0: no file).
    pub oldest_at: f64,
}

/// What a calibration task found (in its `TaskEnded`, outcome `done`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationReport {
    /// One entry per arm calibrated.
    Wrist(Vec<WristReport>),
    /// One entry per arm but arm 0.
    Bases(Vec<BaseReport>),
    /// The object's.
    Payload(PayloadReport),
}

/// One arm's wrist sensor and tool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WristReport {
    /// The arm.
    pub arm: u16,
    /// The sensor's bias, sensor (tip) frame: force (N), moment (N·m).
    pub bias: [f64; 6],
    /// The tool's mass, kg.
    pub tool_mass: f64,
    /// The tool's centre of mass, tip frame, m.
    pub tool_com: [f64; 3],
    /// One standard deviation: bias force (N) and moment (N·m), the largest axis
    /// of each; mass (kg); centre of mass (m, the largest axis).
    pub std: [f64; 4],
    /// The fit's residual RMS: force (N), moment (N·m).
    pub residual: [f64; 2],
    /// The poses averaged.
    pub poses: u32,
    /// The scaled design's condition number.
    pub condition: f64,
}

/// What the coordinator hands an agent on `arm/<i>/calibration` when a calibration
/// ends `done`: that arm's entry of the report, believed from then on
/// (`docs/protocol.md`, agent rule 10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ArmCalibration {
    /// Its wrist sensor's bias and its tool.
    Wrist(WristReport),
    /// Its base's correction relative to arm 0.
    Base(BaseReport),
}

impl ArmCalibration {
    /// The arm it is for.
    pub fn arm(&self) -> u16 {
        match self {
            Self::Wrist(w) => w.arm,
            Self::Base(b) => b.arm,
        }
    }
}

impl CalibrationReport {
    /// Each arm's entry as its agent is handed it (none for a payload's).
    pub fn per_arm(&self) -> Vec<ArmCalibration> {
        match self {
            Self::Wrist(arms) => arms.iter().cloned().map(ArmCalibration::Wrist).collect(),
            Self::Bases(arms) => arms.iter().cloned().map(ArmCalibration::Base).collect(),
            Self::Payload(_) => Vec::new(),
        }
    }
}

/// One arm's base relative to arm 0's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BaseReport {
    /// The arm.
    pub arm: u16,
    /// X: its true tool is X · the nominal one, arm 0's taken as right (world frame;
    /// `docs/conventions.md`).
    pub correction: Pose,
    /// One standard deviation of X: position (m) and rotation (rad), the largest
    /// axis of each.
    pub std: [f64; 2],
    /// The fit's residual RMS: position (m), rotation (rad).
    pub residual: [f64; 2],
    /// The held poses used.
    pub poses: u32,
}

/// The object's inertial parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PayloadReport {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, object frame, m.
    pub com: [f64; 3],
    /// Inertia about the centre of mass, object axes, in URDF's order: xx, xy, xz,
    /// yy, yz, zz, kg·m² (the calibration file's).
    pub inertia: [f64; 6],
    /// The fit's residual RMS: force (N), moment (N·m).
    pub residual: [f64; 2],
    /// The samples used.
    pub samples: u32,
    /// How long the excitation moved the object, s.
    pub motion_s: f64,
    /// The scaled design's condition number.
    pub condition: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arms_out_of_range_twice_or_for_a_cell_procedure_are_named() {
        let wrist = |arms: Vec<u16>| Calibrate {
            procedure: Procedure::Wrist,
            arms,
        };
        assert!(wrist(vec![1, 0]).validate(2).is_ok());
        let e = wrist(vec![2]).validate(2).unwrap_err().to_string();
        assert!(
            e.contains("calibrate.arms[0]") && e.contains("arms 0 to 1"),
            "{e}"
        );
        let e = wrist(vec![1, 1]).validate(2).unwrap_err().to_string();
        assert!(
            e.contains("calibrate.arms[1]") && e.contains("twice"),
            "{e}"
        );
        let bases = Calibrate {
            procedure: Procedure::Bases,
            arms: vec![1],
        };
        let e = bases.validate(2).unwrap_err().to_string();
        assert!(e.contains("calibrate.arms") && e.contains("`bases`"), "{e}");
        assert_eq!(wrist(vec![]).wrist_arms(3), vec![0, 1, 2]);
    }
}
