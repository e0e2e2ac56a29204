//! `coop cell clearance FILE`: every pair of the cell's collision model at the
//! start, checked or ignored and why (`docs/safety.md`).
//!
//! `coop obstacle declare NAME --box X,Y,Z --at X,Y,Z` (or `--sphere R`, `--cylinder
//! R,L`), `coop obstacle remove NAME`: obstacles declared at run time, answered by
//! the coordinator with what is closest to them (`docs/protocol.md`).
//!
//! `coop task …`: the cell's task client. Submits a task (`submit FILE` with the
//! fields of a scenario's `[[tasks]]` entry, or `submit --carry-to x,y,z[,roll,pitch,yaw]`),
//! shows the running one (`status`), and cancels, pauses or resumes it — over the
//! coordinator's queryables (`docs/tasks.md`). Exit code 0: accepted; 1: refused
//! (the reason printed); 2: no answer or bad arguments.
//!
//! `coop calibrate wrist [--arm N]…`, `coop calibrate bases`, `coop calibrate
//! payload`: a calibration submitted as a task (`docs/calibration.md`); with
//! `--wait S` it waits up to S seconds for the task to end and prints what it
//! found (exit 0: done; 1: refused, aborted or cancelled).

use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, Subcommand};
use coop_protocol::calibration::Procedure;
use coop_protocol::obstacle::{ObstacleReply, ObstacleRequest, ObstacleShape};
use coop_protocol::task::{
    ReplyOutcome, TaskAction, TaskControl, TaskEnded, TaskOutcome, TaskReply, TaskRequest,
};
use coop_protocol::wire::{decode_any, encode};
use coop_protocol::{CoordinatorStatus, PROTOCOL_VERSION, Pose};
use zenoh::Wait;

#[derive(Parser)]
#[command(name = "coop", about = "coop: the cell's task client")]
struct Cli {
    #[command(subcommand)]
    command: Top,
}

#[derive(Subcommand)]
enum Top {
    /// Tasks: submit, status, cancel, pause, resume.
    Task {
        #[command(subcommand)]
        action: Box<TaskCmd>,
    },
    /// Calibrations, each a task: wrist sensors and tools, the arms' bases, the
    /// payload.
    Calibrate(Box<CalibrateArgs>),
    /// The cell as a scenario describes it.
    Cell {
        #[command(subcommand)]
        action: CellCmd,
    },
    /// Obstacles declared at run time: declare (or move) one, remove one.
    Obstacle {
        #[command(subcommand)]
        action: Box<ObstacleCmd>,
    },
}

#[derive(Subcommand)]
enum ObstacleCmd {
    /// Declare an obstacle (or move one declared before): one of --box, --sphere,
    /// --cylinder, at --at.
    Declare {
        /// Its name (unique among the cell's bodies).
        name: String,
        /// A box of these edges: x,y,z (m).
        #[arg(long = "box", value_name = "X,Y,Z")]
        cuboid: Option<String>,
        /// A ball of this radius (m).
        #[arg(long, value_name = "R")]
        sphere: Option<f64>,
        /// A cylinder along the pose's z: radius,length (m).
        #[arg(long, value_name = "R,L")]
        cylinder: Option<String>,
        /// Its centre: x,y,z[,roll,pitch,yaw] (m, rad).
        #[arg(long, value_name = "X,Y,Z[,R,P,Y]")]
        at: String,
        #[command(flatten)]
        conn: Conn,
    },
    /// Remove an obstacle declared at run time.
    Remove {
        /// Its name.
        name: String,
        #[command(flatten)]
        conn: Conn,
    },
}

#[derive(Subcommand)]
enum CellCmd {
    /// Every pair of the collision model at the start pose: its distance, its class,
    /// checked or ignored (and why), closest first.
    Clearance {
        /// The scenario file.
        file: PathBuf,
    },
}

/// `coop calibrate`'s arguments.
#[derive(clap::Args)]
struct CalibrateArgs {
    /// `wrist`, `bases` or `payload`.
    #[arg(value_parser = parse_procedure)]
    procedure: Procedure,
    /// The arms whose wrists to calibrate (wrist only; none: every arm).
    #[arg(long = "arm", value_name = "N")]
    arms: Vec<u16>,
    /// Wait up to this many seconds for the task to end and print its result.
    #[arg(long, value_name = "S")]
    wait: Option<f64>,
    #[command(flatten)]
    conn: Conn,
}

/// Which cell, how to reach it.
#[derive(clap::Args)]
struct Conn {
    #[command(flatten)]
    cell: coop_link::CellArgs,
    #[command(flatten)]
    zenoh: coop_link::ZenohArgs,
    /// Give up waiting for the coordinator after this many seconds.
    #[arg(long, default_value_t = 5.0)]
    timeout: f64,
}

#[derive(Subcommand)]
enum TaskCmd {
    /// Submit a task: a TOML file with the fields of a `[[tasks]]` entry, or
    /// `--carry-to`.
    Submit {
        /// The task file.
        file: Option<PathBuf>,
        /// Carry the object to this pose and place it: x,y,z[,roll,pitch,yaw] (m, rad).
        #[arg(long, value_name = "X,Y,Z[,R,P,Y]", conflicts_with = "file")]
        carry_to: Option<String>,
        /// Keep holding it there instead of placing it.
        #[arg(long)]
        no_place: bool,
        /// Carry speed limit, m/s.
        #[arg(long)]
        speed: Option<f64>,
        #[command(flatten)]
        conn: Conn,
    },
    /// The coordinator's mode, phase and the running task's progress.
    Status {
        #[command(flatten)]
        conn: Conn,
    },
    /// Cancel the running task (or the queued task ID).
    Cancel {
        /// A task id (default: the running one).
        id: Option<u64>,
        #[command(flatten)]
        conn: Conn,
    },
    /// Pause the running task.
    Pause {
        #[command(flatten)]
        conn: Conn,
    },
    /// Resume the paused task.
    Resume {
        #[command(flatten)]
        conn: Conn,
    },
}

impl TaskCmd {
    fn conn(&self) -> &Conn {
        match self {
            TaskCmd::Submit { conn, .. }
            | TaskCmd::Status { conn }
            | TaskCmd::Cancel { conn, .. }
            | TaskCmd::Pause { conn }
            | TaskCmd::Resume { conn } => conn,
        }
    }
}

/// The cell's keys and a session to it (by default, the coordinator on this
/// machine).
fn connect(conn: &Conn) -> anyhow::Result<(coop_protocol::keys::CellKeys, zenoh::Session)> {
    let scenario = coop_scenario::Scenario::load(&conn.cell.scenario)?;
    let keys = conn.cell.keys(&scenario.name)?;
    let session = conn
        .zenoh
        .clone()
        .or_local_defaults(&[], &[coop_link::LOCAL_COORDINATOR])
        .open()?;
    Ok((keys, session))
}

/// A procedure by its wire name.
fn parse_procedure(name: &str) -> Result<Procedure, String> {
    match name {
        "wrist" => Ok(Procedure::Wrist),
        "bases" => Ok(Procedure::Bases),
        "payload" => Ok(Procedure::Payload),
        other => Err(format!("`{other}`: one of wrist, bases, payload")),
    }
}

/// `coop calibrate …`: the calibration submitted; with `wait`, its end awaited
/// and printed.
fn calibrate(
    procedure: Procedure,
    arms: Vec<u16>,
    wait: Option<f64>,
    conn: Conn,
) -> anyhow::Result<i32> {
    let (keys, session) = connect(&conn)?;
    // Listening before submitting: a short calibration cannot end unseen.
    let events = session
        .declare_subscriber(keys.task_events())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut buf = Vec::new();
    encode(&TaskRequest::calibration(procedure, arms), &mut buf);
    let what = format!("calibrate {}", procedure.name());
    let reply: TaskReply = ask(&session, &keys.task(), buf, conn.timeout)?;
    let mut code = print_reply(&what, &reply);
    if let (0, Some(wait), Some(id)) = (code, wait, reply.id) {
        code = await_end(&events, id, wait)?;
    }
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(code)
}

/// Waits up to `wait` s for task `id`'s end on `events`, and prints it.
fn await_end(
    events: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    id: u64,
    wait: f64,
) -> anyhow::Result<i32> {
    let until = std::time::Instant::now() + Duration::from_secs_f64(wait);
    loop {
        let left = until.saturating_duration_since(std::time::Instant::now());
        let Ok(Some(sample)) = events.recv_timeout(left) else {
            anyhow::bail!("task {id} did not end within {wait} s");
        };
        let Ok(ended) = decode_any::<TaskEnded>(&sample.payload().to_bytes()) else {
            continue;
        };
        if ended.id != id {
            continue;
        }
        let why = ended
            .reason
            .as_ref()
            .map(|r| format!(": {r}"))
            .unwrap_or_default();
        println!("task {id} {}{why}", serde_json::to_string(&ended.outcome)?);
        if let Some(report) = &ended.calibration {
            println!("{}", serde_json::to_string_pretty(report)?);
        }
        return Ok(if ended.outcome == TaskOutcome::Done {
            0
        } else {
            1
        });
    }
}

/// `x,y,z[,roll,pitch,yaw]` of option `flag` as a pose.
fn parse_pose(flag: &str, text: &str) -> anyhow::Result<Pose> {
    let v = numbers(flag, text)?;
    if !(v.len() == 3 || v.len() == 6) || v.iter().any(|x| !x.is_finite()) {
        anyhow::bail!("{flag} {text}: needs 3 or 6 finite numbers: x,y,z[,roll,pitch,yaw]");
    }
    let rpy = if v.len() == 6 {
        [v[3], v[4], v[5]]
    } else {
        [0.0; 3]
    };
    let iso = arm_dynamics::dh::pose_from_xyz_rpy([v[0], v[1], v[2]], rpy);
    Ok(Pose::from_isometry(&iso))
}

/// The comma-separated numbers of option `flag`.
fn numbers(flag: &str, text: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("{flag} {text}: {e}"))
}

/// `n` comma-separated numbers of option `flag`.
fn exactly(flag: &str, text: &str, n: usize) -> anyhow::Result<Vec<f64>> {
    let v = numbers(flag, text)?;
    if v.len() != n {
        anyhow::bail!("{flag} {text}: needs {n} numbers");
    }
    Ok(v)
}

/// A task file: the fields of a `[[tasks]]` entry (`at` is ignored).
fn read_task(path: &PathBuf) -> anyhow::Result<TaskRequest> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
    let mut value: toml::Table =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    value.entry("at").or_insert(toml::Value::Float(0.0));
    let entry: coop_scenario::TaskEntryToml = value
        .try_into()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(entry.request())
}

/// Sends `payload` to `key` and waits for the reply.
fn ask<R: serde::de::DeserializeOwned>(
    session: &zenoh::Session,
    key: &str,
    payload: Vec<u8>,
    timeout: f64,
) -> anyhow::Result<R> {
    let replies = session
        .get(key)
        .payload(payload)
        .timeout(Duration::from_secs_f64(timeout))
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let reply = replies
        .recv()
        .map_err(|_| anyhow::anyhow!("no coordinator answered on {key} within {timeout} s"))?;
    let sample = reply
        .result()
        .map_err(|e| anyhow::anyhow!("the coordinator answered an error: {e:?}"))?;
    decode_any::<R>(&sample.payload().to_bytes()).map_err(|e| anyhow::anyhow!("{e}"))
}

fn print_reply(what: &str, r: &TaskReply) -> i32 {
    match r.outcome {
        ReplyOutcome::Accepted => {
            let id = r.id.map_or("-".into(), |i| i.to_string());
            match r.queue_position {
                Some(n) => println!("{what}: accepted, task {id}, {n} before it"),
                None => println!("{what}: accepted, task {id}"),
            }
            0
        }
        ReplyOutcome::Refused => {
            let why = r.refusal.as_ref().map_or("?".into(), ToString::to_string);
            println!("{what}: refused: {why}");
            1
        }
    }
}

fn status(session: &zenoh::Session, key: &str, timeout: f64) -> anyhow::Result<i32> {
    let sub = session
        .declare_subscriber(key)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let Ok(Some(sample)) = sub.recv_timeout(Duration::from_secs_f64(timeout)) else {
        anyhow::bail!("no status on {key} within {timeout} s");
    };
    let s: CoordinatorStatus =
        decode_any(&sample.payload().to_bytes()).map_err(|e| anyhow::anyhow!("{e}"))?;
    print!("mode {:?}, phase {}", s.mode, s.phase.name());
    match &s.task {
        Some(t) => println!(
            ", task {} {:.0} % done, {:.1} s left{}, {} queued",
            t.id,
            t.fraction * 100.0,
            t.time_left,
            if t.paused { ", paused" } else { "" },
            t.queued
        ),
        None => println!(", no task"),
    }
    if let Some(c) = &s.calibration {
        println!(
            "calibrated: wrists of arms {:?}, bases of arms {:?}, payload {}",
            c.wrist,
            c.bases,
            if c.payload { "measured" } else { "nominal" }
        );
    }
    Ok(0)
}

/// `coop obstacle …`: the request, sent, its answer printed.
fn obstacle(action: ObstacleCmd) -> anyhow::Result<i32> {
    let (request, conn) = match action {
        ObstacleCmd::Declare {
            name,
            cuboid,
            sphere,
            cylinder,
            at,
            conn,
        } => {
            let shape = match (cuboid, sphere, cylinder) {
                (Some(b), None, None) => {
                    let v = exactly("--box", &b, 3)?;
                    ObstacleShape::Box {
                        size: [v[0], v[1], v[2]],
                    }
                }
                (None, Some(radius), None) => ObstacleShape::Sphere { radius },
                (None, None, Some(c)) => {
                    let v = exactly("--cylinder", &c, 2)?;
                    ObstacleShape::Cylinder {
                        radius: v[0],
                        length: v[1],
                    }
                }
                _ => anyhow::bail!("declare needs exactly one of --box, --sphere, --cylinder"),
            };
            let pose = parse_pose("--at", &at)?;
            (ObstacleRequest::declare(name, shape, pose), conn)
        }
        ObstacleCmd::Remove { name, conn } => (ObstacleRequest::remove(name), conn),
    };
    let (keys, session) = connect(&conn)?;
    let mut buf = Vec::new();
    encode(&request, &mut buf);
    let r: ObstacleReply = ask(&session, &keys.obstacles(), buf, conn.timeout)?;
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(match r.outcome {
        ReplyOutcome::Accepted => {
            let closest = r.closest.map_or(String::new(), |(body, d)| {
                format!(", closest `{body}` at {:.1} mm", d * 1e3)
            });
            println!(
                "obstacle `{}`: accepted{closest}; {} queued task(s) checked again before they run; declared now: {:?}",
                request.name, r.rechecked, r.declared
            );
            0
        }
        ReplyOutcome::Refused => {
            println!(
                "obstacle `{}`: refused: {}",
                request.name,
                r.reason.unwrap_or_default()
            );
            1
        }
    })
}

fn run(cli: Cli) -> anyhow::Result<i32> {
    let action = match cli.command {
        Top::Task { action } => *action,
        Top::Obstacle { action } => return obstacle(*action),
        Top::Calibrate(a) => {
            let CalibrateArgs {
                procedure,
                arms,
                wait,
                conn,
            } = *a;
            return calibrate(procedure, arms, wait, conn);
        }
        Top::Cell {
            action: CellCmd::Clearance { file },
        } => {
            let s = coop_scenario::Scenario::load_unchecked_start(&file)?;
            print!("{}", coop_nodes::cell_clearance::clearance_table(&s)?);
            return Ok(0);
        }
    };
    let timeout = action.conn().timeout;
    let (keys, session) = connect(action.conn())?;
    let mut buf = Vec::new();
    let control = |action: TaskAction, id: Option<u64>, buf: &mut Vec<u8>| {
        encode(
            &TaskControl {
                version: PROTOCOL_VERSION,
                action,
                id,
            },
            buf,
        );
        ask(&session, &keys.task_control(), buf.clone(), timeout)
    };
    let code = match action {
        TaskCmd::Submit {
            file,
            carry_to,
            no_place,
            speed,
            ..
        } => {
            let mut request = match (file, carry_to) {
                (Some(f), _) => read_task(&f)?,
                (None, Some(p)) => TaskRequest::carry_to(parse_pose("--carry-to", &p)?),
                (None, None) => anyhow::bail!("submit needs a task file or --carry-to"),
            };
            if no_place {
                request.place = false;
            }
            if let Some(v) = speed {
                request.limits.speed = v;
            }
            encode(&request, &mut buf);
            print_reply("submit", &ask(&session, &keys.task(), buf, timeout)?)
        }
        TaskCmd::Status { .. } => status(&session, &keys.status(), timeout)?,
        TaskCmd::Cancel { id, .. } => {
            print_reply("cancel", &control(TaskAction::Cancel, id, &mut buf)?)
        }
        TaskCmd::Pause { .. } => print_reply("pause", &control(TaskAction::Pause, None, &mut buf)?),
        TaskCmd::Resume { .. } => {
            print_reply("resume", &control(TaskAction::Resume, None, &mut buf)?)
        }
    };
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(code)
}

fn main() {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("coop: {e}");
            std::process::exit(2);
        }
    }
}
