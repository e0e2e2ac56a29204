//! The agent's hardware, chosen by the scenario (`[[arms]] driver`): the drivers
//! behind cargo features (the rules they must pass: `arm_agent::driver_fit`).

use arm_dynamics::ArmModel;
use coop_hardware::Driver;
use coop_scenario::ArmSpec;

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
    let apart = arm_agent::driver_fit::check_served_model(
        arm,
        (&spec.model, &served, &source),
        &spec.q_start,
    )?;
    eprintln!(
        "arm-agent {arm}: model from {source} (the scenario's within {:.2} mm, {:.1e} N·m)",
        apart.tip_m * 1e3,
        apart.gravity_nm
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
