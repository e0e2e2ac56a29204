//! An uncalibrated cell (`two-arm-uncalibrated`, `[[plant.arms]]`, `[plant.object]`):
//! each kinematic error is where the world puts it — true = nominal · error, the
//! error in the nominal frame, pinned here so a flipped composition fails — the
//! controller keeps the nominal values, bad errors are refused naming the field, and
//! the carry copes: the internal-force loop absorbs what a stiff grasp would turn into
//! hundreds of newtons, while the object's own offset stays in where it is put down.

use arm_dynamics::ArmDynamics;
use arm_dynamics::dh::PoseToml;
use coop_protocol::task::TaskOutcome;
use nalgebra::{Isometry3, Vector3};
use sim::scenario::imperfections::ArmErrorToml;
use sim::world::World;
use sim::{NoObserver, Scenario};

use crate::common::{scenario, scenario_path};

fn pose(xyz: [f64; 3], rpy: [f64; 3]) -> PoseToml {
    PoseToml { xyz, rpy }
}

/// The nominal tool pose of arm `i` at joints `q`, as the controller computes it.
fn nominal_tip(s: &Scenario, i: usize, q: &[f64]) -> Isometry3<f64> {
    let mut d = ArmDynamics::new(s.arms[i].model.clone());
    d.update_joint_space(q, &vec![0.0; q.len()]).unwrap();
    *d.tip_pose()
}

fn close(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let e = a.inverse() * b;
    (e.translation.vector.norm(), e.rotation.angle())
}

#[test]
fn a_base_error_moves_the_true_tool_by_the_error_in_the_nominal_base_frame() {
    let mut s = scenario("two-arm-pick-place");
    let err = pose([0.004, -0.002, 0.001], [0.003, -0.002, 0.01]);
    s.plant.arms = vec![ArmErrorToml {
        base: Some(err),
        ..Default::default()
    }];
    let w = World::new(&s);
    let q = &w.arms[0].q;
    let base = s.arms[0].model.base;
    // tip = base · FK(q): the true one is base · error · FK(q).
    let expect = base * err.to_isometry() * base.inverse() * nominal_tip(&s, 0, q);
    let (dp, da) = close(w.arm_dynamics(0).tip_pose(), &expect);
    assert!(dp < 1e-12 && da < 1e-12, "{dp} m, {da} rad");
    // The other composition order is a different pose (what the pin catches).
    let flipped = err.to_isometry() * nominal_tip(&s, 0, q);
    assert!(close(w.arm_dynamics(0).tip_pose(), &flipped).0 > 1e-3);
    // The second arm has no entry: it is where the scenario says.
    let q1 = &w.arms[1].q;
    let (dp, da) = close(w.arm_dynamics(1).tip_pose(), &nominal_tip(&s, 1, q1));
    assert!(dp < 1e-12 && da < 1e-12);
}

#[test]
fn fingers_hold_off_the_tool_frame_by_the_grasp_error() {
    // A scripted cell starts holding: its grasps are the scenario's, composed with
    // the error (in the grasp's frame).
    let mut s = scenario("two-arm-carry");
    let err = pose([0.0, 0.001, 0.002], [0.0, 0.0, 0.004]);
    s.plant.arms = vec![
        ArmErrorToml::default(),
        ArmErrorToml {
            grasp: Some(err),
            ..Default::default()
        },
    ];
    let w = World::new(&s);
    let held = w.object.pose.inverse() * w.grasp_frame(1);
    let (dp, da) = close(&held, &(s.arms[1].grasp * err.to_isometry()));
    assert!(dp < 1e-12 && da < 1e-12, "{dp} m, {da} rad");
    let held0 = w.object.pose.inverse() * w.grasp_frame(0);
    assert!(close(&held0, &s.arms[0].grasp).0 < 1e-12);
}

#[test]
fn a_tool_centre_of_mass_error_moves_the_tools_weight_not_its_mass() {
    let mut s = scenario("two-arm-pick-place");
    let delta = [0.005, 0.0, -0.003];
    s.plant.arms = vec![ArmErrorToml {
        tool_com: delta,
        ..Default::default()
    }];
    let w = World::new(&s);
    let nominal = s.arms[0].tool.unwrap();
    let tool = w.arms[0].tool.unwrap();
    assert_eq!(tool.mass, nominal.mass);
    assert!((tool.com - nominal.com - Vector3::from(delta)).norm() < 1e-15);
    // The last body holds the tool: its mass is the same, its centre of mass moved
    // by the tool's share of the shift (tip frame, turned into the body's by `tip`).
    let lumped = s.arms[0].model.bodies.last().unwrap();
    let plant = w.arm_dynamics(0).model().bodies.last().unwrap();
    assert!((plant.mass - lumped.mass).abs() < 1e-12);
    let tip = s.arms[0].model.tip;
    let shift = tip.rotation * Vector3::from(delta) * (nominal.mass / lumped.mass);
    assert!((plant.com - lumped.com - shift).norm() < 1e-12);
}

#[test]
fn the_object_lies_off_its_nominal_pose_by_its_error() {
    let s = scenario("two-arm-uncalibrated");
    let w = World::new(&s);
    let off = s.object_pose.inverse() * w.object.pose;
    // [plant.object] pose = 2 mm, −1 mm, 10 mrad about z: on the table it stays so
    // (its weight settles it a hair into the table's compliance, no more).
    let t = off.translation.vector;
    assert!(
        (t.x - 0.002).abs() < 1e-5 && (t.y + 0.001).abs() < 1e-5,
        "{t}"
    );
    assert!((off.rotation.angle() - 0.01).abs() < 1e-5);
}

#[test]
fn imperfections_that_are_another_cell_are_refused_naming_the_field() {
    let path = scenario_path("two-arm-pick-place");
    let base = std::fs::read_to_string(&path).unwrap();
    let cases = [
        (
            "[[plant.arms]]\nbase = { xyz = [0.2, 0.0, 0.0] }\n",
            "plant.arms[0].base",
            "200.0 mm off",
        ),
        (
            "[[plant.arms]]\n[[plant.arms]]\ngrasp = { rpy = [0.0, 0.5, 0.0] }\n",
            "plant.arms[1].grasp",
            "0.500 rad off",
        ),
        (
            "[[plant.arms]]\ntool_com = [0.0, 0.0, 0.08]\n",
            "plant.arms[0].tool_com",
            "within 50 mm",
        ),
        (
            "[[plant.arms]]\n[[plant.arms]]\n[[plant.arms]]\n",
            "plant.arms",
            "3 entries: the scenario has 2 arms",
        ),
        (
            "[plant]\nobject = { pose = { xyz = [0.006, 0.0, 0.0] } }\n",
            "plant.object.pose",
            "capture tolerance",
        ),
        (
            "[[plant.arms]]\nbase = { xyz = [nan, 0.0, 0.0] }\n",
            "plant.arms[0].base",
            "finite",
        ),
    ];
    for (extra, field, reason) in cases {
        let e = Scenario::parse(&format!("{base}\n{extra}"), &path)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("two-arm-pick-place.toml") && e.contains(field) && e.contains(reason),
            "{extra}: {e}"
        );
    }
}

/// The shipped uncalibrated cell, uncalibrated (its calibration tasks left out):
/// both carries are carried and placed. Its arms disagree by millimetres about where the box is, which two 1e5 N/m grasps
/// would turn into hundreds of newtons; the internal-force loop keeps the true
/// internal force within a newton of the ideal cell's. What no loop can see — the
/// box lying 10 mrad off where it was expected — is where it is put down.
#[test]
fn an_uncalibrated_cell_carries_and_its_internal_force_loop_absorbs_the_base_errors() {
    let ideal = sim::run(&scenario("two-arm-pick-place"), &mut NoObserver)
        .unwrap()
        .1;
    let mut s = scenario("two-arm-uncalibrated");
    s.tasks
        .retain(|t| t.request.calibrate.is_none() && t.request.place);
    s.duration = 30.0;
    let m = sim::run(&s, &mut NoObserver).unwrap().1;
    assert!(m.trip.is_none(), "{:?}", m.trip);
    assert!(
        m.tasks.len() == 2 && m.tasks.iter().all(|t| t.outcome == TaskOutcome::Done),
        "{:?}",
        m.tasks
    );
    let (f, f0) = (
        m.internal_force_true_rms_n.unwrap(),
        ideal.internal_force_true_rms_n.unwrap(),
    );
    assert!(
        f > f0 + 0.1,
        "the errors act: {f} N against the ideal {f0} N"
    );
    assert!(f < f0 + 2.0, "absorbed: {f} N against the ideal {f0} N");
    for t in &m.tasks {
        // The box's 10 mrad offset stays in it: placed 9–11 mrad off its goal.
        let a = t.place_orientation_error_rad.unwrap();
        assert!((0.009..0.011).contains(&a), "{a} rad");
    }
}

/// The grasp closes where the fingers touch: an object lying up to the capture
/// tolerance from where the scenario says — here 3.6 mm and 4 mrad, 4.4 mm at the
/// grasp frames of a 5 mm tolerance — is squeezed to its desired 20 N within 10 %
/// (the world's grasps, not the sensors), and its carry's true internal force is
/// within 0.05 N of the object that lies where it is expected.
#[test]
fn an_object_off_by_up_to_the_capture_tolerance_is_squeezed_as_asked() {
    let carry = |off: Option<PoseToml>| {
        let mut s = scenario("two-arm-pick-place");
        // The first task only, held at the end (its place would put a corner of the
        // offset box over the table's edge).
        s.tasks.truncate(1);
        s.tasks[0].request.place = false;
        s.duration = 12.0;
        s.plant.object.pose = off;
        let m = sim::run(&s, &mut NoObserver).unwrap().1;
        assert!(m.trip.is_none(), "{:?}", m.trip);
        assert_eq!(m.tasks.len(), 1);
        assert_eq!(m.tasks[0].outcome, TaskOutcome::Done, "{:?}", m.tasks);
        m.internal_force_true_rms_n.unwrap()
    };
    let nominal = carry(None);
    let off = carry(Some(pose([0.002, -0.003, 0.0], [0.0, 0.0, 0.004])));
    assert!(
        off <= 0.1 * 20.0,
        "squeezed within 10 %: {off} N RMS off 20 N"
    );
    assert!(
        off <= nominal + 0.05,
        "as the nominal object: {off} N against {nominal} N"
    );
}

/// Fingers that close a millimetre off their tools stretch their grasps by that
/// much; what the loops leave of it the table's friction holds — a net push and a
/// turn of the resting box — and lets go at the lift, shearing the grasps. The cell
/// relaxes it before the lift (`coordinator/src/task/relax.rs`): two-arm-uncalibrated's
/// carries with its fingers' errors alone carry as those without (true internal
/// force RMS within 0.03 N, the largest measured internal force below 1.2 N, where
/// the lift sheared 3.8 N before).
#[test]
fn fingers_off_their_tools_are_relaxed_before_the_lift() {
    let carries = |fingers: bool| {
        let mut s = scenario("two-arm-uncalibrated");
        s.tasks
            .retain(|t| t.request.calibrate.is_none() && t.request.place);
        s.duration = 30.0;
        let errors: Vec<ArmErrorToml> = s
            .plant
            .arms
            .iter()
            .map(|a| ArmErrorToml {
                grasp: a.grasp.filter(|_| fingers),
                ..ArmErrorToml::default()
            })
            .collect();
        s.plant = sim::scenario::real_arm::PlantToml {
            arms: errors,
            ..Default::default()
        };
        let m = sim::run(&s, &mut NoObserver).unwrap().1;
        assert!(m.trip.is_none(), "{:?}", m.trip);
        assert!(
            m.tasks.iter().all(|t| t.outcome == TaskOutcome::Done),
            "{:?}",
            m.tasks
        );
        m
    };
    let (with, without) = (carries(true), carries(false));
    let (f, f0) = (
        with.internal_force_true_rms_n.unwrap(),
        without.internal_force_true_rms_n.unwrap(),
    );
    println!(
        "fingers 1 mm off: {f:.3} N RMS (max {:.2} N); without: {f0:.3} N (max {:.2} N)",
        with.internal_force_max_n, without.internal_force_max_n
    );
    assert!(f <= f0 + 0.03, "{f} N against {f0} N");
    assert!(
        with.internal_force_max_n < 1.2,
        "{} N",
        with.internal_force_max_n
    );
}

/// The true internal force is read in the frame the controller works in: a cell
/// whose arms are all off the world by one rigid turn (3 mrad about a vertical —
/// what a bases calibration, relative to arm 0, leaves of arm 0's own error) carries with the true internal force of the cell that is
/// not off at all. Read in the world's own axes, the squeeze's 20 N turned by 3 mrad
/// would count as 0.06 N of internal force that no grasp carries.
#[test]
fn a_cell_turned_as_a_whole_carries_with_the_true_internal_force_of_one_that_is_not() {
    let ideal = scenario("two-arm-pick-place");
    let mut turned = ideal.clone();
    // About the vertical through the middle of the carries (x = 0.45 m): the box,
    // where the scenario puts it, is then within 0.5 mm of where the arms expect it
    // (10 mrad put the first place's corner over the table's edge: the support check
    // has no margin for the box's own offset).
    let middle = Isometry3::translation(0.45, 0.0, 0.0);
    let turn = middle * Isometry3::rotation(Vector3::z() * 0.003) * middle.inverse();
    turned.plant.arms = ideal
        .arms
        .iter()
        .map(|a| {
            let e = a.model.base.inverse() * turn * a.model.base;
            let (roll, pitch, yaw) = e.rotation.euler_angles();
            ArmErrorToml {
                base: Some(pose(e.translation.vector.into(), [roll, pitch, yaw])),
                ..Default::default()
            }
        })
        .collect();
    let w = World::new(&turned);
    for i in 0..2 {
        let q = &w.arms[i].q;
        let (dp, da) = close(
            w.arm_dynamics(i).tip_pose(),
            &(turn * nominal_tip(&turned, i, q)),
        );
        assert!(dp < 1e-9 && da < 1e-9, "arm {i}: {dp} m, {da} rad");
    }
    let run = |s: &Scenario| sim::run(s, &mut NoObserver).unwrap().1;
    let (a, b) = (run(&ideal), run(&turned));
    for m in [&a, &b] {
        assert!(
            m.tasks.iter().all(|t| t.outcome == TaskOutcome::Done),
            "{:?}",
            m.tasks
        );
    }
    let (fa, fb) = (
        a.internal_force_true_rms_n.unwrap(),
        b.internal_force_true_rms_n.unwrap(),
    );
    println!("true internal force: {fa:.4} N as written, {fb:.4} N turned by 3 mrad");
    assert!((fb - fa).abs() < 0.02, "{fa} N against {fb} N");
}
