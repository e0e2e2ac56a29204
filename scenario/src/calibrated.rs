//! The calibration file and the scenario (`docs/calibration.md`): what the cell is
//! now (for a file's check), a calibration's report written into the file, and a
//! file applied to what the controller believes — each arm's base, its tool (the
//! model's last body and the weight its agent takes off), its wrist sensor's zero,
//! the payload's mass and inertia. Never to the world: a simulated run builds its
//! world from the scenario as written and its controller from the calibrated copy.

use std::path::Path;

use arm_dynamics::RigidInertia;
use coop_calibration::file::{
    ArmNow, BaseEntry, CalibrationFile, CellNow, NominalTool, PayloadEntry, PoseEntry, VERSION,
    WristEntry,
};
use coop_protocol::calibration::CalibrationReport;
use nalgebra::{Matrix3, Vector3};

use crate::{Scenario, ScenarioError};

/// When `path` last changed, s since the Unix epoch (0: not known).
fn changed_at(path: &Path) -> f64 {
    std::fs::metadata(path)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0.0, |d| d.as_secs_f64())
}

impl Scenario {
    /// What the cell is now: its name, each arm's model, tool and when its model
    /// file last changed.
    pub fn cell_now(&self) -> CellNow {
        CellNow {
            scenario: self.name.clone(),
            arms: self
                .arms
                .iter()
                .map(|a| ArmNow {
                    model: a.model.name.clone(),
                    tool: a.tool.map(|t| NominalTool {
                        mass: t.mass,
                        com: t.com.into(),
                    }),
                    changed_at: changed_at(&a.model_file),
                })
                .collect(),
        }
    }

    /// A calibration file for this cell with nothing in it yet.
    pub fn empty_calibration(&self) -> CalibrationFile {
        CalibrationFile {
            version: VERSION,
            scenario: self.name.clone(),
            wrist: Vec::new(),
            bases: Vec::new(),
            payload: None,
        }
    }

    /// `report`, made at `at` (s since the Unix epoch), written into `file`: each
    /// entry replaces the one of the same arm (or the payload).
    pub fn record_calibration(
        &self,
        file: &mut CalibrationFile,
        report: &CalibrationReport,
        at: f64,
    ) {
        let model = |i: usize| self.arms[i].model.name.clone();
        match report {
            CalibrationReport::Wrist(arms) => {
                for r in arms {
                    let arm = usize::from(r.arm);
                    file.wrist.retain(|w| w.arm != arm);
                    file.wrist.push(WristEntry {
                        arm,
                        at,
                        model: model(arm),
                        nominal_tool: self.arms[arm].tool.map(|t| NominalTool {
                            mass: t.mass,
                            com: t.com.into(),
                        }),
                        bias: r.bias,
                        mass: r.tool_mass,
                        com: r.tool_com,
                        residual: r.residual,
                    });
                }
                file.wrist.sort_by_key(|w| w.arm);
            }
            CalibrationReport::Bases(arms) => {
                for r in arms {
                    let arm = usize::from(r.arm);
                    let x = r.correction.to_isometry();
                    let (roll, pitch, yaw) = x.rotation.euler_angles();
                    file.bases.retain(|b| b.arm != arm);
                    file.bases.push(BaseEntry {
                        arm,
                        at,
                        model: model(arm),
                        correction: PoseEntry {
                            xyz: x.translation.vector.into(),
                            rpy: [roll, pitch, yaw],
                        },
                        std: r.std,
                        residual: r.residual,
                    });
                }
                file.bases.sort_by_key(|b| b.arm);
            }
            CalibrationReport::Payload(p) => {
                file.payload = Some(PayloadEntry {
                    at,
                    mass: p.mass,
                    com: p.com,
                    inertia: p.inertia,
                    residual: p.residual,
                });
            }
        }
    }

    /// Applies `file` (read from `path`) to what the controller believes, once it is
    /// checked against the cell; a refusal names the file, the field and why.
    pub fn apply_calibration(
        &mut self,
        file: &CalibrationFile,
        path: &Path,
    ) -> Result<(), ScenarioError> {
        file.check(&self.cell_now()).map_err(|e| ScenarioError {
            file: path.to_path_buf(),
            field: Some(e.field),
            reason: e.reason,
        })?;
        for w in &file.wrist {
            let a = &mut self.arms[w.arm];
            let measured = RigidInertia {
                mass: w.mass,
                com: Vector3::from(w.com),
                // The fit sees no inertia: the datasheet's stands.
                inertia: a.tool.map_or_else(Matrix3::zeros, |t| t.inertia),
            };
            // The model's last body: the datasheet's tool out, the measured one in.
            a.model = a.model.clone().with_tool(a.tool.as_ref(), &measured);
            a.tool = Some(measured);
            a.wrist_bias = Some(w.bias);
        }
        for b in &file.bases {
            let c = arm_dynamics::dh::pose_from_xyz_rpy(b.correction.xyz, b.correction.rpy);
            let a = &mut self.arms[b.arm];
            a.model.base = c * a.model.base;
            a.fit.base = c * a.fit.base;
        }
        let ats = file.wrist.iter().map(|w| w.at);
        let ats = ats.chain(file.bases.iter().map(|b| b.at));
        let oldest = ats
            .chain(file.payload.iter().map(|p| p.at))
            .fold(f64::INFINITY, f64::min);
        self.calibration = Some(coop_protocol::calibration::CalibrationStatus {
            wrist: file.wrist.iter().map(|w| w.arm as u16).collect(),
            bases: file.bases.iter().map(|b| b.arm as u16).collect(),
            payload: file.payload.is_some(),
            oldest_at: if oldest.is_finite() { oldest } else { 0.0 },
        });
        if let Some(p) = &file.payload {
            self.object_mass = p.mass;
            // The controller's object is a box about its principal axes: the
            // measured inertia's diagonal (xx, yy, zz).
            self.object_inertia = Vector3::new(p.inertia[0], p.inertia[3], p.inertia[5]);
        }
        Ok(())
    }

    /// Reads the calibration file at `path` (not yet checked against a cell).
    pub fn read_calibration(path: &Path) -> Result<CalibrationFile, ScenarioError> {
        let refuse = |field: Option<String>, reason: String| ScenarioError {
            file: path.to_path_buf(),
            field,
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| refuse(None, e.to_string()))?;
        CalibrationFile::parse(&text).map_err(|e| refuse(Some(e.field), e.reason))
    }

    /// Reads and applies the calibration file at `path`; what it held.
    pub fn load_calibration(&mut self, path: &Path) -> Result<CalibrationFile, ScenarioError> {
        let file = Self::read_calibration(path)?;
        self.apply_calibration(&file, path)?;
        Ok(file)
    }
}
