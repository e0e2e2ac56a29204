//! The launched cell while it runs: its processes started in order, watched (the live
//! line, chaos kills and restarts, a process that fails), and stopped in order.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::chaos::{self, Chaos, Victim};
use super::children::Process;
use super::options::LaunchOptions;
use super::plan::Plan;
use super::watch::Watch;
use crate::scenario::Scenario;

/// The cell's processes.
pub struct Cell {
    /// The simulated world.
    pub world: Process,
    /// The coordinator (its current life).
    pub coordinator: Process,
    /// One agent per arm.
    pub agents: Vec<Process>,
    /// The live 3D view, with `--view` (not part of the loop: its end ends nothing).
    pub view: Option<Process>,
    /// The ROS 2 bridge, with `--ros`.
    pub ros: Option<Process>,
    spawner: Spawner,
}

/// Starts processes of the cell: the executable and the logs folder.
struct Spawner {
    exe: PathBuf,
    logs: PathBuf,
}

impl Spawner {
    /// Starts `v` again (its `life`-th restart).
    fn respawn(&self, plan: &Plan, v: Victim, life: u32) -> anyhow::Result<Process> {
        match v {
            Victim::Coordinator => Process::spawn(
                &format!("coordinator-life{life}"),
                &self.exe,
                &plan.coordinator(life),
                &self.logs,
            ),
            Victim::Agent(i) => Process::spawn(
                &format!("agent-{i}-life{life}"),
                &self.exe,
                &plan.agents[i],
                &self.logs,
            ),
        }
    }
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// The coordinator finished its task.
    Finished,
    /// Ctrl-C.
    Interrupted,
    /// The coordinator tripped the cell: a second of the agents' safe hold shown.
    Tripped,
    /// A process failed or the task did not finish in time.
    Failed(String),
}

fn wait_listening(endpoint: &str, child: &mut Process, timeout: Duration) -> anyhow::Result<()> {
    let addr = endpoint
        .trim_start_matches("tcp/")
        .trim_start_matches("tls/");
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        if std::net::TcpStream::connect(addr).is_ok() {
            return Ok(());
        }
        if child.poll().is_some() {
            anyhow::bail!(
                "{} exited during start-up:\n{}",
                child.name,
                child.log_tail(10)
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    anyhow::bail!(
        "{} did not listen on {endpoint} within {timeout:?}",
        child.name
    )
}

/// `name` (`coop-view`, `coop-ros`), beside the `sim` executable (the same cargo
/// target folder), run by `option`.
fn beside(sim: &Path, name: &str, option: &str) -> anyhow::Result<std::path::PathBuf> {
    let exe = sim.with_file_name(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    if exe.is_file() {
        Ok(exe)
    } else {
        anyhow::bail!(
            "{option} runs {}, which is not built: cargo build --release -p {name} (or without --release for a debug sim)",
            exe.display()
        )
    }
}

impl Cell {
    /// Starts the world and the coordinator, waits until both listen, then the agents.
    pub fn start(plan: &Plan, exe: &Path, logs: &Path) -> anyhow::Result<Self> {
        let world_exe = plan.world_program.as_deref().unwrap_or(exe);
        let mut world = Process::spawn("world", world_exe, &plan.world, logs)?;
        let mut coordinator = Process::spawn("coordinator", exe, &plan.coordinator(0), logs)?;
        wait_listening(&plan.world_endpoint, &mut world, Duration::from_secs(20))?;
        wait_listening(
            &plan.coordinator_endpoint,
            &mut coordinator,
            Duration::from_secs(20),
        )?;
        let agents = plan
            .agents
            .iter()
            .enumerate()
            .map(|(i, a)| Process::spawn(&format!("agent-{i}"), exe, a, logs))
            .collect::<anyhow::Result<_>>()?;
        // A program beside sim (`name`, asked for by `option`), when the plan has it.
        let beside_sim = |name: &str, bin: &str, option: &str, args: &Option<Vec<String>>| {
            args.as_ref()
                .map(|a| Process::spawn(name, &beside(exe, bin, option)?, a, logs))
                .transpose()
        };
        let view = beside_sim("view", "coop-view", "--view", &plan.view)?;
        let ros = beside_sim("ros", "coop-ros", "--ros", &plan.ros)?;
        Ok(Self {
            world,
            coordinator,
            agents,
            view,
            ros,
            spawner: Spawner {
                exe: exe.to_path_buf(),
                logs: logs.to_path_buf(),
            },
        })
    }

    /// The coordinator's end (the run's), or a process that ended before it should
    /// have (not one chaos killed), with why.
    fn ended(&mut self, chaos: Option<&Chaos>) -> Option<Ending> {
        let down = |v: Victim| chaos.is_some_and(|c| c.is_down(v));
        if !down(Victim::Coordinator)
            && let Some(s) = self.coordinator.poll()
        {
            return Some(if s.success() {
                Ending::Finished
            } else {
                let tail = self.coordinator.log_tail(10);
                Ending::Failed(format!("the coordinator failed ({s}):\n{tail}"))
            });
        }
        let agents = self
            .agents
            .iter_mut()
            .enumerate()
            .filter(|(i, _)| !down(Victim::Agent(*i)))
            .map(|(_, a)| a);
        std::iter::once(&mut self.world)
            .chain(agents)
            .find_map(|p| p.poll().is_some().then_some(p))
            .map(|p| {
                let why = format!("{} ended before the task did:\n{}", p.name, p.log_tail(10));
                Ending::Failed(why)
            })
    }

    /// Stops in order: the coordinator (it tells the agents to go safe), the agents,
    /// the world; each writes its summary. The watch takes in what comes meanwhile.
    pub fn stop(&mut self, watch: &mut Watch) {
        self.coordinator.terminate();
        self.coordinator.wait(Duration::from_secs(5));
        for a in &mut self.agents {
            a.terminate();
        }
        for a in &mut self.agents {
            a.wait(Duration::from_secs(5));
        }
        let t_end = Instant::now();
        while t_end.elapsed() < Duration::from_millis(50) {
            watch.poll();
            std::thread::sleep(Duration::from_millis(5));
        }
        self.world.terminate();
        self.world.wait(Duration::from_secs(5));
        for v in [self.view.as_mut(), self.ros.as_mut()]
            .into_iter()
            .flatten()
        {
            v.terminate();
            v.wait(Duration::from_secs(5));
        }
        watch.poll();
    }
}

/// The live status line, when asked for: redrawn on a terminal, a line a second
/// otherwise.
struct LiveLine {
    on: bool,
    tty: bool,
    last: Instant,
}

impl LiveLine {
    fn show(&mut self, watch: &Watch, duration: f64) {
        let every = Duration::from_millis(if self.tty { 200 } else { 1000 });
        if !self.on || self.last.elapsed() < every {
            return;
        }
        self.last = Instant::now();
        let line = watch.status_line(duration);
        if self.tty {
            eprint!("\r\x1b[2K{line}");
        } else {
            eprintln!("{line}");
        }
    }
}

/// With `--chaos`: the kills planned over the run, and what watches their effects.
fn chaos_of(
    plan: &Plan,
    watch: &Watch,
    options: &LaunchOptions,
    scenario: &Scenario,
    started: Instant,
) -> anyhow::Result<Option<Chaos>> {
    let Some(o) = &options.chaos else {
        return Ok(None);
    };
    let keys = coop_protocol::keys::CellKeys::new("coop", &scenario.name)?;
    let modes = chaos::ModeWatch::open(watch.session(), &keys, scenario.arms.len())?;
    let kills = chaos::plan(o, scenario.arms.len(), scenario.duration);
    let out = plan.out().to_path_buf();
    let records: Option<Box<dyn Fn(u32) -> PathBuf>> = options
        .record
        .then(|| Box::new(move |life| super::plan::record_in(&out, life)) as _);
    Ok(Some(Chaos::new(kills, o, started, modes, records)))
}

/// The chaos's kills and respawns that are due; whether the coordinator was killed.
fn kill_and_respawn(c: &mut Chaos, cell: &mut Cell, plan: &Plan) -> anyhow::Result<bool> {
    let kills = c.coordinator_kills();
    let Cell {
        coordinator,
        agents,
        spawner,
        ..
    } = cell;
    c.tick(coordinator, agents, &mut |v, life| {
        spawner.respawn(plan, v, life)
    })?;
    Ok(c.coordinator_kills() > kills)
}

/// Watches the running cell until it ends; returns how, and the chaos (if any) for
/// its report.
pub fn supervise(
    cell: &mut Cell,
    plan: &Plan,
    watch: &mut Watch,
    options: &LaunchOptions,
    scenario: &Scenario,
) -> anyhow::Result<(Ending, Option<Chaos>)> {
    let started = Instant::now();
    let mut give_up = started + Duration::from_secs_f64(scenario.duration + 90.0);
    let mut chaos = chaos_of(plan, watch, options, scenario, started)?;
    let tty = options.live && std::io::stderr().is_terminal();
    let mut line = LiveLine {
        on: options.live,
        tty,
        last: Instant::now() - Duration::from_secs(10),
    };
    let mut tripped_since: Option<Instant> = None;
    let keys = coop_protocol::keys::CellKeys::new("coop", &scenario.name)?;
    let mut feeder = super::tasks::TaskFeeder::new(&scenario.tasks, &keys, watch.accepted.clone());
    let ending = loop {
        watch.poll();
        let running = watch
            .last_status
            .as_ref()
            .is_some_and(|s| s.mode == coop_protocol::CellMode::Running);
        feeder.tick(watch.session(), running);
        let tripped = watch
            .last_status
            .as_ref()
            .is_some_and(|s| s.mode == coop_protocol::CellMode::Tripped);
        // A tripped cell stays stopped until its coordinator restarts: show a second
        // of the agents' safe hold, then end the run (and report it).
        if tripped
            && tripped_since.get_or_insert_with(Instant::now).elapsed() > Duration::from_secs(1)
        {
            break Ending::Tripped;
        }
        line.show(watch, scenario.duration);
        if coop_nodes::shutdown::requested() {
            break Ending::Interrupted;
        }
        if let Some(c) = chaos.as_mut()
            && kill_and_respawn(c, cell, plan)?
        {
            // A restarted coordinator runs the task again from its start.
            give_up += Duration::from_secs_f64(scenario.duration + 5.0);
        }
        if let Some(ending) = cell.ended(chaos.as_ref()) {
            break ending;
        }
        if Instant::now() > give_up {
            break Ending::Failed("the task did not finish in time".into());
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    if tty {
        eprintln!();
    }
    Ok((ending, chaos))
}
