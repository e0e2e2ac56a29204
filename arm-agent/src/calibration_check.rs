//! Whether a calibration handed to the running agent may be believed
//! (`AgentInput::Calibration`); the core applies what passes.
//! - **A wrist calibration**: the coordinator's `calibrate wrist` task measured this
//!   arm's sensor bias and its tool; from then on the sensor's zero starts at that
//!   bias (a configured tare goes on from it while the gripper is open, following
//!   the sensor's drift) and the tool is the measured one, in the weight taken off
//!   every reading and in the model's last body (gravity, Λ, μ; through
//!   `ArmModel::with_tool`). Refused for another arm, non-finite values, a tool more
//!   than [`TOOL_MASS_DOUBT`] off the configured one, an agent that takes no tool
//!   weight off, or a closed gripper (the reading then carries the object; the
//!   coordinator sends it with the tools free).
//! - **A base correction**: `calibrate bases` measured where this arm's base truly is
//!   relative to arm 0's; from then on the model's base is X · the configured one.
//!   Refused for another arm, non-finite values, or a correction larger than
//!   [`BASE_DOUBT`] (another mounting, not a hand-measured one's error). Believed with
//!   the gripper closed too: the procedure ends holding the object.

use arm_dynamics::RigidInertia;
use coop_protocol::calibration::{
    ArmCalibration, BASE_DOUBT, BaseReport, TOOL_MASS_DOUBT, WristReport,
};
use nalgebra::{Isometry3, Vector3};

/// Why a calibration was not believed.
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
    /// The base correction is larger than a mounting's error.
    #[error(
        "a base correction of {position:.4} m and {angle:.4} rad: more than {:.3} m or {:.3} rad",
        BASE_DOUBT[0],
        BASE_DOUBT[1]
    )]
    BaseDoubt {
        /// Its translation, m.
        position: f64,
        /// Its rotation angle, rad.
        angle: f64,
    },
}

/// Whether `calibration` is for arm `arm` (each kind is checked further below).
pub fn for_arm(calibration: &ArmCalibration, arm: u16) -> Result<(), CalibrationRefused> {
    match calibration.arm() {
        got if got == arm => Ok(()),
        got => Err(CalibrationRefused::OtherArm { got, this: arm }),
    }
}

/// The correction X (the arm's true base is X · the configured one, world frame)
/// `report` describes, if the agent may believe it (its arm checked by [`for_arm`]).
pub fn base(report: &BaseReport) -> Result<Isometry3<f64>, CalibrationRefused> {
    let c = &report.correction;
    if !c
        .position
        .iter()
        .chain(&c.orientation)
        .all(|v| v.is_finite())
    {
        return Err(CalibrationRefused::NotFinite("correction"));
    }
    if c.orientation.iter().map(|v| v * v).sum::<f64>() < 0.5 {
        return Err(CalibrationRefused::NotFinite(
            "correction.orientation (not a rotation)",
        ));
    }
    let x = c.to_isometry();
    let (position, angle) = (x.translation.vector.norm(), x.rotation.angle());
    if position > BASE_DOUBT[0] || angle > BASE_DOUBT[1] {
        return Err(CalibrationRefused::BaseDoubt { position, angle });
    }
    Ok(x)
}

/// The measured tool `report` describes, if the agent (its arm checked by
/// [`for_arm`]), configured with `configured` (the tool whose weight it takes off)
/// and its gripper last asked to open (`open`), may believe it.
pub fn wrist(
    report: &WristReport,
    configured: Option<RigidInertia>,
    open: bool,
) -> Result<RigidInertia, CalibrationRefused> {
    if !report.bias.iter().all(|v| v.is_finite()) {
        return Err(CalibrationRefused::NotFinite("bias"));
    }
    if !(report.tool_mass.is_finite() && report.tool_mass > 0.0) {
        return Err(CalibrationRefused::NotFinite("tool_mass"));
    }
    if !report.tool_com.iter().all(|v| v.is_finite()) {
        return Err(CalibrationRefused::NotFinite("tool_com"));
    }
    let Some(configured) = configured else {
        return Err(CalibrationRefused::NoTool);
    };
    if (report.tool_mass - configured.mass).abs() > TOOL_MASS_DOUBT * configured.mass {
        return Err(CalibrationRefused::ToolDoubt {
            measured: report.tool_mass,
            configured: configured.mass,
        });
    }
    if !open {
        return Err(CalibrationRefused::GripperClosed);
    }
    Ok(RigidInertia {
        mass: report.tool_mass,
        com: Vector3::from(report.tool_com),
        // The fit sees no inertia: the configured one stands.
        inertia: configured.inertia,
    })
}
