//! `arm-agent --scenario FILE --arm ID [zenoh options] [fault options]`: one arm's
//! agent. Paced by its arm's driver (the shipped one talks to `sim world` over Zenoh):
//! every sample it sends its state, takes the coordinator's latest valid command and
//! applies τ = Jᵀ d — or holds, or goes to its local safe mode, on its own.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use arm_agent::AgentCore;
use clap::Parser;
use coop_link::{CellArgs, FaultArgs, Faults, ZenohArgs, control_publisher};
use coop_nodes::{ArmSample, Delayed, Driver, clock};
use coop_protocol::sim_io::{SimSensors, SimTorque};
use coop_protocol::wire::{decode_any, decode_command, encode};
use coop_scenario::Scenario;
use zenoh::Wait;

#[derive(Parser)]
#[command(name = "arm-agent", about = "coop arm agent: one per arm")]
struct Args {
    #[command(flatten)]
    cell: CellArgs,
    /// This arm's index in the scenario.
    #[arg(long)]
    arm: u16,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    zenoh: ZenohArgs,
    #[command(flatten)]
    faults: FaultArgs,
}

/// The simulated arm, served by `sim world` over Zenoh.
struct SimDriver<'a> {
    arm: u16,
    sensors: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    torque: zenoh::pubsub::Publisher<'a>,
    seq: u64,
    buf: Vec<u8>,
}

impl Driver for SimDriver<'_> {
    fn next_sample(&mut self, timeout: Duration) -> anyhow::Result<Option<ArmSample>> {
        let Some(mut sample) = self
            .sensors
            .recv_timeout(timeout)
            .map_err(|e| anyhow::anyhow!("{e}"))?
        else {
            return Ok(None);
        };
        // Only the newest sample matters.
        while let Ok(Some(newer)) = self.sensors.try_recv() {
            sample = newer;
        }
        let s: SimSensors = decode_any(&sample.payload().to_bytes())?;
        Ok(Some(ArmSample {
            q: s.q,
            qd: s.qd,
            wrench: s.wrench,
        }))
    }
    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()> {
        self.seq += 1;
        encode(
            &SimTorque {
                arm: self.arm,
                seq: self.seq,
                tau: tau.to_vec(),
            },
            &mut self.buf,
        );
        self.torque
            .put(self.buf.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("sending torques: {e}"))
    }
}

fn run(args: Args) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.cell.scenario)?;
    let i = args.arm as usize;
    let spec = scenario.arms.get(i).with_context(|| {
        format!(
            "--arm {}: the scenario has {} arms",
            args.arm,
            scenario.arms.len()
        )
    })?;
    let mut core = AgentCore::new(spec.model.clone(), scenario.agent_config(i))?;
    let keys = args.cell.keys(&scenario.name)?;
    let mut faults = Faults::new(args.faults.clone())?;
    let session = args.zenoh.open()?;
    let _alive = session
        .liveliness()
        .declare_token(keys.agent_alive(args.arm))
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let state_key = keys.state(args.arm);
    let state_pub = control_publisher(&session, &state_key)?;
    let commands = session
        .declare_subscriber(keys.command(args.arm))
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let torque_key = keys.sim_torque(args.arm);
    let mut driver = SimDriver {
        arm: args.arm,
        sensors: session
            .declare_subscriber(keys.sim_sensors(args.arm))
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?,
        torque: control_publisher(&session, &torque_key)?,
        seq: 0,
        buf: Vec::new(),
    };
    let started = Instant::now();
    let mut pending = Delayed::default();
    let mut buf = Vec::new();
    let mut rejected = 0u64;
    eprintln!(
        "arm-agent {}: {} on {}",
        args.arm,
        spec.model.name,
        keys.state(args.arm)
    );
    loop {
        if args
            .duration
            .is_some_and(|d| started.elapsed().as_secs_f64() > d)
        {
            break;
        }
        let Some(ArmSample { q, qd, wrench }) = driver.next_sample(Duration::from_millis(100))?
        else {
            continue;
        };
        let now = clock::now_ns();
        match core.sample(now, &q, &qd, &wrench) {
            Ok(state) => {
                if faults.pass_out() {
                    let mut s = state.clone();
                    s.send_time_ns = clock::now_ns();
                    encode(&s, &mut buf);
                    state_pub
                        .put(buf.clone())
                        .wait()
                        .map_err(|e| anyhow::anyhow!("{e}"))?;
                }
            }
            Err(e) => eprintln!("arm-agent {}: sample refused: {e}", args.arm),
        }
        while let Ok(Some(sample)) = commands.try_recv() {
            if let Some(delay) = faults.pass_in() {
                pending.push(Instant::now() + delay, sample.payload().to_bytes().to_vec());
            }
        }
        while let Some(bytes) = pending.pop_due(Instant::now()) {
            let ok = decode_command(&bytes)
                .map_err(|e| e.to_string())
                .and_then(|c| {
                    core.handle_command(clock::now_ns(), &c)
                        .map_err(|e| e.to_string())
                });
            rejected += ok.is_err() as u64;
        }
        let tau = core.torques(clock::now_ns()).to_vec();
        driver.apply(&tau)?;
    }
    eprintln!(
        "arm-agent {}: done; {} commands refused, {} states dropped by fault injection",
        args.arm, rejected, faults.counts.dropped_out
    );
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

fn main() -> ExitCode {
    coop_nodes::exit_with("arm-agent", run(Args::parse()))
}
