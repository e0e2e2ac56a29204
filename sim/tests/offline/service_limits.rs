//! The service keeps its word, in simulated time: whatever a user does — tasks
//! submitted while others run or wait, cancels, pauses, resumes, a link's outage that
//! holds the cell — the object is never moved faster than the limits its task was
//! checked against and the cell's, measured from the commanded reference every step
//! (linear and angular speed and acceleration, and each joint's speed the reference
//! asks through the arm's Jacobian) and from the world's truth.

use std::collections::HashMap;

use coop_protocol::Pose;
use coop_protocol::task::{MotionLimits, Phase, ReplyOutcome, TaskAction, TaskRequest};
use coop_scenario::OutageToml;
use nalgebra::{DMatrix, DVector, Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use proptest::prelude::*;
use sim::{ClosedLoop, NoObserver, Scenario};

use crate::common;

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose::from_isometry(&Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    ))
}

/// Where the random tasks carry the box: on the table, reachable by both arms.
const TARGETS: [(f64, f64, f64, f64); 4] = [
    (0.30, 0.0, 0.35, 0.0),
    (0.60, 0.0, 0.35, std::f64::consts::FRAC_PI_6),
    (0.45, 0.05, 0.35, 0.2),
    (0.50, -0.03, 0.40, -0.3),
];

/// What the user does at a moment.
#[derive(Debug, Clone)]
enum Op {
    /// Submit a task to target `target`, placed or held, at `scale` of the default
    /// limits, with `times` (s after the lift) when given.
    Submit {
        target: usize,
        place: bool,
        scale: f64,
        times: Option<f64>,
    },
    /// Cancel the running task, or (`queued`) the last one queued.
    Cancel {
        queued: bool,
    },
    Pause,
    Resume,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        6 => (0..TARGETS.len(), any::<bool>(), 0.5..3.0f64, prop::option::weighted(0.6, 0.3..4.0f64))
            .prop_map(|(target, place, scale, times)| Op::Submit { target, place, scale, times }),
        1 => any::<bool>().prop_map(|queued| Op::Cancel { queued }),
        1 => Just(Op::Pause),
        1 => Just(Op::Resume),
    ]
}

/// A user's story: operations at times (s), and maybe one link's outage.
/// One link's outage: (arm, at s, for s).
type Outage = Option<(u16, f64, f64)>;

fn story() -> impl Strategy<Value = (Vec<(f64, Op)>, Outage)> {
    (
        // Dense enough that tasks queue behind tasks that are themselves queued.
        prop::collection::vec((0.2..12.0f64, op()), 3..10),
        prop::option::of((0..2u16, 1.0..20.0f64, 0.05..1.0f64)),
    )
}

/// The worst excess over a limit seen in a run: (ratio, what, when).
#[derive(Debug, Default)]
struct Worst {
    ratio: f64,
    what: String,
}

impl Worst {
    fn note(&mut self, value: f64, limit: f64, what: impl FnOnce() -> String) {
        let r = value / limit;
        if r > self.ratio {
            self.ratio = r;
            self.what = what();
        }
    }
}

/// Each joint's speed the reference twist of each tool asks, q̇ = J⁺ v (the
/// minimum-norm solution; J from the arm's latest state), against its limit.
fn joint_speeds(
    cl: &ClosedLoop,
    s: &Scenario,
    tool_twists: &[Vector6<f64>],
    t: f64,
    worst: &mut Worst,
) {
    for (i, v) in tool_twists.iter().enumerate() {
        let Some(state) = cl.coordinator.latest_state(i) else {
            continue;
        };
        let n = state.q.len();
        let j = DMatrix::from_row_slice(6, n, &state.jacobian);
        let Some(pinv) = j.clone().pseudo_inverse(1e-9).ok() else {
            continue;
        };
        let qd = pinv * DVector::from_column_slice(v.as_slice());
        for (k, w) in qd.iter().enumerate() {
            let limit = s.arms[i].model.joints[k].limits.velocity;
            worst.note(w.abs(), limit, || {
                format!(
                    "t = {t:.3} s: arm {i} joint {k} asked {:.3} rad/s, limit {limit}",
                    w.abs()
                )
            });
        }
    }
}

/// Runs `ops` on the pick-place cell for `seconds` and returns the worst excess of a
/// limit: every step the commanded reference (while the object is carried) against
/// the running task's limits and the cell's, the joints' speeds it asks, and the
/// world's object against the same speeds with the tracking's margin.
fn worst_excess(ops: &[(f64, Op)], outage: Outage, seconds: f64) -> Worst {
    let mut s = common::scenario("two-arm-pick-place");
    s.tasks.clear();
    if let Some((arm, at, duration)) = outage {
        s.network.outages.push(OutageToml { arm, at, duration });
    }
    let cell = s.service.as_ref().unwrap().cell_limits.clone();
    let offsets: Vec<Isometry3<f64>> = s.arms.iter().map(|a| a.grasp).collect();
    let mut cl = ClosedLoop::new(&s).unwrap();
    let mut ops: Vec<_> = ops.to_vec();
    ops.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut next = 0;
    let mut limits: HashMap<u64, MotionLimits> = HashMap::new();
    let mut queued: Vec<u64> = Vec::new();
    let mut worst = Worst::default();
    let steps = (seconds * 1e3).round() as usize;
    for step in 0..steps {
        let t = step as f64 * 1e-3;
        while next < ops.len() && ops[next].0 <= t {
            match &ops[next].1 {
                Op::Submit {
                    target,
                    place,
                    scale,
                    times,
                } => {
                    let (x, y, z, yaw) = TARGETS[*target];
                    let mut r = TaskRequest::carry_to(pose(x, y, z, yaw));
                    r.place = *place;
                    let d = MotionLimits::default();
                    r.limits = MotionLimits {
                        speed: d.speed * scale,
                        acceleration: d.acceleration * scale,
                        angular_speed: d.angular_speed * scale,
                        angular_acceleration: d.angular_acceleration * scale,
                    };
                    if let Some(tk) = times {
                        r.times = vec![*tk];
                    }
                    let limits_of = r.limits;
                    let reply = cl.submit(r);
                    if reply.outcome == ReplyOutcome::Accepted {
                        let id = reply.id.unwrap();
                        limits.insert(id, limits_of);
                        queued.push(id);
                    }
                }
                Op::Cancel { queued: true } => {
                    if let Some(id) = queued.last() {
                        cl.control(TaskAction::Cancel, Some(*id));
                    }
                }
                Op::Cancel { queued: false } => drop(cl.control(TaskAction::Cancel, None)),
                Op::Pause => drop(cl.control(TaskAction::Pause, None)),
                Op::Resume => drop(cl.control(TaskAction::Resume, None)),
            }
            next += 1;
        }
        if let Err(e) = cl.cycle(&mut NoObserver) {
            // A cell that stops (an arm driven into a singularity) is a finding too.
            worst.ratio = f64::INFINITY;
            worst.what = format!("the run stopped: {e}");
            return worst;
        }
        let c = &cl.coordinator;

        let Some(progress) = c.task_progress() else {
            continue;
        };
        queued.retain(|&id| id > progress.id);
        if !matches!(progress.phase, Phase::Carry | Phase::Place) {
            continue;
        }
        let task = limits[&progress.id];
        let speed = task.speed.min(cell.speed);
        let acceleration = task.acceleration.min(cell.acceleration);
        let angular = task.angular_speed.min(cell.angular_speed);
        let angular_acc = task.angular_acceleration.min(cell.angular_acceleration);
        let r = c.reference();
        let tol = 1.0 + 1e-6;
        let lin = |v: &Vector6<f64>| v.fixed_rows::<3>(0).norm();
        let ang = |v: &Vector6<f64>| v.fixed_rows::<3>(3).norm();
        let id = progress.id;
        worst.note(lin(&r.twist), speed * tol, || {
            format!(
                "t = {t:.3} s task {id}: reference at {:.3} m/s, limit {speed}",
                lin(&r.twist)
            )
        });
        worst.note(ang(&r.twist), angular * tol, || {
            format!(
                "t = {t:.3} s task {id}: reference at {:.3} rad/s, limit {angular}",
                ang(&r.twist)
            )
        });
        worst.note(lin(&r.acceleration), acceleration * tol, || {
            format!(
                "t = {t:.3} s task {id}: reference accelerates {:.3} m/s², limit {acceleration}",
                lin(&r.acceleration)
            )
        });
        worst.note(ang(&r.acceleration), angular_acc * tol, || {
            format!(
                "t = {t:.3} s task {id}: reference accelerates {:.3} rad/s², limit {angular_acc}",
                ang(&r.acceleration)
            )
        });
        // Each tool's reference twist: the object's, moved to the grasp.
        let w = r.twist.fixed_rows::<3>(3).into_owned();
        let tools: Vec<Vector6<f64>> = offsets
            .iter()
            .map(|g| {
                let arm = r.orientation * g.translation.vector;
                let v = r.twist.fixed_rows::<3>(0) + w.cross(&arm);
                Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
            })
            .collect();
        joint_speeds(&cl, &s, &tools, t, &mut worst);
        // The object itself, tracking its reference: 20 % and 1 cm/s (0.02 rad/s) of
        // tracking margin.
        let o = &cl.world.object;
        worst.note(o.velocity.norm(), speed * 1.2 + 0.01, || {
            format!(
                "t = {t:.3} s task {id}: the box moves at {:.3} m/s, limit {speed}",
                o.velocity.norm()
            )
        });
        worst.note(o.angular_velocity.norm(), angular * 1.2 + 0.02, || {
            format!(
                "t = {t:.3} s task {id}: the box turns at {:.3} rad/s, limit {angular}",
                o.angular_velocity.norm()
            )
        });
    }
    worst
}

/// The defect as found: a task queued behind another ("back to the first task's end
/// in 0.4 s") was checked from where the running task leaves the object, accepted,
/// and then ran from where the task ahead of it left it, at several times its limits.
#[test]
fn a_task_queued_behind_two_keeps_its_limits() {
    let ops = vec![
        (
            0.5,
            Op::Submit {
                target: 1,
                place: true,
                scale: 1.0,
                times: None,
            },
        ),
        (
            1.0,
            Op::Submit {
                target: 0,
                place: true,
                scale: 1.0,
                times: None,
            },
        ),
        (
            1.5,
            Op::Submit {
                target: 1,
                place: true,
                scale: 1.0,
                times: Some(0.4),
            },
        ),
    ];
    let w = worst_excess(&ops, None, 40.0);
    assert!(
        w.ratio <= 1.0,
        "a limit broken by {:.2}x: {}",
        w.ratio,
        w.what
    );
}

/// The stories' seed: fixed, so that CI runs the same 32 stories every time (a story
/// that fails is then a failure of the change, not of the draw); another with
/// `COOP_STORY_SEED=N` to explore.
fn story_seed() -> u64 {
    std::env::var("COOP_STORY_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(25)
}

/// A story on one line (the shrunk input proptest prints is long and CI's output
/// may cut it).
fn story_line(ops: &[(f64, Op)], outage: Outage) -> String {
    let ops: Vec<String> = ops
        .iter()
        .map(|(t, op)| format!("({t:?}, {op:?})"))
        .collect();
    format!("ops = [{}], outage = {outage:?}", ops.join(", "))
}

proptest! {
    // 32 stories of 30 s each (about 20 s of CI): with the old validation (from where
    // the running task leaves the object) about one story in four broke a limit.
    #![proptest_config(ProptestConfig {
        cases: 32,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(story_seed()),
        ..ProptestConfig::default()
    })]

    /// Random stories never break a limit, and never stop the cell.
    #[test]
    fn no_story_breaks_a_limit((ops, outage) in story()) {
        let w = worst_excess(&ops, outage, 30.0);
        prop_assert!(
            w.ratio <= 1.0,
            "a limit broken by {:.2}x: {}\n{}",
            w.ratio,
            w.what,
            story_line(&ops, outage)
        );
    }
}

/// Found by the property test: a cancel brakes the carried object, and a link's 50 ms
/// outage during the brake holds the cell; at the rejoin the brake went on at the
/// speed it had, and the blend accelerated the reference at 1.06× the task's limit.
/// Now a hold ends the brake where it stopped the object.
#[test]
fn a_cancel_braking_held_by_an_outage_stops_within_its_limits() {
    let ops = vec![
        (0.2, Op::Cancel { queued: false }),
        (
            1.702241587176926,
            Op::Submit {
                target: 1,
                place: false,
                scale: 0.5,
                times: None,
            },
        ),
        (10.380733865737787, Op::Cancel { queued: false }),
    ];
    let w = worst_excess(&ops, Some((0, 10.75684448267164, 0.05)), 30.0);
    assert!(
        w.ratio <= 1.0,
        "a limit broken by {:.2}x: {}",
        w.ratio,
        w.what
    );
}

/// Found by the property test: a link's 50 ms outage mid-carry holds the cell; at the
/// rejoin the carry restarted at the speed it had (0 → 0.08 m/s at once) and the
/// blend back onto the path decelerated at 1.05× the task's limit. Now the rest of
/// the move is re-planned from rest.
#[test]
fn a_carry_held_by_an_outage_goes_on_within_its_limits() {
    let ops = vec![
        (
            0.2,
            Op::Submit {
                target: 2,
                place: true,
                scale: 0.5,
                times: None,
            },
        ),
        (
            1.680623034418551,
            Op::Submit {
                target: 2,
                place: false,
                scale: 0.7606896025392689,
                times: None,
            },
        ),
        (
            6.231328246472002,
            Op::Submit {
                target: 0,
                place: false,
                scale: 0.5,
                times: None,
            },
        ),
    ];
    let w = worst_excess(&ops, Some((0, 6.119234047281989, 0.05)), 30.0);
    assert!(
        w.ratio <= 1.0,
        "a limit broken by {:.2}x: {}",
        w.ratio,
        w.what
    );
}

/// On the real-arm cell (friction, observer, integral action) a carry held twice in
/// quick succession by a stale link goes on without a trip and is done: the rest of
/// the move re-planned from rest at each rejoin, the internal wrench blending back
/// from the measured one. (In a launch, without that blend, the cell tripped at
/// 109.5 N after two such holds; simulated time, without the delays, does not show
/// the difference: this test guards the behaviour, not that cause.)
#[test]
fn a_real_arm_carry_held_twice_goes_on_without_a_trip() {
    let mut s = common::scenario("two-arm-real");
    let carry_at = {
        let mut cl = ClosedLoop::new(&s).unwrap();
        let mut k = 0;
        while cl.coordinator.phase() != Phase::Carry {
            cl.cycle(&mut NoObserver).unwrap();
            k += 1;
            assert!(k < 20_000, "no carry");
        }
        k as f64 * 1e-3
    };
    for (arm, at, duration) in [(1, carry_at + 1.5, 0.05), (0, carry_at + 1.6, 0.05)] {
        s.network.outages.push(OutageToml { arm, at, duration });
    }
    let mut cl = ClosedLoop::new(&s).unwrap();
    let mut holds_seen = false;
    for _ in 0..(s.duration * 1e3) as usize {
        cl.cycle(&mut NoObserver).unwrap();
        holds_seen |= cl.coordinator.mode() == coop_protocol::CellMode::Holding;
    }
    assert!(holds_seen, "the outages did not hold the cell");
    let m = cl.metrics(0.0);
    assert!(m.trip.is_none(), "{:?}", m.trip);
    assert!(
        m.tasks
            .iter()
            .all(|t| t.outcome == coop_protocol::task::TaskOutcome::Done),
        "{:?}",
        m.tasks
    );
}
