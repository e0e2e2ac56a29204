//! What `sim launch` is asked to do.

use std::path::PathBuf;

use coop_link::FaultArgs;

use super::chaos::ChaosOptions;

/// The coordinator's latency remedies a launch turns on (`coordinator
/// --compensation --schedule --command-validity`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Remedies {
    /// Latency compensation (`[network] compensation`).
    pub compensation: bool,
    /// Gains scheduled on the round trip (`[schedule] enabled`).
    pub schedule: bool,
    /// Every command valid exactly this long, ms, instead of the measured validity.
    pub command_validity_ms: Option<f64>,
}

/// What `sim launch` is asked to do.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Output folder (default `runs/NAME-launch`).
    pub out: Option<PathBuf>,
    /// Override of the scenario's duration, s.
    pub duration: Option<f64>,
    /// Write `run.mcap`.
    pub record: bool,
    /// Faults applied by every process to its own traffic (each with its own seed);
    /// outages go to the coordinator.
    pub faults: FaultArgs,
    /// Show the live status line.
    pub live: bool,
    /// Every session on Zenoh's low-latency transport.
    pub low_latency: bool,
    /// SCHED_FIFO priority of the launched processes (None: normal priority).
    pub rt_priority: Option<i32>,
    /// Every session on mutual TLS with the cell's access control
    /// (`coop_link::secure`; certificates made in `OUT/certs`).
    pub secure: bool,
    /// kill -9 of the coordinator and agents at random moments, each restarted.
    pub chaos: Option<ChaosOptions>,
    /// The coordinator answers every arm at once when all states are in (rule 0,
    /// gathered) instead of each on its arrival.
    pub gathered: bool,
    /// The coordinator's latency remedies, as `sim run` has them: prediction over
    /// each state's age, and gains scheduled on the round trip.
    pub remedies: Remedies,
    /// Serve the live 3D view (`coop-view`) on this port.
    pub view: Option<u16>,
    /// Run the ROS 2 bridge (`coop-ros`) with its ROS side listening on this port.
    pub ros: Option<u16>,
    /// The cell's calibration file: the agents and the coordinator believe it when
    /// it exists, and the coordinator writes every calibration task's result into
    /// it (None: `OUT/<name>.calibration.toml`, fresh for the launch and written by
    /// the coordinator alone).
    pub calibration: Option<PathBuf>,
    /// The world to run: coop's own (`sim world`), or MuJoCo's
    /// (`worlds/mujoco/world.py`, docs/worlds.md) run by this Python.
    pub mujoco: Option<PathBuf>,
    /// How the MuJoCo world's closed grippers hold the object.
    pub mujoco_grasp: MujocoGrasp,
}

/// How a closed gripper holds the object in the MuJoCo world (docs/worlds.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum MujocoGrasp {
    /// Its two fingers, by friction (`[grasp.fingers]`), on the compliant mount.
    #[default]
    Contact,
    /// coop's grasp spring, as coop's own world holds it.
    Spring,
}

impl MujocoGrasp {
    /// The world's `--grasp` value.
    pub fn name(self) -> &'static str {
        match self {
            Self::Contact => "contact",
            Self::Spring => "spring",
        }
    }
}

/// The Python that runs the MuJoCo world: `COOP_MUJOCO_PYTHON` (or the tests'
/// `COOP_FRANKA_PYTHON`), or the venv of scripts/franka-sim-test.sh in the `target/`
/// folder `sim` was built into; refused with the way out when it lacks a module.
pub fn mujoco_python() -> anyhow::Result<PathBuf> {
    let named =
        std::env::var_os("COOP_MUJOCO_PYTHON").or_else(|| std::env::var_os("COOP_FRANKA_PYTHON"));
    let python = match named {
        Some(p) => PathBuf::from(p),
        None => {
            let exe = std::env::current_exe()?;
            let target = exe.parent().and_then(|d| d.parent());
            target
                .map(|t| t.join("franka-sim/bin/python"))
                .unwrap_or_else(|| PathBuf::from("python3"))
        }
    };
    let ok = std::process::Command::new(&python)
        .args(["-c", "import mujoco, numpy, zenoh, cbor2"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        anyhow::bail!(
            "--world mujoco: {} lacks mujoco, numpy, eclipse-zenoh or cbor2: run scripts/franka-sim-test.sh --install-only (it makes target/franka-sim), or set COOP_MUJOCO_PYTHON",
            python.display()
        );
    }
    Ok(python)
}
