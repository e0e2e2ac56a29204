//! coop's simulator: the physical world the cores are tested against, and the
//! closed loop in simulated time.
//!
//! # Layout
//! - [`scenario`]: scenario files (re-export of the `coop-scenario` crate).
//! - [`world`]: arms (plant dynamics), the object, compliant grasps held by grippers;
//!   semi-implicit Euler.
//! - [`body`]: the rigid object's state.
//! - [`contact`]: the object on support surfaces (tables): penalty contact, sticking
//!   Coulomb friction.
//! - [`plant`]: the plant's arms against the model — masses, centres of mass and
//!   tool off; friction, actuator lag, torque ripple.
//! - [`real_arm`]: imperfections and remedies as switches on a scenario.
//! - [`sensors`]: encoders (noise, resolution, no velocities) and wrist
//!   force/torque sensors (noise, bias, drift, tool weight, low-pass).
//! - [`closed_loop`]: agents, coordinator and world in one deterministic loop.
//! - [`lockstep`]: a cell's cores without a world, stepped together in simulated time
//!   (the fuzzer, the allocation test, the cycle benches and the coordinator's tests).
//! - [`sim_arm`]: each agent's simulated robot behind the `coop_hardware::Driver`
//!   trait (gravity compensated by the robot, robot-side faults, recovery).
//! - [`metrics`]: `metrics.json` and the per-cycle trace.
//! - [`record`]: the MCAP record of a run (JSON-schema'd JSON channels).
//! - [`replay`]: `sim replay` — a record's inputs fed to a coordinator core again,
//!   its commands compared with the recorded ones.
//! - [`report`]: draws `report.png`.
//! - [`world_core`]: the world on a real-time schedule, sans-IO (periods, steps,
//!   brakes, what it measures).
//! - [`world_node`]: its Zenoh shell (`sim world`).
//! - [`mjcf`]: the cell as a MuJoCo model (`sim mjcf`), for a second world that
//!   shares none of this code (`worlds/mujoco/`, docs/worlds.md).
//!
//! The binary `sim` (`src/main.rs`) is the command-line shell: `sim run FILE`.

pub mod body;
pub mod calibration_truth;
pub mod cli;
pub mod closed_loop;
pub mod contact;
pub mod launch;
pub mod lockstep;
pub mod metrics;
pub mod mjcf;
pub mod network;
pub mod network_args;
pub mod plant;
pub mod real_arm;
pub mod record;
pub mod replay;
pub mod report;
pub mod sensors;
pub mod sim_arm;
pub mod sweep;
pub mod truth_clearance;
pub mod world;
pub mod world_core;
pub mod world_node;

pub use closed_loop::{ClosedLoop, NoObserver, Observer, RunError, run};
pub use coop_scenario as scenario;
pub use coop_scenario::{Scenario, ScenarioError};
pub use metrics::Metrics;
