//! The calibration file (`<scenario>.calibration.toml`): what each procedure
//! estimated, when, with what residual, and for which cell — so a calibration made
//! for other arms or another tool is refused, not applied.
//!
//! ```toml
//! version = 1
//! scenario = "two-arm-uncalibrated"
//!
//! [[wrist]]
//! arm = 0
//! at = 1766588400.0              # s since the Unix epoch
//! model = "ur5"                  # the arm model's name it was made with
//! nominal_tool = { mass = 1.0, com = [0.0, 0.0, 0.05] }   # the tool the scenario said
//! bias = [1.5, -2.0, 3.0, 0.05, -0.08, 0.03]
//! mass = 1.15
//! com = [0.004, -0.003, 0.052]
//! residual = [0.005, 0.0003]
//!
//! [[bases]]
//! arm = 1                        # relative to arm 0
//! at = 1766588460.0
//! model = "ur5"
//! correction = { xyz = [-0.02, 0.02, 0.0], rpy = [0.01, -0.02, 0.03] }
//! std = [2e-6, 3e-6]             # m, rad
//! residual = [1.2e-6, 1.8e-6]
//!
//! [payload]
//! at = 1766588500.0
//! mass = 6.0
//! com = [0.03, -0.01, 0.02]
//! inertia = [0.1, 0.0, 0.0, 0.065, 0.0, 0.125]   # xx, xy, xz, yy, yz, zz about the centre
//! residual = [0.33, 0.013]
//! ```

use serde::{Deserialize, Serialize};

/// How far a measured tool mass may be from its datasheet's before the file is
/// refused, as a fraction (a wrong gripper, or a sensor that does not feel it): the
/// agents' own bound for a wrist calibration handed to them.
pub use coop_protocol::calibration::TOOL_MASS_DOUBT;

/// The file's version this code reads and writes.
pub const VERSION: u32 = 1;

/// A cell's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// [`VERSION`].
    pub version: u32,
    /// The scenario's `name` it was made for.
    pub scenario: String,
    /// Per arm, its wrist sensor and tool.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wrist: Vec<WristEntry>,
    /// Per arm but the reference, its base relative to arm 0's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bases: Vec<BaseEntry>,
    /// The payload.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload: Option<PayloadEntry>,
}

/// The tool the scenario described when a wrist calibration was made.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalTool {
    /// kg.
    pub mass: f64,
    /// Tip frame, m.
    pub com: [f64; 3],
}

/// One arm's wrist calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WristEntry {
    /// The arm.
    pub arm: usize,
    /// When, s since the Unix epoch.
    pub at: f64,
    /// The arm model's name.
    pub model: String,
    /// The tool as the scenario described it then (none: no tool).
    pub nominal_tool: Option<NominalTool>,
    /// The sensor's bias: force (N), moment (N·m).
    pub bias: [f64; 6],
    /// The tool's mass, kg.
    pub mass: f64,
    /// Its centre of mass, tip frame, m.
    pub com: [f64; 3],
    /// The fit's residual RMS: N, N·m.
    pub residual: [f64; 2],
}

/// A pose as the scenarios write it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseEntry {
    /// m.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw about fixed x, y, z, rad.
    pub rpy: [f64; 3],
}

/// One arm's base relative to arm 0's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseEntry {
    /// The arm (not 0).
    pub arm: usize,
    /// When, s since the Unix epoch.
    pub at: f64,
    /// The arm model's name.
    pub model: String,
    /// X: the world-frame correction of this arm relative to arm 0 (its true tool is
    /// X · the nominal one).
    pub correction: PoseEntry,
    /// One standard deviation: m, rad.
    pub std: [f64; 2],
    /// The fit's residual RMS: m, rad.
    pub residual: [f64; 2],
}

/// The payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadEntry {
    /// When, s since the Unix epoch.
    pub at: f64,
    /// kg.
    pub mass: f64,
    /// Object frame, m.
    pub com: [f64; 3],
    /// About the centre of mass, object axes: xx, xy, xz, yy, yz, zz, kg·m².
    pub inertia: [f64; 6],
    /// The fit's residual RMS: N, N·m.
    pub residual: [f64; 2],
}

/// What the cell is now, to check a file against.
#[derive(Debug, Clone, PartialEq)]
pub struct CellNow {
    /// The scenario's name.
    pub scenario: String,
    /// Per arm: its model's name, its tool as the scenario describes it, and when
    /// its model last changed (s since the Unix epoch: the model file's time).
    pub arms: Vec<ArmNow>,
}

/// One arm of [`CellNow`].
#[derive(Debug, Clone, PartialEq)]
pub struct ArmNow {
    /// Its model's name.
    pub model: String,
    /// Its tool as the scenario describes it.
    pub tool: Option<NominalTool>,
    /// When its model last changed, s since the Unix epoch.
    pub changed_at: f64,
}

/// Why a calibration file is refused: the field and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct FileRefusal {
    /// The field, as a path (`wrist[0].model`).
    pub field: String,
    /// Why.
    pub reason: String,
}

fn refuse(field: impl Into<String>, reason: impl Into<String>) -> FileRefusal {
    FileRefusal {
        field: field.into(),
        reason: reason.into(),
    }
}

fn finite(field: &str, values: &[f64]) -> Result<(), FileRefusal> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(refuse(format!("{field}[{i}]"), "not a finite number")),
        None => Ok(()),
    }
}

impl CalibrationFile {
    /// Parses a file's text; a malformed one is refused naming what TOML could not
    /// read.
    pub fn parse(text: &str) -> Result<Self, FileRefusal> {
        toml::from_str(text).map_err(|e| refuse("file", e.message().to_string()))
    }

    /// The file's text.
    pub fn to_text(&self) -> String {
        toml::to_string(self).expect("a calibration serialises")
    }

    /// Whether it is for `cell`: its version, its scenario, each entry's arm,
    /// model and tool, every number finite and every mass positive.
    pub fn check(&self, cell: &CellNow) -> Result<(), FileRefusal> {
        if self.version != VERSION {
            return Err(refuse(
                "version",
                format!("{}: this coop reads version {VERSION}", self.version),
            ));
        }
        if self.scenario != cell.scenario {
            return Err(refuse(
                "scenario",
                format!("made for `{}`, not for `{}`", self.scenario, cell.scenario),
            ));
        }
        let arm = |field: String, i: usize, model: &str, at: f64| -> Result<(), FileRefusal> {
            let Some(now) = cell.arms.get(i) else {
                return Err(refuse(
                    format!("{field}.arm"),
                    format!("arm {i}: the cell has {} arms", cell.arms.len()),
                ));
            };
            if now.model != model {
                return Err(refuse(
                    format!("{field}.model"),
                    format!("made with `{model}`, the arm is now `{}`", now.model),
                ));
            }
            if !(at.is_finite() && at >= now.changed_at) {
                return Err(refuse(
                    format!("{field}.at"),
                    format!(
                        "made at {at:.0} s, before the arm's model last changed ({:.0} s): \
                         calibrate again",
                        now.changed_at
                    ),
                ));
            }
            Ok(())
        };
        for (k, w) in self.wrist.iter().enumerate() {
            let field = format!("wrist[{k}]");
            arm(field.clone(), w.arm, &w.model, w.at)?;
            if w.nominal_tool != cell.arms[w.arm].tool {
                return Err(refuse(
                    format!("{field}.nominal_tool"),
                    "made with another tool than the scenario now mounts",
                ));
            }
            finite(&format!("{field}.bias"), &w.bias)?;
            finite(&format!("{field}.com"), &w.com)?;
            finite(&format!("{field}.residual"), &w.residual)?;
            if !(w.mass.is_finite() && w.mass > 0.0) {
                return Err(refuse(format!("{field}.mass"), "must be positive"));
            }
            // A gripper is not half or twice its datasheet: a sensor that does not
            // feel the tool (mounted above it, or not reading at all) measures one
            // that would be believed into the arm's model.
            if let Some(t) = w.nominal_tool.filter(|t| t.mass > 0.0)
                && (w.mass - t.mass).abs() > TOOL_MASS_DOUBT * t.mass
            {
                return Err(refuse(
                    format!("{field}.mass"),
                    format!(
                        "{:.3} kg measured against the datasheet's {:.3} kg: more than {:.0} % off; \
                         does the sensor sit under the tool?",
                        w.mass,
                        t.mass,
                        TOOL_MASS_DOUBT * 100.0
                    ),
                ));
            }
        }
        for (k, b) in self.bases.iter().enumerate() {
            let field = format!("bases[{k}]");
            if b.arm == 0 {
                return Err(refuse(format!("{field}.arm"), "arm 0 is the reference"));
            }
            arm(field.clone(), b.arm, &b.model, b.at)?;
            finite(&format!("{field}.correction.xyz"), &b.correction.xyz)?;
            finite(&format!("{field}.correction.rpy"), &b.correction.rpy)?;
        }
        if let Some(p) = &self.payload {
            if !(p.mass.is_finite() && p.mass > 0.0) {
                return Err(refuse("payload.mass", "must be positive"));
            }
            finite("payload.com", &p.com)?;
            finite("payload.inertia", &p.inertia)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell() -> CellNow {
        let tool = Some(NominalTool {
            mass: 1.0,
            com: [0.0, 0.0, 0.05],
        });
        let arm = || ArmNow {
            model: "ur5".into(),
            tool,
            changed_at: 1_766_000_000.0,
        };
        CellNow {
            scenario: "two-arm-uncalibrated".into(),
            arms: vec![arm(), arm()],
        }
    }

    fn file() -> CalibrationFile {
        CalibrationFile {
            version: VERSION,
            scenario: "two-arm-uncalibrated".into(),
            wrist: vec![WristEntry {
                arm: 0,
                at: 1_766_588_400.0,
                model: "ur5".into(),
                nominal_tool: cell().arms[0].tool,
                bias: [1.5, -2.0, 3.0, 0.05, -0.08, 0.03],
                mass: 1.15,
                com: [0.004, -0.003, 0.052],
                residual: [0.005, 0.0003],
            }],
            bases: vec![BaseEntry {
                arm: 1,
                at: 1_766_588_460.0,
                model: "ur5".into(),
                correction: PoseEntry {
                    xyz: [-0.02, 0.02, 0.0],
                    rpy: [0.01, -0.02, 0.03],
                },
                std: [2e-6, 3e-6],
                residual: [1.2e-6, 1.8e-6],
            }],
            payload: Some(PayloadEntry {
                at: 1_766_588_500.0,
                mass: 6.0,
                com: [0.03, -0.01, 0.02],
                inertia: [0.1, 0.0, 0.0, 0.065, 0.0, 0.125],
                residual: [0.33, 0.013],
            }),
        }
    }

    #[test]
    fn a_file_round_trips_and_fits_its_cell() {
        let f = file();
        let back = CalibrationFile::parse(&f.to_text()).unwrap();
        assert_eq!(back, f);
        back.check(&cell()).unwrap();
        // The module's example is a valid file for this cell.
        let doc = include_str!("file.rs")
            .lines()
            .skip_while(|l| !l.starts_with("//! ```toml"))
            .skip(1)
            .take_while(|l| !l.starts_with("//! ```"))
            .map(|l| l.trim_start_matches("//!").trim_start_matches(' '))
            .collect::<Vec<_>>()
            .join("\n");
        CalibrationFile::parse(&doc)
            .unwrap()
            .check(&cell())
            .unwrap();
    }

    #[test]
    fn a_file_for_another_cell_or_malformed_is_refused_naming_the_field() {
        let c = cell();
        let mut f = file();
        f.scenario = "two-arm-real".into();
        assert_eq!(f.check(&c).unwrap_err().field, "scenario");
        let mut f = file();
        f.wrist[0].model = "fr3".into();
        let e = f.check(&c).unwrap_err();
        assert!(
            e.field == "wrist[0].model" && e.reason.contains("`fr3`"),
            "{e}"
        );
        let mut f = file();
        f.wrist[0].nominal_tool = Some(NominalTool {
            mass: 1.2,
            com: [0.0, 0.0, 0.05],
        });
        assert_eq!(f.check(&c).unwrap_err().field, "wrist[0].nominal_tool");
        let mut f = file();
        f.wrist[0].mass = 0.01;
        let e = f.check(&c).unwrap_err();
        assert!(
            e.field == "wrist[0].mass" && e.reason.contains("under the tool"),
            "{e}"
        );
        let mut f = file();
        f.bases[0].arm = 0;
        assert_eq!(f.check(&c).unwrap_err().field, "bases[0].arm");
        let mut f = file();
        f.bases[0].arm = 3;
        assert!(
            f.check(&c)
                .unwrap_err()
                .reason
                .contains("the cell has 2 arms")
        );
        let mut f = file();
        f.wrist[0].bias[4] = f64::NAN;
        assert_eq!(f.check(&c).unwrap_err().field, "wrist[0].bias[4]");
        let mut f = file();
        f.payload.as_mut().unwrap().mass = -1.0;
        assert_eq!(f.check(&c).unwrap_err().field, "payload.mass");
        let mut older = cell();
        older.arms[1].changed_at = 1_766_588_461.0;
        let e = file().check(&older).unwrap_err();
        assert!(
            e.field == "bases[0].at" && e.reason.contains("calibrate again"),
            "{e}"
        );
        let mut f = file();
        f.version = 2;
        assert_eq!(f.check(&c).unwrap_err().field, "version");
        let e = CalibrationFile::parse("version = 1\nscenario = \"x\"\nwrist = 3\n").unwrap_err();
        assert_eq!(e.field, "file");
        let e =
            CalibrationFile::parse("version = 1\nscenario = \"x\"\nsurprise = 1\n").unwrap_err();
        assert!(e.reason.contains("surprise"), "{e}");
    }
}
