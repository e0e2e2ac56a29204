//! `sim`: run coop scenarios in simulated time, or as a cell of processes.
//!
//! ```text
//! sim run    config/scenarios/two-arm-carry.toml [--out DIR] [--no-record]
//! sim launch config/scenarios/two-arm-carry.toml [--out DIR] [fault options]
//! sim replay runs/two-arm-carry/run.mcap
//! sim world | agent | coordinator …   (the processes `sim launch` starts)
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use coop_link::BadOption;

#[derive(Parser)]
#[command(
    name = "sim",
    about = "coop's simulator: run scenarios in simulated time, or launch a cell of processes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in simulated time and write metrics, record and report.
    Run {
        /// Scenario file (config/scenarios/*.toml).
        scenario: PathBuf,
        /// Output folder (default runs/NAME).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Do not write run.mcap (faster).
        #[arg(long)]
        no_record: bool,
        /// Override the scenario's duration, s.
        #[arg(long)]
        duration: Option<f64>,
        /// The simulated network (on top of the scenario's `[network]`).
        #[command(flatten)]
        network: sim::network_args::NetworkArgs,
        /// A calibration file the controller believes (`<name>.calibration.toml`,
        /// docs/calibration.md); the world stays as the scenario writes it.
        #[arg(long, value_name = "FILE")]
        calibration: Option<PathBuf>,
    },
    /// The robustness map: run a grid of one-way delays × losses through the
    /// simulated network, with and without latency compensation; write sweep.csv,
    /// sweep.md and sweep.png.
    Sweep {
        /// Scenario file.
        scenario: PathBuf,
        /// One-way delays, ms.
        #[arg(long, value_delimiter = ',', default_value = "0,1,2,5,10")]
        delay: Vec<f64>,
        /// Losses, %.
        #[arg(long, value_delimiter = ',', default_value = "0,1,5,20")]
        loss: Vec<f64>,
        /// Jitter, ms.
        #[arg(long, default_value_t = 0.0)]
        jitter: f64,
        /// Override the scenario's duration, s.
        #[arg(long)]
        duration: Option<f64>,
        /// Output folder (default runs/NAME-sweep).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Gains scheduled on the measured round trip (`[schedule] enabled`).
        #[arg(long)]
        schedule: bool,
        /// The map as deployed: one `sim launch` per cell (real processes, real
        /// time, one after the other), `--loss` read as the drop at each end
        /// (`--drop-in P --drop-out P`); writes launch-sweep.csv and launch-sweep.md.
        #[arg(long)]
        launch: bool,
    },
    /// Start the world, one agent per arm and the coordinator as separate processes
    /// over Zenoh on loopback, in real time; write metrics, record and report.
    Launch(LaunchArgs),
    /// Launch one scenario in coop's world and then in MuJoCo's (docs/worlds.md) and
    /// print the same table for each: tracking, internal force measured and true,
    /// torque peaks, each task's outcome, placement and phase times; writes
    /// OUT/compare.md, OUT/compare.json and each launch's outputs in OUT/coop and
    /// OUT/mujoco.
    Compare(CompareArgs),
    /// Feed a coordinator core the inputs of a record (`run.mcap` of `sim run` or `sim
    /// launch`, or `coordinator --record`) exactly as they were handled, and compare
    /// its commands with the recorded ones: exit 0 only when every one is equal.
    Replay {
        /// The record.
        record: PathBuf,
    },
    /// Write the scenario's cell as a MuJoCo model (MJCF), as the world has it: the
    /// arms, supports, obstacles and the box (docs/worlds.md). Prints its path.
    Mjcf {
        /// Scenario file (config/scenarios/*.toml).
        scenario: PathBuf,
        /// Output folder (default runs/NAME); the model is NAME.xml in it.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run the simulated world as a process, serving the arms over Zenoh in real time.
    World {
        #[command(flatten)]
        cell: coop_link::CellArgs,
        /// Seconds to run (default: the scenario's duration plus 2 s).
        #[arg(long)]
        duration: Option<f64>,
        /// An arm that receives no torque for this many ms brakes.
        #[arg(long, default_value_t = 50.0)]
        brake_after: f64,
        /// Write a JSON summary here on exit.
        #[arg(long, value_name = "FILE")]
        summary: Option<PathBuf>,
        /// Run on the SCHED_FIFO real-time policy at this priority (1–99).
        #[arg(long, value_name = "PRIORITY")]
        rt_priority: Option<i32>,
        #[command(flatten)]
        zenoh: coop_link::ZenohArgs,
        #[command(flatten)]
        faults: coop_link::FaultArgs,
    },
    /// One arm's agent: the same program as the `arm-agent` binary.
    Agent {
        #[command(flatten)]
        args: coop_nodes::agent::AgentArgs,
    },
    /// The cell's coordinator: the same program as the `coordinator` binary.
    Coordinator {
        #[command(flatten)]
        args: coop_nodes::coordinator::CoordinatorArgs,
    },
}

#[allow(clippy::too_many_arguments)]
fn world(
    cell: coop_link::CellArgs,
    rt_priority: Option<i32>,
    duration: Option<f64>,
    brake_after: f64,
    summary: Option<PathBuf>,
    zenoh: coop_link::ZenohArgs,
    faults: coop_link::FaultArgs,
) -> anyhow::Result<()> {
    coop_nodes::shutdown::install();
    coop_nodes::realtime::elevate("sim world", rt_priority);
    let s = sim::Scenario::load(&cell.scenario)?;
    let keys = cell.keys(&s.name)?;
    let options = sim::world_node::WorldOptions {
        keys,
        zenoh: zenoh.or_local_defaults(&[coop_link::LOCAL_WORLD], &[]),
        duration: duration.unwrap_or(s.duration + 2.0),
        brake_after: std::time::Duration::from_secs_f64(brake_after * 1e-3),
        verbose: true,
        faults,
    };
    let summary_value = sim::world_node::run_world(&s, &options)?;
    println!(
        "world: {} cycles ({} late), object travelled ≤ {:.1} mm, dropped ≤ {:.2} mm, grasp force ≤ {:.1} N, {} brake events",
        summary_value.cycles,
        summary_value.late_cycles,
        summary_value.object_travel_max_m * 1e3,
        summary_value.object_drop_max_m * 1e3,
        summary_value.grasp_force_max_n,
        summary_value.brake_events
    );
    if let Some(p) = summary {
        coop_nodes::write_json(&p, &summary_value)?;
    }
    Ok(())
}

fn sweep(
    path: &std::path::Path,
    delays_ms: Vec<f64>,
    losses_pct: Vec<f64>,
    jitter_ms: f64,
    duration: Option<f64>,
    out: Option<PathBuf>,
    schedule: bool,
) -> anyhow::Result<()> {
    let mut s = sim::Scenario::load(path)?;
    s.schedule.enabled |= schedule;
    if let Some(d) = duration {
        s.duration = d;
    }
    check_grid(&delays_ms, &losses_pct, jitter_ms)?;
    let o = sim::sweep::SweepOptions {
        delays_ms,
        losses_pct,
        jitter_ms,
        threads: std::thread::available_parallelism().map_or(2, |n| n.get()),
    };
    let started = std::time::Instant::now();
    let cells = sim::sweep::run_grid(&s, &o);
    let out = out.unwrap_or_else(|| sim::sweep::default_out(&s));
    sim::sweep::write(&out, &s, &o, &cells)?;
    let unstable = cells.iter().filter(|c| !c.stable()).count();
    println!(
        "{}: {} runs in {:.1} s, {unstable} unstable; wrote {}/sweep.csv, sweep.md, sweep.png",
        s.name,
        cells.len(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

/// The grid of `sim sweep`: delays in [0, 10 s) ms, losses in [0, 100] %, a jitter ≥ 0.
fn check_grid(delays_ms: &[f64], losses_pct: &[f64], jitter_ms: f64) -> Result<(), BadOption> {
    if let Some(v) = delays_ms
        .iter()
        .find(|v| !(v.is_finite() && (0.0..10_000.0).contains(*v)))
    {
        return Err(BadOption::new(
            "--delay",
            v,
            "must be milliseconds in [0, 10000)",
        ));
    }
    if let Some(v) = losses_pct.iter().find(|v| !(0.0..=100.0).contains(*v)) {
        return Err(BadOption::new(
            "--loss",
            v,
            "must be a percentage in [0, 100]",
        ));
    }
    if !(jitter_ms.is_finite() && jitter_ms >= 0.0) {
        return Err(BadOption::new(
            "--jitter",
            jitter_ms,
            "must be milliseconds ≥ 0",
        ));
    }
    Ok(())
}

/// `sim sweep --launch`: the map over real processes.
fn launch_sweep(
    path: &std::path::Path,
    delays_ms: &[f64],
    drops_pct: &[f64],
    jitter_ms: f64,
    duration: Option<f64>,
    out: Option<PathBuf>,
    schedule: bool,
) -> anyhow::Result<()> {
    let s = sim::Scenario::load(path)?;
    check_grid(delays_ms, drops_pct, jitter_ms)?;
    let out = out.unwrap_or_else(|| sim::launch::sweep::default_out(&s.name));
    let started = std::time::Instant::now();
    let jitter = jitter_ms.to_string();
    let mut extra = vec!["--jitter", jitter.as_str()];
    if schedule {
        extra.push("--schedule");
    }
    let cells = sim::launch::sweep::run(path, delays_ms, drops_pct, duration, &extra, &out)?;
    sim::launch::sweep::write(&out, &s.name, &cells)?;
    println!(
        "{}: {} launches in {:.0} s; wrote {}/launch-sweep.csv, launch-sweep.md",
        s.name,
        cells.len(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

/// Bad input (a scenario file, an option, a record that cannot be replayed) is exit
/// code 2; a failed run (or a replay that differs) 1.
fn exit_code(e: &anyhow::Error) -> i32 {
    let bad_input = e.downcast_ref::<sim::ScenarioError>().is_some()
        || e.downcast_ref::<coop_link::BadOption>().is_some()
        || e.downcast_ref::<sim::replay::ReplayError>().is_some();
    if bad_input { 2 } else { 1 }
}

fn replay(path: &std::path::Path) -> anyhow::Result<()> {
    let r = sim::replay::replay(path)?;
    let tail = if r.after_end > 0 {
        format!(" ({} more after the record's end)", r.after_end)
    } else {
        String::new()
    };
    println!(
        "replayed {} commands, {} differ{tail} ({} inputs)",
        r.commands, r.differing, r.inputs
    );
    match r.first_difference {
        Some(d) => anyhow::bail!("first difference: {d}"),
        None => Ok(()),
    }
}

/// `sim launch`'s arguments.
#[derive(clap::Args)]
struct LaunchArgs {
    /// Scenario file (config/scenarios/*.toml).
    scenario: PathBuf,
    /// Output folder (default runs/NAME-launch).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not write run.mcap.
    #[arg(long)]
    no_record: bool,
    /// Override the scenario's duration, s.
    #[arg(long)]
    duration: Option<f64>,
    /// No live status line.
    #[arg(long)]
    quiet: bool,
    /// Run the launched processes at normal priority (by default they ask for
    /// SCHED_FIFO priority 20, as control processes on a robot's host do).
    #[arg(long)]
    no_rt: bool,
    /// Use Zenoh's standard transport (QoS, batching) instead of the low-latency
    /// one that every launched process uses by default.
    #[arg(long)]
    standard_transport: bool,
    /// Every session on mutual TLS with the cell's access control, certificates
    /// made for the run in OUT/certs (docs/deploy.md, "Who may talk to the cell").
    #[arg(long)]
    secure: bool,
    /// kill -9 this many times, at random moments, the coordinator or an agent,
    /// each restarted 0.3 s later; metrics.json reports what followed each kill.
    #[arg(long, value_name = "N")]
    chaos: Option<u32>,
    /// Seed of the chaos (moments and victims).
    #[arg(long, default_value_t = 1)]
    chaos_seed: u64,
    /// The coordinator answers every arm at once when all states are in, instead
    /// of each on its arrival (docs/protocol.md, rule 0).
    #[arg(long)]
    gathered: bool,
    /// Latency compensation: the coordinator predicts every arm's state over its
    /// measured age (as `sim run --compensation`).
    #[arg(long)]
    compensation: bool,
    /// Gains scheduled on the measured round trip (as `sim run --schedule`).
    #[arg(long)]
    schedule: bool,
    /// Every command valid exactly this long, ms, instead of the validity the
    /// coordinator measures from each arm's round trip (`coordinator
    /// --command-validity`).
    #[arg(long, value_name = "MS")]
    command_validity: Option<f64>,
    /// Serve the live 3D view on this port (ws://127.0.0.1:PORT, for the Foxglove
    /// app): runs `coop-view` (built beside `sim`: cargo build --release -p
    /// coop-view), which reads only the status and the truth.
    #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "8765")]
    view: Option<u16>,
    /// Run the ROS 2 bridge, its ROS side listening on tcp/127.0.0.1:PORT (ROS 2
    /// nodes on rmw_zenoh connect there; docs/ros2.md): runs `coop-ros` (built
    /// beside `sim`), which reads only the status and the truth.
    #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "7448")]
    ros: Option<u16>,
    /// The cell's calibration file (docs/calibration.md): the agents and the
    /// coordinator believe it when it exists, and every calibration task's result
    /// is written into it (default: OUT/NAME.calibration.toml, fresh).
    #[arg(long, value_name = "FILE")]
    calibration: Option<PathBuf>,
    /// The world: coop's own, or MuJoCo's (worlds/mujoco/world.py, docs/worlds.md),
    /// run by the Python of COOP_MUJOCO_PYTHON or of target/franka-sim
    /// (scripts/franka-sim-test.sh --install-only makes it).
    #[arg(long, value_enum, default_value = "coop")]
    world: WorldKind,
    /// With `--world mujoco`: how a closed gripper holds the object — its fingers by
    /// contact (friction, `[grasp.fingers]`), or coop's grasp spring.
    #[arg(long, value_enum, default_value = "contact", requires = "world")]
    grasp: sim::launch::MujocoGrasp,
    /// Applied by every process to its own traffic; outages by the coordinator.
    #[command(flatten)]
    faults: coop_link::FaultArgs,
}

/// `sim compare`'s arguments.
#[derive(clap::Args)]
struct CompareArgs {
    /// Scenario file (config/scenarios/*.toml).
    scenario: PathBuf,
    /// Output folder (default runs/NAME-compare).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override the scenario's duration, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Write each launch's run.mcap.
    #[arg(long)]
    record: bool,
    /// Run the launched processes at normal priority.
    #[arg(long)]
    no_rt: bool,
    /// How MuJoCo's closed grippers hold the object (as `sim launch --grasp`).
    #[arg(long, value_enum, default_value = "contact")]
    grasp: sim::launch::MujocoGrasp,
}

/// `sim compare`: both launches, the table printed.
fn compare(args: CompareArgs) -> anyhow::Result<()> {
    let python = sim::launch::mujoco_python()?;
    let name = sim::Scenario::load(&args.scenario)?.name;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{name}-compare")));
    let base = sim::launch::LaunchOptions {
        scenario: args.scenario,
        out: None,
        duration: args.duration,
        record: args.record,
        faults: Default::default(),
        live: false,
        low_latency: true,
        rt_priority: (!args.no_rt).then_some(20),
        secure: false,
        chaos: None,
        gathered: false,
        remedies: Default::default(),
        view: None,
        ros: None,
        calibration: None,
        mujoco: None,
        mujoco_grasp: args.grasp,
    };
    let c = sim::launch::compare::compare(&base, &out, python)?;
    println!("{}", c.table());
    eprintln!(
        "sim compare: the table in {}",
        out.join("compare.md").display()
    );
    Ok(())
}

/// Which world `sim launch` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum WorldKind {
    /// coop's own (`sim world`).
    Coop,
    /// MuJoCo (`worlds/mujoco/world.py`).
    Mujoco,
}

/// `sim launch`: the options its arguments give.
fn launch(args: LaunchArgs) -> anyhow::Result<()> {
    let LaunchArgs {
        scenario,
        out,
        no_record,
        duration,
        quiet,
        standard_transport,
        no_rt,
        secure,
        chaos,
        chaos_seed,
        faults,
        gathered,
        compensation,
        schedule,
        command_validity,
        view,
        ros,
        calibration,
        world,
        grasp,
    } = args;
    let mujoco = match world {
        WorldKind::Coop => None,
        WorldKind::Mujoco => Some(sim::launch::mujoco_python()?),
    };
    sim::launch::launch(&sim::launch::LaunchOptions {
        scenario,
        out,
        duration,
        record: !no_record,
        faults,
        live: !quiet,
        low_latency: !standard_transport,
        rt_priority: (!no_rt).then_some(20),
        secure,
        chaos: chaos.map(|kills| sim::launch::chaos::ChaosOptions {
            kills,
            seed: chaos_seed,
            restart_after: std::time::Duration::from_millis(300),
        }),
        gathered,
        remedies: sim::launch::Remedies {
            compensation,
            schedule,
            command_validity_ms: command_validity,
        },
        view,
        ros,
        calibration,
        mujoco,
        mujoco_grasp: grasp,
    })
    .map(|_| ())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::World {
            cell,
            duration,
            brake_after,
            summary,
            rt_priority,
            zenoh,
            faults,
        } => world(
            cell,
            rt_priority,
            duration,
            brake_after,
            summary,
            zenoh,
            faults,
        ),
        Command::Replay { record } => replay(&record),
        Command::Mjcf { scenario, out } => sim::cli::mjcf_command(&scenario, out),
        Command::Agent { args } => coop_nodes::agent::run(args).map(|_| ()),
        Command::Coordinator { args } => coop_nodes::coordinator::run(args).map(|_| ()),
        Command::Launch(args) => launch(args),
        Command::Compare(args) => compare(args),
        Command::Run {
            scenario,
            out,
            no_record,
            duration,
            network,
            calibration,
        } => sim::cli::run_command(
            &scenario,
            out,
            !no_record,
            duration,
            &network,
            calibration.as_deref(),
        ),
        Command::Sweep {
            scenario,
            delay,
            loss,
            jitter,
            duration,
            out,
            schedule,
            launch,
        } => {
            if launch {
                launch_sweep(&scenario, &delay, &loss, jitter, duration, out, schedule)
            } else {
                sweep(&scenario, delay, loss, jitter, duration, out, schedule)
            }
        }
    };
    let code = match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("sim: {e:#}");
            exit_code(&e)
        }
    };
    // Every file of the run is written: leave without Zenoh's runtime teardown.
    coop_nodes::exit_now(code)
}
