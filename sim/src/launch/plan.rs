//! The command lines of a launched cell: where each process listens, what it is told,
//! where it writes. Topology (peers do not relay for each other): the launcher listens
//! on L; the world listens on W and connects to L; the coordinator listens on C and
//! connects to L; every agent connects to W, C and L.

use std::path::{Path, PathBuf};

use coop_link::FaultArgs;

use super::options::LaunchOptions;
use crate::scenario::Scenario;

/// Every process's arguments and files.
pub struct Plan {
    /// The launcher's endpoint.
    pub launcher: String,
    /// The world's endpoint.
    pub world_endpoint: String,
    /// The coordinator's endpoint.
    pub coordinator_endpoint: String,
    /// `sim world …`, or the MuJoCo world's arguments (`world_program`).
    pub world: Vec<String>,
    /// The world's program when it is not `sim` (the MuJoCo world's Python).
    pub world_program: Option<PathBuf>,
    /// `sim coordinator …` without its record (see [`Plan::coordinator`]).
    coordinator: Vec<String>,
    /// `sim agent …` per arm.
    pub agents: Vec<Vec<String>>,
    /// `coop-view …`, with `--view`.
    pub view: Option<Vec<String>>,
    /// `coop-ros …`, with `--ros`.
    pub ros: Option<Vec<String>>,
    /// Per-role Zenoh configurations with mutual TLS (`--secure`).
    secure: Option<Vec<(String, PathBuf)>>,
    out: PathBuf,
    record: bool,
}

/// The MuJoCo world's program, in the source tree `sim` was built from.
pub const MUJOCO_WORLD: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../worlds/mujoco/world.py");

/// The coordinator's record of its `life` in `out`.
pub fn record_in(out: &Path, life: u32) -> PathBuf {
    out.join(if life == 0 {
        "coordinator.mcap".to_string()
    } else {
        format!("coordinator-life{life}.mcap")
    })
}

fn fault_args(f: &FaultArgs, seed_offset: u64, with_blackout: bool) -> Vec<String> {
    let mut a = vec![
        "--drop-out".into(),
        f.drop_out.to_string(),
        "--drop-in".into(),
        f.drop_in.to_string(),
        "--delay".into(),
        f.delay.to_string(),
        "--jitter".into(),
        f.jitter.to_string(),
        "--fault-seed".into(),
        (f.fault_seed.wrapping_add(seed_offset)).to_string(),
    ];
    if with_blackout {
        for b in &f.blackout {
            a.push("--blackout".into());
            a.push(format!(
                "arm={},at={}s,for={}s",
                b.arm,
                b.at.as_secs_f64(),
                b.duration.as_secs_f64()
            ));
        }
    }
    a
}

impl Plan {
    /// The plan of `scenario`'s cell for `options`, writing into `out`.
    pub fn new(options: &LaunchOptions, scenario: &Scenario, out: &Path) -> anyhow::Result<Self> {
        let endpoint = || -> anyhow::Result<String> {
            let e = super::children::free_endpoint()?;
            Ok(if options.secure {
                e.replace("tcp/127.0.0.1", "tls/localhost")
            } else {
                e
            })
        };
        let (w, c, l) = (endpoint()?, endpoint()?, endpoint()?);
        let secure = if options.secure {
            let cell = coop_link::secure::Cell {
                prefix: "coop".into(),
                cell: scenario.name.clone(),
                arms: scenario.arms.len() as u16,
                operators: vec!["operator".into()],
            };
            Some(cell.generate(&out.join("certs"), &[])?)
        } else {
            None
        };
        let mut plan = Self {
            launcher: l,
            world_endpoint: w,
            coordinator_endpoint: c,
            world: vec![],
            world_program: options.mujoco.clone(),
            coordinator: vec![],
            agents: vec![],
            view: None,
            ros: None,
            secure,
            out: out.to_path_buf(),
            record: options.record,
        };
        plan.world = match &options.mujoco {
            None => plan.world_args(options, scenario),
            Some(_) => plan.mujoco_world_args(options, scenario)?,
        };
        plan.coordinator = plan.coordinator_args(options, scenario);
        plan.agents = (0..scenario.arms.len() as u16)
            .map(|i| plan.agent_args(options, scenario, i))
            .collect();
        plan.view = options
            .view
            .map(|port| plan.view_args(options, scenario, port));
        plan.ros = options
            .ros
            .map(|port| plan.ros_args(options, scenario, port));
        Ok(plan)
    }

    /// The Zenoh configuration of `role` with `--secure`.
    pub fn config_of(&self, role: &str) -> Option<PathBuf> {
        self.secure
            .as_ref()
            .and_then(|c| c.iter().find(|(r, _)| r == role).map(|(_, p)| p.clone()))
    }

    /// A process's summary file.
    pub fn summary_of(&self, name: &str) -> PathBuf {
        self.out.join(format!("{name}.json"))
    }

    /// The record of the coordinator's `life` (a restart after a kill records to its
    /// own file).
    pub fn record_of(&self, life: u32) -> PathBuf {
        record_in(&self.out, life)
    }

    /// The output folder.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// `sim coordinator …` of the coordinator's `life`.
    pub fn coordinator(&self, life: u32) -> Vec<String> {
        let mut a = self.coordinator.clone();
        if self.record {
            a.extend([
                "--record".into(),
                self.record_of(life).display().to_string(),
            ]);
        }
        a
    }

    fn common(
        &self,
        options: &LaunchOptions,
        scenario: &Scenario,
        sub: &str,
        role: &str,
    ) -> Vec<String> {
        let mut v: Vec<String> = vec![
            sub.into(),
            "--scenario".into(),
            options.scenario.display().to_string(),
            "--cell".into(),
            scenario.name.clone(),
        ];
        if let Some(p) = self.config_of(role) {
            v.extend(["--zenoh-config".into(), p.display().to_string()]);
        }
        if options.low_latency {
            v.push("--low-latency".into());
        }
        if let Some(p) = options.rt_priority {
            v.extend(["--rt-priority".into(), p.to_string()]);
        }
        v
    }

    fn world_args(&self, options: &LaunchOptions, scenario: &Scenario) -> Vec<String> {
        let mut a = self.common(options, scenario, "world", coop_link::secure::WORLD);
        a.extend([
            "--listen".into(),
            self.world_endpoint.clone(),
            "--connect".into(),
            self.launcher.clone(),
            "--duration".into(),
            (scenario.duration + 120.0).to_string(),
            "--summary".into(),
            self.summary_of("world").display().to_string(),
        ]);
        // No faults on the world's traffic: it stands for each arm's own link to its
        // robot (the FCI, EtherCAT), which does not cross the network between hosts.
        // The faults are those of that network, the agents' and the coordinator's, as
        // `sim run`'s simulated network has them.
        a
    }

    /// `worlds/mujoco/world.py …` on the cell `sim mjcf` writes into the output
    /// folder (the same endpoints, duration and summary as `sim world`'s).
    fn mujoco_world_args(
        &self,
        options: &LaunchOptions,
        scenario: &Scenario,
    ) -> anyhow::Result<Vec<String>> {
        if options.secure {
            anyhow::bail!(
                "--world mujoco: the MuJoCo world has no TLS configuration yet; run it without --secure"
            );
        }
        let (_, job) = crate::mjcf::write(scenario, &self.out)?;
        Ok([
            MUJOCO_WORLD.to_string(),
            "--job".into(),
            job.display().to_string(),
            "--cell".into(),
            scenario.name.clone(),
            "--listen".into(),
            self.world_endpoint.clone(),
            "--connect".into(),
            self.launcher.clone(),
            "--seconds".into(),
            (scenario.duration + 120.0).to_string(),
            "--summary".into(),
            self.summary_of("world").display().to_string(),
            "--grasp".into(),
            options.mujoco_grasp.name().into(),
        ]
        .into_iter()
        .chain(
            options
                .rt_priority
                .map(|p| ["--rt-priority".to_string(), p.to_string()])
                .into_iter()
                .flatten(),
        )
        .collect())
    }

    fn coordinator_args(&self, options: &LaunchOptions, scenario: &Scenario) -> Vec<String> {
        let role = coop_link::secure::COORDINATOR;
        let mut a = self.common(options, scenario, "coordinator", role);
        a.extend([
            "--listen".into(),
            self.coordinator_endpoint.clone(),
            "--connect".into(),
            self.launcher.clone(),
            "--summary".into(),
            self.summary_of("coordinator").display().to_string(),
            "--duration".into(),
            scenario.duration.to_string(),
        ]);
        if scenario.service.is_some() {
            // A restarted coordinator (chaos) takes over from this file.
            let state = self.out.join("coordinator-tasks.json");
            a.extend(["--task-state".into(), state.display().to_string()]);
            let calibration = self.calibration_file(options, scenario);
            a.extend(["--calibration".into(), calibration.display().to_string()]);
        }
        if options.gathered {
            a.push("--gathered".into());
        }
        let r = options.remedies;
        if r.compensation {
            a.push("--compensation".into());
        }
        if r.schedule {
            a.push("--schedule".into());
        }
        if let Some(ms) = r.command_validity_ms {
            a.extend(["--command-validity".into(), ms.to_string()]);
        }
        // Outages are the coordinator's to apply (it cuts the arm's traffic both ways).
        a.extend(fault_args(&options.faults, 1, true));
        a
    }

    /// The viewer reads the coordinator's status and the world's truth: it connects
    /// to both, never to the agents.
    fn view_args(&self, options: &LaunchOptions, scenario: &Scenario, port: u16) -> Vec<String> {
        let mut a = vec![
            "--scenario".into(),
            options.scenario.display().to_string(),
            "--cell".into(),
            scenario.name.clone(),
            "--port".into(),
            port.to_string(),
            "--connect".into(),
            self.coordinator_endpoint.clone(),
            "--connect".into(),
            self.world_endpoint.clone(),
        ];
        if let Some(p) = self.config_of("operator") {
            a.extend(["--zenoh-config".into(), p.display().to_string()]);
        }
        if options.low_latency {
            a.push("--low-latency".into());
        }
        a
    }

    /// The ROS 2 bridge reads what the viewer reads (and sends the coordinator the
    /// goals ROS gives it); its ROS side is a session of its own on `port`.
    fn ros_args(&self, options: &LaunchOptions, scenario: &Scenario, port: u16) -> Vec<String> {
        let mut a = self.view_args(options, scenario, port);
        // The viewer's arguments but `--port`: the bridge listens for ROS instead.
        let at = a
            .iter()
            .position(|x| x == "--port")
            .expect("view_args has --port");
        a.drain(at..at + 2);
        a.extend(["--ros-listen".into(), format!("tcp/127.0.0.1:{port}")]);
        a
    }

    fn agent_args(&self, options: &LaunchOptions, scenario: &Scenario, i: u16) -> Vec<String> {
        let role = coop_link::secure::arm(i);
        let mut a = self.common(options, scenario, "agent", &role);
        a.extend([
            "--arm".into(),
            i.to_string(),
            "--connect".into(),
            self.world_endpoint.clone(),
            "--connect".into(),
            self.coordinator_endpoint.clone(),
            "--connect".into(),
            self.launcher.clone(),
            "--summary".into(),
            self.summary_of(&format!("agent-{i}")).display().to_string(),
        ]);
        if let Some(c) = &options.calibration {
            a.extend(["--calibration".into(), c.display().to_string()]);
        }
        a.extend(fault_args(&options.faults, 2 + i as u64, false));
        a
    }

    /// The calibration file the coordinator reads and writes: the one asked for, or
    /// the launch's own.
    pub fn calibration_file(&self, options: &LaunchOptions, scenario: &Scenario) -> PathBuf {
        options
            .calibration
            .clone()
            .unwrap_or_else(|| self.out.join(format!("{}.calibration.toml", scenario.name)))
    }
}
