//! A wrist calibration believed while the agent runs (`AgentInput::WristCalibration`):
//! the coordinator's `calibrate wrist` task measured this arm's sensor bias and its
//! tool; from then on the sensor's zero is that bias (fixed: no more tare) and the
//! tool is the measured one, in the weight taken off every reading and in the
//! model's last body (gravity, Λ, μ). Refused, with the reason, for another arm,
//! non-finite values, a tool more than [`TOOL_MASS_DOUBT`] off the configured one,
//! an agent that takes no tool weight off, or a closed gripper (the reading then
//! carries the object; the coordinator sends it with the tools free).

use arm_dynamics::{ArmDynamics, RigidInertia};
use coop_protocol::calibration::{TOOL_MASS_DOUBT, WristReport};
use nalgebra::{Vector3, Vector6};

use super::AgentCore;
use crate::events::AgentEvent;

/// Why a wrist calibration was not believed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationRefused {
    /// It is another arm's.
    #[error("the calibration of arm {got}, and this is arm {this}")]
    OtherArm {
        /// The arm it names.
        got: u16,
        /// This agent's arm.
        this: u16,
    },
    /// A value is NaN or infinite, or the mass not positive.
    #[error("{0} is not a finite (positive) number")]
    NotFinite(&'static str),
    /// The agent takes no tool weight off its readings: there is no tool to correct.
    #[error("this agent takes no tool weight off its readings (estimation.tool_weight off)")]
    NoTool,
    /// The measured tool is too far from the configured one.
    #[error(
        "a tool of {measured:.3} kg measured against the configured {configured:.3} kg: more than {:.0} % off",
        TOOL_MASS_DOUBT * 100.0
    )]
    ToolDoubt {
        /// Measured, kg.
        measured: f64,
        /// Configured, kg.
        configured: f64,
    },
    /// The gripper is closed: the sensor carries what it holds.
    #[error("the gripper is closed: a calibration is believed with the tool free")]
    GripperClosed,
}

impl AgentCore {
    /// Believes `report`, or says why not (counted and reported as an event too).
    pub(super) fn handle_wrist_calibration(
        &mut self,
        now_ns: u64,
        report: &WristReport,
    ) -> Result<(), CalibrationRefused> {
        let checked = self.check_calibration(report).and_then(|tool| {
            self.believe_tool(tool, Vector6::from(report.bias))
                .then_some(tool)
                .ok_or(CalibrationRefused::NotFinite("the model with that tool"))
        });
        match &checked {
            Ok(_) => {
                self.stats.calibrations_applied += 1;
                self.push_event(AgentEvent::CalibrationApplied {
                    at_ns: now_ns,
                    mass: report.tool_mass,
                });
            }
            Err(e) => {
                self.stats.calibrations_refused += 1;
                self.push_event(AgentEvent::CalibrationRefused {
                    at_ns: now_ns,
                    error: e.clone(),
                });
            }
        }
        checked.map(|_| ())
    }

    /// The measured tool `report` describes, if it may be believed.
    fn check_calibration(&self, report: &WristReport) -> Result<RigidInertia, CalibrationRefused> {
        if report.arm != self.config.arm {
            return Err(CalibrationRefused::OtherArm {
                got: report.arm,
                this: self.config.arm,
            });
        }
        if !report.bias.iter().all(|v| v.is_finite()) {
            return Err(CalibrationRefused::NotFinite("bias"));
        }
        if !(report.tool_mass.is_finite() && report.tool_mass > 0.0) {
            return Err(CalibrationRefused::NotFinite("tool_mass"));
        }
        if !report.tool_com.iter().all(|v| v.is_finite()) {
            return Err(CalibrationRefused::NotFinite("tool_com"));
        }
        let Some(configured) = self.config.estimation.tool else {
            return Err(CalibrationRefused::NoTool);
        };
        if (report.tool_mass - configured.mass).abs() > TOOL_MASS_DOUBT * configured.mass {
            return Err(CalibrationRefused::ToolDoubt {
                measured: report.tool_mass,
                configured: configured.mass,
            });
        }
        if !self.estimator.gripper_open() {
            return Err(CalibrationRefused::GripperClosed);
        }
        Ok(RigidInertia {
            mass: report.tool_mass,
            com: Vector3::from(report.tool_com),
            // The fit sees no inertia: the configured one stands.
            inertia: configured.inertia,
        })
    }

    /// The tool `tool` and the sensor bias `bias` from now on: the zero, the weight
    /// taken off, and the model's last body (the configured tool out, this one in),
    /// the model brought to the arm's current state at once (τ may be due before
    /// the next sample).
    fn believe_tool(&mut self, tool: RigidInertia, bias: Vector6<f64>) -> bool {
        let mut model = self.dynamics.model().clone();
        let tip = model.tip;
        if let (Some(old), Some(body)) = (self.config.estimation.tool, model.bodies.last_mut()) {
            *body = body.removed(&old.transformed(&tip)).unwrap_or(*body);
            *body = body.combined(&tool.transformed(&tip));
        }
        let (q, qd) = (self.dynamics.q().clone(), self.dynamics.qd().clone());
        let mut dynamics = ArmDynamics::new(model);
        dynamics.set_gravity(Vector3::from(self.config.gravity));
        if dynamics.update(q.as_slice(), qd.as_slice()).is_err() {
            return false;
        }
        self.dynamics = dynamics;
        self.config.estimation.tool = Some(tool);
        self.config.estimation.wrist_bias = Some(bias);
        self.estimator.believe_wrist(tool, bias);
        true
    }
}
