//! The true internal force a launch reports is `sim run`'s: the launcher maps the
//! world's truth message (each grasp's wrench in its tool's frame) with the
//! coordinator's own mapping on the poses the status reports, and gets the figure
//! the in-process run computes from the world itself.

use coop_protocol::task::Phase;
use coordinator::CoordinatorCore;
use sim::closed_loop::Observer;
use sim::launch::true_internal::TrueInternal;
use sim::record::world_truth;
use sim::world::World;

use crate::common;

/// Σ|f − f_d|² of the launch's reading over the carried steps after the settle time.
struct LaunchReading {
    map: TrueInternal,
    settle: f64,
    sum: f64,
    n: u64,
    last: Option<(
        coop_protocol::CoordinatorStatus,
        coop_protocol::sim_io::WorldTruth,
    )>,
}

impl Observer for LaunchReading {
    fn on_step(&mut self, t_ns: u64, c: &CoordinatorCore, w: &World) {
        let status = c.status(t_ns);
        let carried = matches!(status.phase, Phase::Carry | Phase::Holding);
        if !carried || (t_ns as f64) * 1e-9 < self.settle {
            return;
        }
        let truth = world_truth(t_ns, w);
        let h = self.map.at(&status, &truth).expect("every field is there");
        self.sum += h
            .iter()
            .zip(&status.h_r_desired)
            .map(|(h, d)| (0..3).map(|r| (h[r] - d[r]).powi(2)).sum::<f64>())
            .sum::<f64>();
        self.n += 1;
        self.last = Some((status, truth));
    }
}

#[test]
fn a_launch_reads_the_true_internal_force_sim_run_reads() {
    // The uncalibrated cell's carries (its bases off, so its frame is turned off
    // the world's): the truth must be read in the controller's frame by both.
    let mut s = common::scenario("two-arm-uncalibrated");
    s.tasks.retain(|t| t.request.calibrate.is_none());
    s.duration = 40.0;
    let mut reading = LaunchReading {
        map: TrueInternal::of(&s).expect("the scenario's mapping builds"),
        settle: s.settle_time,
        sum: 0.0,
        n: 0,
        last: None,
    };
    let (_, m) = sim::run(&s, &mut reading).unwrap();
    let run = m
        .internal_force_true_rms_n
        .expect("sim run reads the truth");
    let launch = (reading.sum / reading.n as f64).sqrt();
    println!("true internal force: sim run {run:.4} N, as a launch reads it {launch:.4} N");
    assert!(m.tasks.iter().all(|t| t.succeeded()), "{:?}", m.tasks);
    assert!(reading.n > 10_000, "{} carried steps", reading.n);
    assert!(
        run > 0.1,
        "the uncalibrated cell squeezes off its goal: {run}"
    );
    assert!((launch - run).abs() < 0.01 * run, "{launch} against {run}");

    // A world or a coordinator that predates the fields gives no reading, not a
    // wrong one.
    let (mut status, mut truth) = reading.last.take().expect("a carried step");
    assert!(reading.map.at(&status, &truth).is_some());
    truth.arms[1].tool_wrench = None;
    assert!(reading.map.at(&status, &truth).is_none());
    truth = world_truth(0, &World::new(&s));
    status.arms[0].as_mut().expect("arm 0 reported").pose = None;
    assert!(reading.map.at(&status, &truth).is_none());
}
