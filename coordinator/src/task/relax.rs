//! The fingers' preload, let go before the lift. Fingers close a millimetre from
//! where the tools are (real fingers do; `[[plant.arms]] grasp` in the world), so
//! once closed each grasp's spring pushes the resting object. The internal-force
//! loop takes out what the arms push against each other; what they push together
//! (the net wrench on the object) the table's friction holds, and the lift lets go
//! of it at once: the object jumps in the grasps, and the internal force with it
//! (3.8 N peaks with 1 mm fingers against 1.3 N without, docs/control.md). The
//! remedy: before the lift, move the resting object's reference in the table's
//! plane and about the vertical by the small move that takes that part of the net
//! wrench to zero through the grasps' springs — in rounds, since the support yields
//! too and the box follows part of each move.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

use crate::law::arm_input::ArmInput;
use crate::law::grasp::{w_apply, wt_apply};

/// The largest relaxing move, m and rad: a net wrench that needs more is not the
/// fingers' preload (the object pressed against something); the move stops there.
pub const RELAX_BOUND: (f64, f64) = (0.002, 0.01);

/// A net wrench below this, in the plane of the table (N) and about the vertical
/// (N·m), is let be: a few micrometres of tracking error when the fingers close
/// leave half of it, the sensors' noise a tenth (and it costs the lift nothing
/// measurable).
pub const RELAXED: (f64, f64) = (1.0, 0.1);

/// The rounds of relaxing moves at most: the support's own compliance lets the box
/// follow a move, so a round takes out only part of the wrench (the next round's
/// gain is raised by what the last one achieved).
pub const RELAX_ROUNDS: u32 = 4;

/// The net wrench the arms put on the object, [force; moment about `origin`], world
/// frame: each `h̃_i` is what the object exerts on end-effector i (moment about the
/// end-effector), so the arm exerts −h̃_i on the object there.
pub fn net_wrench(inputs: &[ArmInput], origin: &Vector3<f64>) -> Vector6<f64> {
    inputs
        .iter()
        .map(|a| w_apply(&(a.pose.translation.vector - origin), &-a.wrench))
        .sum()
}

/// One grasp's spring, `stiffness` [k_t ×3, k_r ×3] along the axes of a tool turned
/// by `rotation`, in world axes: block-diagonal R K_t Rᵀ, R K_r Rᵀ.
fn world_stiffness(rotation: &UnitQuaternion<f64>, stiffness: &[f64; 6]) -> Matrix6<f64> {
    let r = rotation.to_rotation_matrix();
    let r = r.matrix();
    let s = stiffness;
    let mut k = Matrix6::zeros();
    k.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(r * Matrix3::from_diagonal(&Vector3::new(s[0], s[1], s[2])) * r.transpose()));
    k.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(r * Matrix3::from_diagonal(&Vector3::new(s[3], s[4], s[5])) * r.transpose()));
    k
}

/// The grasps' stiffness at the object, 6×6 about `origin` (world frame): the
/// change of the net wrench on a fixed object when every tool moves rigidly with a
/// small displacement [dp; dθ] about `origin`, Σ W_i K_i W_iᵀ — tool i moves by
/// W_iᵀ [dp; dθ] = [dp − r_i × dθ; dθ] and its spring K_i (world axes) pushes the
/// object by W_i of what it then feels.
pub fn grasp_stiffness_at(
    inputs: &[ArmInput],
    origin: &Vector3<f64>,
    stiffness: &[[f64; 6]],
) -> Matrix6<f64> {
    let mut k = Matrix6::zeros();
    for (a, s) in inputs.iter().zip(stiffness) {
        let r = a.pose.translation.vector - origin;
        let k_i = world_stiffness(&a.pose.rotation, s);
        for j in 0..6 {
            let col = w_apply(&r, &(k_i * wt_apply(&r, &Vector6::ith(j, 1.0))));
            let sum = k.column(j) + col;
            k.set_column(j, &sum);
        }
    }
    k
}

/// What a resting object's support lets go of at lift-off, of the arms' net wrench
/// `h` ([force; moment], world frame): its friction's part — the force in the
/// table's plane and the moment about the vertical, [f_x, f_y, m_z]. (The weight and
/// the tilt the support carries come off smoothly as the lift takes them.)
pub fn released_at_lift(h: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(h[0], h[1], h[5])
}

/// Whether `released` ([`released_at_lift`]) is small enough to lift with.
pub fn relaxed(released: &Vector3<f64>) -> bool {
    released.fixed_rows::<2>(0).norm() < RELAXED.0 && released.z.abs() < RELAXED.1
}

/// What the support of a resting object held by `inputs` lets go of at the lift
/// ([`released_at_lift`] of their [`net_wrench`]), about the origin of `from`.
pub fn released(from: &Isometry3<f64>, inputs: &[ArmInput]) -> Vector3<f64> {
    released_at_lift(&net_wrench(inputs, &from.translation.vector))
}

/// The relaxing move of the held object's reference `from` (its origin the
/// absolute frame's) against `h`, what the support holds ([`released`]): in the
/// table's plane and about the vertical, δ = −G K⁻¹ H, K the grasps' stiffness for
/// those three (`gain` G, one per component, ≥ 1, makes up for a support that
/// yields too), limited to [`RELAX_BOUND`] (scaled down whole). The pose it ends
/// at; None when H is already [`relaxed`] or K is singular.
pub fn relaxed_pose(
    from: &Isometry3<f64>,
    h: &Vector3<f64>,
    inputs: &[ArmInput],
    stiffness: &[[f64; 6]],
    gain: &Vector3<f64>,
) -> Option<Isometry3<f64>> {
    if relaxed(h) {
        return None;
    }
    let origin = from.translation.vector;
    let k6 = grasp_stiffness_at(inputs, &origin, stiffness);
    let idx = [0, 1, 5];
    let k = Matrix3::from_fn(|r, c| k6[(idx[r], idx[c])]);
    let mut delta = -k.lu().solve(h)?.component_mul(gain);
    let (dp, dth) = (delta.fixed_rows::<2>(0).norm(), delta.z.abs());
    if !(dp.is_finite() && dth.is_finite()) {
        return None;
    }
    let scale = (RELAX_BOUND.0 / dp).min(RELAX_BOUND.1 / dth).min(1.0);
    delta *= scale;
    let p = origin + Vector3::new(delta.x, delta.y, 0.0);
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), delta.z);
    Some(Isometry3::from_parts(
        Translation3::from(p),
        turn * from.rotation,
    ))
}

/// The next round's gains, per component of the released wrench, from what the
/// last round achieved: it went from `before` to `after` under `gain`; a component
/// of which a fraction r was taken out asks 1/r as much next (the secant: the
/// support yields (1 − r)/r as much as the grasps along it; r > 1, a move past the
/// point of release — the object slid on the support and stuck on the other side —
/// asks less), within 0.25–20. A component already below its [`RELAXED`] bound, or
/// that did not fall (the others' coupling, or noise), keeps its gain. None when
/// the round made the released wrench no smaller (weighing a N·m as 10 N) without
/// any component passing its point of release: relaxing stops there.
pub fn next_gain(
    gain: &Vector3<f64>,
    before: &Vector3<f64>,
    after: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let w = Vector3::new(1.0, 1.0, 10.0);
    let small = [RELAXED.0 / 2.0, RELAXED.0 / 2.0, RELAXED.1];
    let passed = (0..3).any(|j| before[j].abs() >= small[j] && after[j] * before[j] < 0.0);
    if after.component_mul(&w).norm() >= before.component_mul(&w).norm() && !passed {
        return None;
    }
    Some(Vector3::from_fn(|j, _| {
        if before[j].abs() < small[j] {
            return gain[j];
        }
        let r = 1.0 - after[j] / before[j];
        if r <= 0.05 {
            return gain[j];
        }
        (gain[j] / r).clamp(0.25, 20.0)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix6;

    fn arm(pose: Isometry3<f64>, wrench: Vector6<f64>) -> ArmInput {
        ArmInput {
            pose,
            twist: Vector6::zeros(),
            lambda: Matrix6::identity(),
            mu: Vector6::zeros(),
            wrench,
        }
    }

    const K: [f64; 6] = [1.0e5, 2.0e5, 1.5e5, 1.0e3, 2.0e3, 1.5e3];

    fn tools() -> [Isometry3<f64>; 2] {
        [
            Isometry3::from_parts(
                Translation3::new(0.4, -0.2, 0.35),
                UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, 0.0),
            ),
            Isometry3::from_parts(
                Translation3::new(0.4, 0.2, 0.35),
                UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.3),
            ),
        ]
    }

    /// What each tool feels with its spring stretched by `d` (world): h̃ = −(the
    /// spring's force on the object) = −K d.
    fn felt(tool: &Isometry3<f64>, d: &Vector6<f64>) -> Vector6<f64> {
        -(world_stiffness(&tool.rotation, &K) * d)
    }

    /// The springs' stretch after both tools move rigidly by `moved` (the object
    /// fixed): each tool's own displacement added to its stretch.
    fn after(moved: &Isometry3<f64>, stretch: &[Vector6<f64>]) -> Vec<ArmInput> {
        tools()
            .iter()
            .zip(stretch)
            .map(|(tool, s)| {
                let t = moved * tool;
                let dp = t.translation.vector - tool.translation.vector;
                let dth = (t.rotation * tool.rotation.inverse()).scaled_axis();
                let d = s + Vector6::new(dp.x, dp.y, dp.z, dth.x, dth.y, dth.z);
                arm(t, felt(&t, &d))
            })
            .collect()
    }

    /// Two springs on a fixed object, stretched by their fingers' offsets (1 mm,
    /// a milliradian): the relaxing move of both tools takes the part of the net
    /// wrench a table's friction would hold — the force in its plane, the moment
    /// about the vertical — to zero (to first order), in the direction that does it
    /// (a flipped sign doubles it), and leaves the vertical force as it was.
    #[test]
    fn the_relaxing_move_zeroes_what_the_support_would_let_go_of() {
        let object = Isometry3::translation(0.4, 0.0, 0.35);
        let stretch: Vec<Vector6<f64>> = [
            Vector6::new(0.0, 0.001, 0.0, 0.001, 0.0, 0.0),
            Vector6::new(0.001, 0.0, 0.0005, 0.0, 0.0, -0.001),
        ]
        .iter()
        .zip(tools())
        .map(|(e, t)| {
            let r = t.rotation.to_rotation_matrix();
            let (a, b) = (r * e.fixed_rows::<3>(0), r * e.fixed_rows::<3>(3));
            Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
        })
        .collect();
        let inputs = after(&Isometry3::identity(), &stretch);
        let origin = object.translation.vector;
        let before = net_wrench(&inputs, &origin);
        let released = released_at_lift(&before);
        assert_eq!(released, super::released(&object, &inputs));
        assert!(!relaxed(&released), "{released}");
        let pose = relaxed_pose(&object, &released, &inputs, &[K; 2], &Vector3::repeat(1.0))
            .expect("a move");
        // Only in the table's plane and about the vertical.
        assert!((pose.translation.vector.z - origin.z).abs() < 1e-15);
        let turn = (pose.rotation * object.rotation.inverse()).scaled_axis();
        assert!(turn.x.abs() < 1e-15 && turn.y.abs() < 1e-15, "{turn}");
        let left = net_wrench(&after(&(pose * object.inverse()), &stretch), &origin);
        let left_released = released_at_lift(&left);
        assert!(
            left_released.norm() < 2e-3 * released.norm(),
            "{released} → {left_released}"
        );
        assert!(
            (left.z - before.z).abs() < 0.05 * before.z.abs().max(1.0),
            "{before} {left}"
        );
        let dp = (pose.translation.vector - origin).norm();
        assert!(dp > 1e-5 && dp < RELAX_BOUND.0, "moved {dp} m");
    }

    #[test]
    fn a_net_wrench_beyond_a_preload_moves_only_as_far_as_the_bound() {
        let object = Isometry3::translation(0.4, 0.0, 0.35);
        // Both tools feel 2 kN along x: 1 cm of springs.
        let push = Vector6::new(2000.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let at = |y: f64, h: Vector6<f64>| arm(Isometry3::translation(0.4, y, 0.35), h);
        let inputs = [at(-0.2, push), at(0.2, push)];
        let one = Vector3::repeat(1.0);
        let h = released(&object, &inputs);
        let pose = relaxed_pose(&object, &h, &inputs, &[K; 2], &one).expect("a move");
        let d = pose.translation.vector - object.translation.vector;
        assert!((d.norm() - RELAX_BOUND.0).abs() < 1e-12, "{d}");
        // The object feels the arms pull it −x: the tools move +x to let go.
        assert!(d.x > 0.0);
        // Within the noise of a good grasp: nothing to do.
        let small = Vector6::new(0.3, 0.2, 5.0, 0.0, 0.0, 0.01);
        let quiet = [at(-0.2, small), at(0.2, small)];
        let h = released(&object, &quiet);
        assert_eq!(relaxed_pose(&object, &h, &quiet, &[K; 2], &one), None);
    }

    /// A round that took out half of a component doubles its gain; one that took
    /// out nothing of it, or a component already small, keeps it; one that went 2.5
    /// times as far as the point of release asks 0.4 as much; a round that left more
    /// than it found, and passed no point of release, stops the relaxing.
    #[test]
    fn the_next_rounds_gain_asks_what_the_last_fell_short_of() {
        let g = Vector3::repeat(1.0);
        let next = next_gain(
            &g,
            &Vector3::new(4.0, 2.0, 0.02),
            &Vector3::new(2.0, 2.5, 0.01),
        )
        .unwrap();
        assert!((next.x - 2.0).abs() < 1e-12, "{next}");
        assert_eq!(next.y, 1.0, "it did not fall: {next}");
        assert_eq!(next.z, 1.0, "already small: {next}");
        let past = next_gain(
            &g,
            &Vector3::new(1.0, 0.0, 0.0),
            &Vector3::new(-1.5, 0.0, 0.0),
        );
        assert!((past.unwrap().x - 0.4).abs() < 1e-12, "{past:?}");
        assert_eq!(
            next_gain(
                &g,
                &Vector3::new(1.0, 0.0, 0.0),
                &Vector3::new(1.5, 0.0, 0.0)
            ),
            None
        );
        let far = next_gain(
            &g,
            &Vector3::new(4.0, 0.0, 0.0),
            &Vector3::new(3.99, 0.0, 0.0),
        );
        assert_eq!(far.unwrap().x, 1.0, "below 5 %: noise, not a support");
        let soft = next_gain(
            &Vector3::repeat(5.0),
            &Vector3::new(4.0, 0.0, 0.0),
            &Vector3::new(3.2, 0.0, 0.0),
        );
        assert_eq!(soft.unwrap().x, 20.0, "bounded");
    }
}
