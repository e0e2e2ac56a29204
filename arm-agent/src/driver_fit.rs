//! Whether a robot's driver fits the agent before it is given torques: a driver that
//! measures no wrist wrench needs the agent to estimate one, and a robot that serves
//! its own model (an FR3's URDF) must be the arm the scenario validated its tasks for.
//! Plain functions of models and settings, so the rules run in tests as in the
//! process that connects to the robot.

use arm_dynamics::{ArmDynamics, ArmModel, StateError};
use coop_hardware::{DriverInfo, WrenchFrom};

use crate::estimation::{EstimationConfig, WrenchSource};

/// The served model may put the tip this far from the scenario's, m.
pub const TIP_TOLERANCE_M: f64 = 1e-3;
/// …and its gravity torques this far from the scenario's on any joint, N·m.
pub const GRAVITY_TOLERANCE_NM: f64 = 0.5;

/// How far apart two models of one arm are at a configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disagreement {
    /// Distance between the tips, m.
    pub tip_m: f64,
    /// Largest difference of the gravity torques over the joints, N·m.
    pub gravity_nm: f64,
}

/// Why a driver does not fit the agent.
#[derive(Debug, thiserror::Error)]
pub enum Misfit {
    /// The driver measures no wrench and the agent was not told to estimate one.
    #[error(
        "arm {arm}: {driver} measures no wrist wrench; set [agent.estimation] \
         wrench_source = \"observer\" (the momentum observer) in the scenario"
    )]
    NoWrench {
        /// The arm.
        arm: u16,
        /// The driver's name.
        driver: String,
    },
    /// The served model has another number of joints.
    #[error("arm {arm}: {served_by} has {served} joints, the scenario's model {scenario}")]
    Joints {
        /// The arm.
        arm: u16,
        /// Where the served model came from.
        served_by: String,
        /// Its joints.
        served: usize,
        /// The scenario's.
        scenario: usize,
    },
    /// A model cannot be evaluated at the configuration.
    #[error("arm {arm}: comparing {served_by} with the scenario's model: {error}")]
    Unusable {
        /// The arm.
        arm: u16,
        /// Where the served model came from.
        served_by: String,
        /// Why.
        error: StateError,
    },
    /// The served model is another arm than the scenario's.
    #[error(
        "arm {arm}: {served_by} is not the scenario's model: tips {:.1} mm apart, gravity \
         {:.2} N·m apart at the start configuration (at most {:.1} mm and {:.2} N·m); \
         update [[arms]] model from the robot",
        .apart.tip_m * 1e3, .apart.gravity_nm, TIP_TOLERANCE_M * 1e3, GRAVITY_TOLERANCE_NM
    )]
    OtherArm {
        /// The arm.
        arm: u16,
        /// Where the served model came from.
        served_by: String,
        /// How far apart.
        apart: Disagreement,
    },
}

/// A driver that delivers no wrench needs arm `arm`'s agent to estimate one.
pub fn check_wrench(
    info: &DriverInfo,
    arm: u16,
    estimation: &EstimationConfig,
) -> Result<(), Misfit> {
    if info.wrench == WrenchFrom::Nothing && estimation.wrench_source != WrenchSource::Observer {
        return Err(Misfit::NoWrench {
            arm,
            driver: info.name.clone(),
        });
    }
    Ok(())
}

/// How far apart `a` and `b` are at `q` (at rest): the tips and the gravity torques.
pub fn disagreement(a: &ArmModel, b: &ArmModel, q: &[f64]) -> Result<Disagreement, StateError> {
    let (mut da, mut db) = (ArmDynamics::new(a.clone()), ArmDynamics::new(b.clone()));
    let qd = vec![0.0; q.len()];
    da.update(q, &qd)?;
    db.update(q, &qd)?;
    Ok(Disagreement {
        tip_m: (da.tip_pose().translation.vector - db.tip_pose().translation.vector).norm(),
        gravity_nm: (da.gravity_torques() - db.gravity_torques()).amax(),
    })
}

/// The model a robot served (`source` says where from) is the scenario's for arm
/// `arm`: the tips within [`TIP_TOLERANCE_M`] and gravity within
/// [`GRAVITY_TOLERANCE_NM`] at the start configuration `q`. Returns how far apart.
pub fn check_served_model(
    arm: u16,
    (scenario, served, source): (&ArmModel, &ArmModel, &str),
    q: &[f64],
) -> Result<Disagreement, Misfit> {
    if scenario.dof() != served.dof() {
        return Err(Misfit::Joints {
            arm,
            served_by: source.into(),
            served: served.dof(),
            scenario: scenario.dof(),
        });
    }
    let apart = disagreement(scenario, served, q).map_err(|error| Misfit::Unusable {
        arm,
        served_by: source.into(),
        error,
    })?;
    // Written so that a NaN refuses too.
    if !(apart.tip_m <= TIP_TOLERANCE_M && apart.gravity_nm <= GRAVITY_TOLERANCE_NM) {
        return Err(Misfit::OtherArm {
            arm,
            served_by: source.into(),
            apart,
        });
    }
    Ok(apart)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ur5() -> ArmModel {
        arm_dynamics::load_dh_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/arms/ur5.toml"
        ))
        .unwrap()
    }

    const Q: [f64; 6] = [0.1, -1.2, 1.4, -0.3, 0.8, 0.0];
    const SOURCE: &str = "the URDF the robot serves";

    #[test]
    fn a_driver_without_a_wrench_needs_the_observer() {
        let info = DriverInfo {
            name: "a bare arm".into(),
            rate_hz: 1000.0,
            wrench: WrenchFrom::Nothing,
            gravity: coop_hardware::Gravity::InTorques,
            description: None,
        };
        let mut estimation = EstimationConfig::default();
        let e = check_wrench(&info, 2, &estimation).unwrap_err();
        assert_eq!(
            e.to_string(),
            "arm 2: a bare arm measures no wrist wrench; set [agent.estimation] \
             wrench_source = \"observer\" (the momentum observer) in the scenario"
        );
        estimation.wrench_source = WrenchSource::Observer;
        check_wrench(&info, 2, &estimation).unwrap();
        let sensed = DriverInfo {
            wrench: WrenchFrom::WristSensor,
            ..info
        };
        check_wrench(&sensed, 2, &EstimationConfig::default()).unwrap();
    }

    #[test]
    fn the_same_arm_passes_and_says_how_close() {
        let apart = check_served_model(0, (&ur5(), &ur5(), SOURCE), &Q).unwrap();
        assert_eq!(apart.tip_m, 0.0);
        assert_eq!(apart.gravity_nm, 0.0);
    }

    #[test]
    fn a_forearm_2_mm_longer_is_another_arm() {
        let mut served = ur5();
        let mut at = served.joints[2].origin;
        at.translation.vector *= 1.0 + 2e-3 / at.translation.vector.norm().max(1e-9);
        served.joints[2].origin = at;
        let e = check_served_model(1, (&ur5(), &served, SOURCE), &Q).unwrap_err();
        let Misfit::OtherArm { apart, .. } = &e else {
            panic!("{e}")
        };
        assert!(apart.tip_m > TIP_TOLERANCE_M, "{apart:?}");
        let text = e.to_string();
        assert!(
            text.starts_with("arm 1: the URDF the robot serves is not"),
            "{text}"
        );
        assert!(text.contains("update [[arms]] model"), "{text}");
    }

    #[test]
    fn a_heavier_served_arm_fails_on_gravity_alone() {
        let mut served = ur5();
        // A 1 kg payload left on the flange's model: the tips agree, gravity does not.
        let last = served.bodies.len() - 1;
        served.bodies[last].mass += 1.0;
        let e = check_served_model(0, (&ur5(), &served, SOURCE), &Q).unwrap_err();
        let Misfit::OtherArm { apart, .. } = e else {
            panic!("{e}")
        };
        assert!(
            apart.tip_m < 1e-12 && apart.gravity_nm > GRAVITY_TOLERANCE_NM,
            "{apart:?}"
        );
    }

    #[test]
    fn another_number_of_joints_or_an_unusable_configuration_is_refused() {
        let mut served = ur5();
        served.joints.pop();
        served.bodies.pop();
        let e = check_served_model(0, (&ur5(), &served, SOURCE), &Q).unwrap_err();
        assert!(
            matches!(
                e,
                Misfit::Joints {
                    served: 5,
                    scenario: 6,
                    ..
                }
            ),
            "{e}"
        );
        let q = [f64::NAN; 6];
        let e = check_served_model(0, (&ur5(), &ur5(), SOURCE), &q).unwrap_err();
        assert!(matches!(e, Misfit::Unusable { .. }), "{e}");
    }
}
