//! Gains scheduled on the measured round trip (`[schedule]`, `coordinator/src/core/schedule.rs`):
//! a delay beyond today's margin is carried at lower bandwidth instead of tripping,
//! the gains follow a network that gets slower and recovers, bumplessly, and an
//! outage still holds the cell.

use sim::scenario::{LinkToml, NetworkToml, OutageToml};
use sim::{ClosedLoop, Metrics, NoObserver, Scenario};

use crate::common;

fn carry(delay_s: f64, loss: f64, schedule: bool) -> Scenario {
    over_link(common::scenario("two-arm-carry"), delay_s, loss, schedule)
}

/// `s` over a link of `delay_s` each way and `loss`, compensated, scheduled or not.
fn over_link(mut s: Scenario, delay_s: f64, loss: f64, schedule: bool) -> Scenario {
    let link = LinkToml {
        delay: delay_s,
        loss,
        ..LinkToml::default()
    };
    s.network = NetworkToml {
        up: link,
        down: link,
        compensation: true,
        ..NetworkToml::default()
    };
    s.schedule.enabled = schedule;
    s
}

fn run(s: &Scenario) -> Metrics {
    sim::run(s, &mut NoObserver).unwrap().1
}

/// 5 and 10 ms one way, with and without 20 % loss: the fixed gains trip (as they did
/// before the schedule), the scheduled ones carry with a bounded internal force error,
/// the agents cancelling their own 4 ms old wrench where the command's is older.
#[test]
fn five_and_ten_milliseconds_trip_the_fixed_gains_and_are_carried_by_scheduled_ones() {
    for (delay, bound_rms, bound_max) in [(0.005, 0.5, 2.0), (0.010, 1.5, 3.0)] {
        for loss in [0.0, 0.2] {
            // The fixed gains trip. (With 20 % loss, while tripped, the law's output
            // later became non-finite; that failed the step and so stopped the stops,
            // until a tripped coordinator stopped letting its law's failures fail its
            // steps.)
            let fixed = run(&carry(delay, loss, false))
                .trip
                .unwrap_or_else(|| "carried".into());
            let (cl, scheduled) = sim::run(&carry(delay, loss, true), &mut NoObserver).unwrap();
            let local = cl.counts().local_cancellations;
            println!(
                "{:.0} ms, {:.0} % loss: fixed {fixed}; scheduled {:.4} mm, {:.3} N RMS, {:.3} N max, {local} local cancellations",
                delay * 1e3,
                loss * 100.0,
                scheduled.absolute_position_rms_m * 1e3,
                scheduled.internal_force_rms_n,
                scheduled.internal_force_max_n
            );
            assert_ne!(fixed, "carried", "the fixed gains should fail at {delay} s");
            assert!(scheduled.trip.is_none(), "{:?}", scheduled.trip);
            assert!(
                scheduled.internal_force_rms_n < bound_rms,
                "{}",
                scheduled.internal_force_rms_n
            );
            assert!(
                scheduled.internal_force_max_n < bound_max,
                "{}",
                scheduled.internal_force_max_n
            );
            assert!(scheduled.absolute_position_rms_m < 1e-4);
            assert!(
                local > 1000,
                "the agents cancelled their own wrench: {local}"
            );
        }
    }
}

/// The bounded cancellation is what carries 10 ms: with the schedule alone (agents
/// cancelling the command's 20 ms old wrench) the grasp mode grows and the cell trips.
#[test]
fn ten_milliseconds_need_the_bounded_cancellation() {
    let mut s = carry(0.010, 0.0, true);
    s.schedule.cancellation_age = 0.0;
    let (cl, m) = sim::run(&s, &mut NoObserver).unwrap();
    assert_eq!(cl.counts().local_cancellations, 0);
    assert!(
        m.trip.is_some(),
        "carried without it: {} N",
        m.internal_force_rms_n
    );
}

/// Three arms share grasps between pairs, so their internal loop is stiffer than a
/// pair's two springs in series (`coordinator::internal_stiffness`); with the margins
/// of that stiffness the schedule carries three-arm-carry at 8 ms (with half the
/// grasp stiffness assumed, as for two arms, it diverged at 4 ms).
#[test]
fn three_arms_are_scheduled_on_their_own_stiffness() {
    let s = over_link(common::scenario("three-arm-carry"), 0.008, 0.0, true);
    let m = run(&s);
    println!(
        "three arms, 8 ms: {:.4} mm, {:.3} N RMS, {:.3} N max",
        m.absolute_position_rms_m * 1e3,
        m.internal_force_rms_n,
        m.internal_force_max_n
    );
    assert!(m.trip.is_none(), "{:?}", m.trip);
    assert!(m.internal_force_rms_n < 2.0, "{}", m.internal_force_rms_n);
    assert!(m.absolute_position_rms_m < 1e-4);
}

/// The scales of the last step: (smallest internal, smallest absolute).
fn scales(cl: &ClosedLoop) -> (f64, f64) {
    let g = cl.coordinator.gain_schedule().expect("schedule on");
    (g.internal().min(), g.absolute().min())
}

/// A network that slows from 0 to 8 ms one way during the carry and recovers: the
/// cell keeps running (no trip, no hold), the gains come down and go back to the
/// configured ones, no torque steps, and the status shows the scales.
#[test]
fn a_delay_that_grows_and_falls_back_is_followed_bumplessly_and_ends_at_nominal_gains() {
    // Sized for 8 ms (validity, prediction horizon), started on a fast network.
    let mut s = carry(0.008, 0.0, true);
    s.duration = 10.0;
    let mut cl = ClosedLoop::new(&s).unwrap();
    cl.network.set_delays(0.0, 0.0);
    let (mut lowest, mut held) = (1.0_f64, false);
    let mut steps = common::TorqueSteps::new(&s, &cl);
    for c in 0..s.cycles() {
        let t = c as f64 * 1e-3;
        // 0 until 1.5 s, up to 8 ms at 2.5 s, held until 4 s, back to 0 at 5 s.
        let d = 0.008 * ((t - 1.5).clamp(0.0, 1.0) - (t - 4.0).clamp(0.0, 1.0));
        cl.network.set_delays(d, d);
        cl.cycle(&mut NoObserver).unwrap();
        if t > 1.0 {
            lowest = lowest.min(scales(&cl).0);
        }
        held |= cl.coordinator.mode() == coordinator::CellMode::Holding;
        steps.observe(&cl, t > 1.2);
    }
    let step = steps.largest;
    let (end_internal, end_absolute) = scales(&cl);
    let status = cl.coordinator.status(cl.time_ns());
    let m = cl.metrics(0.0);
    println!(
        "lowest internal scale {lowest:.3}, at the end {end_internal:.4} / {end_absolute:.4}; largest torque step {step:.4} of a limit; internal force RMS {:.3} N, max {:.3} N",
        m.internal_force_rms_n, m.internal_force_max_n
    );
    assert_eq!(cl.coordinator.trip(), None);
    assert!(!held, "a slower network is not an outage");
    assert!(lowest < 0.7, "the gains came down: {lowest}");
    assert!(
        end_internal > 0.99 && end_absolute > 0.99,
        "back to nominal"
    );
    assert!(
        step < 0.05,
        "bumpless: largest torque step {step} of a limit"
    );
    assert!(m.internal_force_max_n < 2.0, "{}", m.internal_force_max_n);
    let gains = status.gains.expect("the status shows the schedule");
    assert!(
        gains
            .internal
            .iter()
            .all(|x| (*x - end_internal).abs() < 0.02 || *x > end_internal)
    );
}

/// A step from 0 to 5 ms one way in mid-carry: no trip, no torque step.
#[test]
fn a_step_in_delay_is_bumpless() {
    let s = carry(0.005, 0.0, true);
    let mut cl = ClosedLoop::new(&s).unwrap();
    cl.network.set_delays(0.0, 0.0);
    let mut steps = common::TorqueSteps::new(&s, &cl);
    for c in 0..s.cycles() {
        if c == 2500 {
            cl.network.set_delays(0.005, 0.005);
        }
        cl.cycle(&mut NoObserver).unwrap();
        steps.observe(&cl, c > 2000);
    }
    let step = steps.largest;
    let m = cl.metrics(0.0);
    println!(
        "step to 5 ms: largest torque step {step:.4} of a limit, scale {:.3}, internal force max {:.3} N",
        scales(&cl).0,
        m.internal_force_max_n
    );
    assert_eq!(cl.coordinator.trip(), None);
    assert!(step < 0.05, "{step}");
    assert!(scales(&cl).0 < 0.8);
}

/// The 20-cycle outage of arm 1 with the schedule on: the cell holds and resumes as
/// without it (docs/robustness.md), not tripped by the outage's missing round trips.
#[test]
fn an_outage_still_holds_with_the_schedule_on() {
    let mut s = carry(0.0, 0.0, true);
    s.network.compensation = false;
    s.network.outages = vec![OutageToml {
        arm: 1,
        at: 2.5,
        duration: 0.02,
    }];
    let mut cl = ClosedLoop::new(&s).unwrap();
    let mut held = false;
    for _ in 0..s.cycles() {
        cl.cycle(&mut NoObserver).unwrap();
        held |= cl.coordinator.mode() == coordinator::CellMode::Holding;
    }
    assert!(held, "the cell never held");
    assert_eq!(cl.coordinator.trip(), None);
    assert_eq!(cl.coordinator.mode(), coordinator::CellMode::Running);
    assert!(
        scales(&cl).0 > 0.99,
        "an ideal network keeps the configured gains"
    );
}
