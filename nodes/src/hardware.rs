//! The agent's hardware, chosen by the scenario (`[[arms]] driver`): the checks that
//! a driver and the agent's settings fit, and the drivers behind cargo features.

use arm_agent::{AgentConfig, WrenchSource};
use arm_dynamics::{ArmDynamics, ArmModel};
use coop_hardware::{Driver, DriverInfo, WrenchFrom};
use coop_scenario::ArmSpec;

/// A driver that delivers no wrench needs the agent to estimate one.
pub fn check_wrench(info: &DriverInfo, config: &AgentConfig, arm: u16) -> anyhow::Result<()> {
    if info.wrench == WrenchFrom::Nothing
        && config.estimation.wrench_source != WrenchSource::Observer
    {
        anyhow::bail!(
            "arm {arm}: {} measures no wrist wrench; set [agent.estimation] \
             wrench_source = \"observer\" (the momentum observer) in the scenario",
            info.name
        );
    }
    Ok(())
}

/// How far apart two models of one arm are at `q`: the tips (m) and the gravity
/// torques (largest difference, N·m).
pub fn disagreement(a: &ArmModel, b: &ArmModel, q: &[f64]) -> anyhow::Result<(f64, f64)> {
    anyhow::ensure!(a.dof() == b.dof(), "{} joints against {}", a.dof(), b.dof());
    let (mut da, mut db) = (ArmDynamics::new(a.clone()), ArmDynamics::new(b.clone()));
    let qd = vec![0.0; q.len()];
    da.update(q, &qd)?;
    db.update(q, &qd)?;
    let tip = (da.tip_pose().translation.vector - db.tip_pose().translation.vector).norm();
    let g = (da.gravity_torques() - db.gravity_torques()).amax();
    Ok((tip, g))
}

/// An FR3 at `address`: connected, its model read from the URDF it serves and
/// checked against the scenario's (the tips within 1 mm, gravity within 0.5 N·m at
/// the start configuration), so the agent's model is the robot's.
#[cfg(feature = "franka")]
pub fn franka(
    spec: &ArmSpec,
    arm: u16,
    address: &str,
    realtime: bool,
    robot_wrench: bool,
) -> anyhow::Result<(Box<dyn Driver>, ArmModel)> {
    use anyhow::Context;
    let mut options = coop_franka::Fr3Options::new(address);
    options.realtime = realtime;
    options.robot_wrench = robot_wrench;
    let driver = coop_franka::Fr3Driver::connect(options)?;
    let urdf = driver
        .info()
        .description
        .clone()
        .context("the FR3 served no URDF")?;
    let source = format!("the URDF the FR3 at {address} serves");
    let served = spec
        .fit_urdf(&urdf, &source)
        .map_err(|e| anyhow::anyhow!("arm {arm}: {source}: {e}"))?;
    let (tip, g) = disagreement(&spec.model, &served, &spec.q_start)
        .with_context(|| format!("arm {arm}: comparing {source} with the scenario's model"))?;
    if tip > 1e-3 || g > 0.5 {
        anyhow::bail!(
            "arm {arm}: {source} is not the scenario's model: tips {:.1} mm apart, gravity \
             {g:.2} N·m apart at the start configuration; update [[arms]] model from the robot",
            tip * 1e3
        );
    }
    eprintln!(
        "arm-agent {arm}: model from {source} (the scenario's within {:.2} mm, {g:.1e} N·m)",
        tip * 1e3
    );
    Ok((Box::new(driver), served))
}

/// Without the `franka` feature: a clear refusal.
#[cfg(not(feature = "franka"))]
pub fn franka(
    _spec: &ArmSpec,
    arm: u16,
    _address: &str,
    _realtime: bool,
    _robot_wrench: bool,
) -> anyhow::Result<(Box<dyn Driver>, ArmModel)> {
    anyhow::bail!(
        "arms[{arm}].driver = \"franka\", but this agent was built without the `franka` \
         feature: cargo build --release -p coop-nodes --features franka"
    )
}
