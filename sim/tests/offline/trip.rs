//! The trip: a cell whose force loop diverges (two-arm-carry's gains over a 5 ms
//! one-way link, past the delay margin of docs/robustness.md) stops itself — every
//! agent goes to its local safe mode, which needs no network — before the box is
//! crushed; without the trip the same run crushes it.

use crate::common;

use coop_protocol::AgentMode;
use coordinator::{CellMode, TripReason};
use sim::scenario::{LinkToml, NetworkToml};
use sim::{ClosedLoop, NoObserver, Scenario};

fn over_a_slow_link(trip: bool) -> Scenario {
    let mut s = common::scenario("two-arm-carry");
    let link = LinkToml {
        delay: 5e-3,
        ..LinkToml::default()
    };
    s.network = NetworkToml {
        up: link,
        down: link,
        ..NetworkToml::default()
    };
    s.trip.enabled = trip;
    s
}

/// What a run did to the box: (largest grasp force, N; deepest sag below its start, m;
/// largest |τ|/limit), up to its end or its failure.
struct Outcome {
    grasp_force_max_n: f64,
    sag_max_m: f64,
    peak_torque_ratio: f64,
    failed: Option<String>,
    cl: ClosedLoop,
}

fn run(s: &Scenario, mut each: impl FnMut(&ClosedLoop)) -> Outcome {
    let limits: Vec<Vec<f64>> = s.arms.iter().map(|a| a.model.effort_limits()).collect();
    let mut cl = ClosedLoop::new(s).unwrap();
    let z0 = cl.world.object.pose.translation.vector.z;
    let (mut force, mut sag, mut peak) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut failed = None;
    for _ in 0..s.cycles() {
        if let Err(e) = cl.cycle(&mut NoObserver) {
            failed = Some(e.to_string());
            break;
        }
        for h in &cl.world.grasp_wrench {
            force = force.max(h.fixed_rows::<3>(0).norm());
        }
        sag = sag.max(z0 - cl.world.object.pose.translation.vector.z);
        for (a, l) in cl.world.arms.iter().zip(&limits) {
            for (t, l) in a.tau_command.iter().zip(l) {
                peak = peak.max(t.abs() / l);
            }
        }
        each(&cl);
    }
    Outcome {
        grasp_force_max_n: force,
        sag_max_m: sag,
        peak_torque_ratio: peak,
        failed,
        cl,
    }
}

#[test]
fn a_diverging_force_loop_trips_the_cell_to_safe_mode_before_the_box_is_crushed() {
    let s = over_a_slow_link(true);
    let period = s.control_period_ns;
    let mut all_safe_at = None;
    let mut tripped_at = None;
    let out = run(&s, |cl| {
        if tripped_at.is_none() && cl.coordinator.mode() == CellMode::Tripped {
            tripped_at = Some(cl.time_ns());
        }
        if all_safe_at.is_none() && cl.agents.iter().all(|a| a.mode() == AgentMode::Safe) {
            all_safe_at = Some(cl.time_ns());
        }
    });
    let off = run(&over_a_slow_link(false), |_| {});
    let (trip_ns, reason) = out.cl.coordinator.trip().expect("the cell did not trip");
    let tripped_at = tripped_at.unwrap();
    let all_safe_at = all_safe_at.expect("the agents never all went safe");
    println!(
        "tripped at {:.3} s ({reason}); all agents safe {:.1} ms later; grasp force max {:.1} N, sag {:.2} mm, peak τ {:.2}; without the trip: grasp force max {:.0} N, {:?}",
        trip_ns as f64 * 1e-9,
        (all_safe_at as f64 - tripped_at as f64) * 1e-6,
        out.grasp_force_max_n,
        out.sag_max_m * 1e3,
        out.peak_torque_ratio,
        off.grasp_force_max_n,
        off.failed
    );
    assert!(
        matches!(reason, TripReason::InternalForce { .. }),
        "{reason}"
    );
    // The run went on to its end, stopped: every agent in its local safe mode, the
    // coordinator latched, and the status says why.
    assert_eq!(out.failed, None);
    assert_eq!(out.cl.coordinator.mode(), CellMode::Tripped);
    assert!(out.cl.agents.iter().all(|a| a.mode() == AgentMode::Safe));
    // Every command of a tripped cell is a stop with d = 0, every cycle.
    assert!(
        out.cl
            .coordinator
            .commands()
            .iter()
            .all(|c| c.mode == coop_protocol::CommandMode::Stop && c.d == [0.0; 6])
    );
    assert!(out.cl.coordinator.stats().stops > 100);
    let status = out.cl.coordinator.status(out.cl.time_ns());
    assert_eq!(status.mode, coop_protocol::CellMode::Tripped);
    assert!(status.trip.unwrap().contains("internal force"));
    // The stop reached both arms over the 5 ms link: within the round trip and two
    // periods of the trip.
    assert!(all_safe_at - tripped_at <= 10_000_000 + 2 * period);
    // Without the trip the same loop crushes the box (measured 2.6 kN). With it:
    // not dropped, torques within their limits, and the grasp force bounded —
    // though not at the trip's 50 N: this loop diverges so fast (50 → 70 N in the
    // 3 ms the trip waits, then 5 ms until the stop arrives) that the arms' momentum
    // at the stop loads the grasps for another ~12 ms (measured 185 N peak).
    assert!(
        off.failed.is_some() || off.grasp_force_max_n > 1000.0,
        "{:?} {}",
        off.failed,
        off.grasp_force_max_n
    );
    assert!(out.grasp_force_max_n < 250.0, "{}", out.grasp_force_max_n);
    assert!(out.grasp_force_max_n < 0.15 * off.grasp_force_max_n);
    assert!(out.sag_max_m < 5e-3, "{}", out.sag_max_m);
    assert!(out.peak_torque_ratio <= 1.0 + 1e-12);
}

#[test]
fn a_healthy_cell_never_trips_even_through_holds() {
    // The ideal loop, 1 ms and 5 % loss, and the other shipped scenarios: no trip
    // (the envelope is far from where a sound cell goes; the outage test in
    // network.rs holds the cell without tripping too).
    for network in [
        NetworkToml::default(),
        NetworkToml {
            up: LinkToml {
                delay: 1e-3,
                loss: 0.05,
                ..LinkToml::default()
            },
            down: LinkToml {
                delay: 1e-3,
                loss: 0.05,
                ..LinkToml::default()
            },
            compensation: true,
            ..NetworkToml::default()
        },
    ] {
        let mut s = common::scenario("two-arm-carry");
        s.network = network;
        let out = run(&s, |_| {});
        assert_eq!(out.failed, None);
        assert_eq!(out.cl.coordinator.trip(), None);
    }
    for name in [
        "three-arm-carry",
        "four-arm-carry",
        "eight-arm-ring",
        "two-arm-twist",
        "two-arm-model-error",
    ] {
        let out = run(&common::scenario(name), |_| {});
        assert_eq!(out.cl.coordinator.trip(), None, "{name}");
    }
}
