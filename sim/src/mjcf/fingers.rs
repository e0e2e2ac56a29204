//! A gripper that grasps by contact: two fingers on slide joints across the tool's
//! x axis, each driven by a position actuator whose force limit is the grip force,
//! each with a friction pad that closes on the object's faces. Sized from the
//! object's box and the grasp frame, so that the open fingers stand `opening` off
//! the faces and, closed, press on them with `grip_force` each.
//!
//! The fingers are coupled to move as one, as a parallel gripper's linkage moves
//! them. They sit on a compliant mount: a palm body on three slides and three hinges
//! along the tool's axes whose springs and dampers are the scenario's `[grasp]`
//! stiffness and damping — the gripper's compliance, which coop's own world puts
//! into its grasp spring. A friction grip is rigid (MuJoCo's no-slip solver), and
//! the squeeze's loop, tuned for that compliance, would go unstable on a rigid one.
//!
//! The soft-contact parameters of the pads (and of the supports) are stated here
//! once: [`SOLREF`], [`SOLIMP`]; docs/worlds.md explains them.

use std::fmt::Write;

use crate::scenario::FingersToml;
use arm_dynamics::RigidInertia;
use nalgebra::{Isometry3, Matrix3, Vector3};

use super::xml::num;

/// The pads' and supports' contact `solref` (time constant, damping ratio): 4 ms,
/// critically damped — at least twice MuJoCo's 1 ms step, as MuJoCo asks of a
/// stable soft contact.
pub const SOLREF: &str = "0.004 1";

/// Their `solimp` (impedance from 0.95 at the surface to 0.99 at 1 mm in): a hard
/// contact, so that a pad holds with little creep.
pub const SOLIMP: &str = "0.95 0.99 0.001";

/// Each finger's mass, kg (taken out of the tool lumped into the last link, as the
/// palm's is: [`Fingers::mass_point`]).
pub const FINGER_MASS: f64 = 0.02;

/// Each finger's rotational inertia about its centre, kg·m².
const FINGER_INERTIA: f64 = 1e-6;

/// The palm's mass, kg, and rotational inertia, kg·m²: the least that keep each of
/// the mount's springs at ω·Δt ≤ 1 at [`STEP`] (explicit springs).
fn palm(stiffness: &[f64; 6]) -> (f64, f64) {
    let k_lin = stiffness[..3].iter().copied().fold(0.0, f64::max);
    let k_rot = stiffness[3..].iter().copied().fold(0.0, f64::max);
    (
        (k_lin * STEP * STEP).max(0.02),
        (k_rot * STEP * STEP).max(1e-5),
    )
}

/// The mount's springs are explicit in MuJoCo: each, between the palm and the tip it
/// hangs from, keeps ω·Δt within this at [`STEP`] (symplectic Euler, which MuJoCo's
/// springs are, is unstable from 2).
const MOUNT_OMEGA_DT: f64 = 1.5;

/// The mount's springs: the scenario's `stiffness`, each capped where the palm and
/// the tip it hangs from (`arm`: the tip's apparent mass and inertia on each axis,
/// [`super::arm::apparent_inertia`]) would ring faster than [`MOUNT_OMEGA_DT`] —
/// ω² = k (1/m_arm + 1/m_palm). A light last link meets this: the FR3's flange turns
/// about its own axis with 1.1e-4 kg·m², against which the 1 000 N·m/rad the grasp
/// asks rings at ω·Δt = 3.
pub fn mount_stiffness(stiffness: &[f64; 6], arm: &[f64; 6]) -> [f64; 6] {
    let (mass, inertia) = palm(stiffness);
    std::array::from_fn(|j| {
        let body = if j < 3 { mass } else { inertia };
        let most = MOUNT_OMEGA_DT * MOUNT_OMEGA_DT / (STEP * STEP * (1.0 / arm[j] + 1.0 / body));
        stiffness[j].min(most)
    })
}

/// The mount's joints, by tool axis: slides, then hinges.
const MOUNT_AXES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// The world's physics step the mount is sized for, s (`world.py`'s default).
const STEP: f64 = 0.001;

/// Half a pad's thickness across the face, m.
const PAD_HALF_THICKNESS: f64 = 0.005;

/// How far past the face a closed finger aims, m: the actuator's force is at its
/// limit long before, so a finger presses with the grip force.
const OVERTRAVEL: f64 = 0.01;

/// A finger's joint travel from open to its closed target, m: past the face by
/// [`OVERTRAVEL`].
pub fn travel(spec: &FingersToml) -> f64 {
    spec.opening + OVERTRAVEL
}

/// The fingers of one gripper.
#[derive(Debug, Clone, PartialEq)]
pub struct Fingers {
    /// The object's half-width across the fingers (the tool's x), m.
    pub half_width: f64,
    /// The pad's half-extents along the tool's y and z, m, and its centre's z.
    pub pad: (f64, f64, f64),
    /// The joint's travel from open to closed target, m.
    pub travel: f64,
    /// The actuator's stiffness, N/m, and damping, N·s/m.
    pub gains: (f64, f64),
    /// The parameters they were made from.
    pub spec: FingersToml,
}

impl Fingers {
    /// The fingers that close on a box of `size` (edges along the object's axes, m)
    /// grasped at `grasp` (ᵒT_g, the tool frame there).
    pub fn new(size: &Vector3<f64>, grasp: &Isometry3<f64>, spec: FingersToml) -> Self {
        let r = grasp.rotation.to_rotation_matrix();
        // The box's extent along each tool axis (the face the grasp sits on is
        // normal to the tool's z).
        let extent =
            |axis: usize| -> f64 { (0..3).map(|k| r.matrix()[(k, axis)].abs() * size[k]).sum() };
        let half_width = 0.5 * extent(0);
        let half_y = (0.4 * extent(1)).min(0.03);
        let half_z = (0.2 * extent(2)).min(0.03);
        let travel = travel(&spec);
        // Saturated at the grip force from half the overtravel on; damped to a
        // critical ratio with the finger's mass.
        let kp = spec.grip_force / (0.5 * OVERTRAVEL);
        let kv = 2.0 * (kp * FINGER_MASS).sqrt();
        Self {
            half_width,
            pad: (half_y, half_z, half_z + 0.005),
            travel,
            gains: (kp, kv),
            spec,
        }
    }

    /// Where a finger's joint is when its pad touches the face, m.
    pub fn touching(&self) -> f64 {
        self.spec.opening
    }

    /// The gripper to nest in the tool body of the arm `prefix`: the palm on its
    /// compliant mount (joints `{prefix}grasp_x|y|z|rx|ry|rz`, springs `stiffness`,
    /// dampers `damping`, tool axes) holding the two fingers (bodies, joints and
    /// actuators `{prefix}finger_a|b`, pads `{prefix}finger_a|b_pad`). The palm's
    /// mass and inertia are the least that keep each spring's ω·Δt ≤ 1 at a 1 ms
    /// step (explicit springs), 0.1 kg and 1e-3 kg·m² for the shipped grasps; a
    /// spring the tip (`arm`, its apparent mass and inertia) is too light for is
    /// capped ([`mount_stiffness`]), with a comment in the model saying so. A
    /// `weightless` gripper's bodies are compensated for gravity (MuJoCo's
    /// `gravcomp`): one whose mass the arm's model has no tool to take from.
    pub fn gripper(
        &self,
        prefix: &str,
        (stiffness, damping): (&[f64; 6], &[f64; 6]),
        arm: &[f64; 6],
        pad_bits: &str,
        weightless: bool,
    ) -> String {
        let (mass, inertia) = palm(stiffness);
        let springs = mount_stiffness(stiffness, arm);
        let gravcomp = if weightless { " gravcomp=\"1\"" } else { "" };
        let mut out = format!(
            "<body name=\"{prefix}palm\"{gravcomp}>\n  <inertial pos=\"0 0 0\" mass=\"{}\" diaginertia=\"{i} {i} {i}\"/>\n",
            num(mass),
            i = num(inertia)
        );
        for j in (0..6).filter(|&j| springs[j] < stiffness[j]) {
            let _ = writeln!(
                out,
                "  <!-- grasp_{}: {:.0} instead of the scenario's {}: the tip's apparent {} on this axis would ring on it at a 1 ms step -->",
                MOUNT_AXES[j],
                springs[j],
                stiffness[j],
                if j < 3 {
                    format!("mass {:.3} kg", arm[j])
                } else {
                    format!("inertia {:.2e} kg·m²", arm[j])
                }
            );
        }
        for (j, name) in MOUNT_AXES.iter().enumerate() {
            let axis = match j % 3 {
                0 => "1 0 0",
                1 => "0 1 0",
                _ => "0 0 1",
            };
            let _ = writeln!(
                out,
                "  <joint name=\"{prefix}grasp_{name}\" type=\"{}\" axis=\"{axis}\" stiffness=\"{}\" damping=\"{}\" limited=\"false\"/>",
                if j < 3 { "slide" } else { "hinge" },
                num(springs[j]),
                num(damping[j])
            );
        }
        out.push_str(&self.bodies(prefix, pad_bits, gravcomp));
        out.push_str("</body>\n");
        out
    }

    /// The whole gripper behind the wrist sensor (palm and fingers, the fingers
    /// touching the faces) as a point mass at its centre of mass, tool frame: what
    /// the cell takes out of the tool lumped into the last link, so that the arm,
    /// the tool and the gripper weigh what coop's model says (their rotational
    /// inertia stays in the link: taken out too, the fingers spread across a wide
    /// box would leave no rigid body).
    pub fn mass_point(&self, stiffness: &[f64; 6]) -> RigidInertia {
        let (palm_mass, _) = palm(stiffness);
        let mass = palm_mass + 2.0 * FINGER_MASS;
        // The palm at the tool's origin, the fingers where they touch the faces.
        let fingers: Vector3<f64> = [1.0, -1.0]
            .iter()
            .map(|sign| {
                Vector3::new(
                    sign * (self.half_width + PAD_HALF_THICKNESS),
                    0.0,
                    self.pad.2,
                )
            })
            .sum();
        RigidInertia {
            mass,
            com: fingers * (FINGER_MASS / mass),
            inertia: Matrix3::zeros(),
        }
    }

    /// The two finger bodies; names as [`Self::gripper`] says.
    fn bodies(&self, prefix: &str, pad_bits: &str, gravcomp: &str) -> String {
        let mut out = String::new();
        let (hy, hz, cz) = self.pad;
        for (side, sign) in [("a", 1.0), ("b", -1.0)] {
            // The pad's inner face at x = ±(half-width + opening) when open.
            let x = sign * (self.half_width + self.spec.opening + PAD_HALF_THICKNESS);
            let _ = writeln!(
                out,
                "<body name=\"{prefix}finger_{side}\"{gravcomp}>\n  \
                 <joint name=\"{prefix}finger_{side}\" type=\"slide\" axis=\"{} 0 0\" range=\"0 {}\" limited=\"true\" damping=\"1\"/>\n  \
                 <inertial pos=\"{} 0 {}\" mass=\"{}\" diaginertia=\"{i} {i} {i}\"/>\n  \
                 <geom name=\"{prefix}finger_{side}_pad\" type=\"box\" pos=\"{} 0 {}\" size=\"{} {} {}\" \
                 condim=\"4\" friction=\"{} 0.01 0\" {pad_bits} priority=\"1\" solref=\"{SOLREF}\" solimp=\"{SOLIMP}\" rgba=\"0.15 0.15 0.15 1\"/>\n  \
                 <geom type=\"box\" pos=\"{} 0 {}\" size=\"{} {} {}\" contype=\"0\" conaffinity=\"0\" rgba=\"0.5 0.5 0.5 1\"/>\n\
                 </body>",
                num(-sign),
                num(self.travel),
                num(x),
                num(cz),
                num(FINGER_MASS),
                num(x),
                num(cz),
                num(PAD_HALF_THICKNESS),
                num(hy),
                num(hz),
                num(self.spec.friction),
                // The finger's bar from the palm to the pad, drawn only.
                num(x + sign * 2.0 * PAD_HALF_THICKNESS),
                num(0.5 * (cz + hz)),
                num(PAD_HALF_THICKNESS),
                num(hy),
                num(0.5 * (cz + hz)),
                i = num(FINGER_INERTIA),
            );
        }
        out
    }

    /// The coupling that moves the two fingers as one (a parallel gripper's
    /// linkage: with both actuators at their force limit, nothing else would fix
    /// where the pair stands across the object).
    pub fn coupling(&self, prefix: &str) -> String {
        format!(
            "    <joint name=\"{prefix}fingers\" joint1=\"{prefix}finger_b\" joint2=\"{prefix}finger_a\" polycoef=\"0 1 0 0 0\"/>\n"
        )
    }

    /// The two fingers' position actuators (for the `<actuator>` section).
    pub fn actuators(&self, prefix: &str) -> String {
        let (kp, kv) = self.gains;
        let f = self.spec.grip_force;
        ["a", "b"]
            .iter()
            .map(|side| {
                format!(
                    "    <position name=\"{prefix}finger_{side}\" joint=\"{prefix}finger_{side}\" kp=\"{}\" kv=\"{}\" ctrlrange=\"0 {}\" forcelimited=\"true\" forcerange=\"{} {}\"/>\n",
                    num(kp),
                    num(kv),
                    num(self.travel),
                    num(-f),
                    num(f)
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn fingers_span_the_face_across_the_tools_x() {
        // The left arm of two-arm-pick-place: tool z along the object's +y, tool x
        // along its x (0.3 m wide).
        let grasp = Isometry3::from_parts(
            Vector3::new(0.0, -0.2, 0.0).into(),
            UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, 0.0),
        );
        let f = Fingers::new(&Vector3::new(0.3, 0.4, 0.2), &grasp, FingersToml::default());
        assert!((f.half_width - 0.15).abs() < 1e-12);
        assert!(f.pad.2 + f.pad.1 < 0.4, "the pad lies on the face");
        // Saturated: at touch the actuator asks for more than the grip force.
        let (kp, _) = f.gains;
        assert!(kp * (f.travel - f.touching()) > f.spec.grip_force);
    }

    #[test]
    fn a_mount_spring_is_capped_only_where_the_tip_is_too_light_for_it() {
        let k = [1.0e5, 1.0e5, 1.0e5, 1.0e3, 1.0e3, 1.0e3];
        let (mass, inertia) = palm(&k);
        // A UR5's tip (5–10 kg, 0.2 kg·m²): every spring as the scenario asks.
        let springs = mount_stiffness(&k, &[7.2, 5.0, 10.0, 0.22, 0.2, 0.2]);
        assert_eq!(springs, k);
        // The FR3's flange about its axis (1.1e-4 kg·m²): rz capped, to ω·Δt = 1.5.
        let arm = [2.2, 1.8, 3.3, 0.034, 0.086, 1.1e-4];
        let springs = mount_stiffness(&k, &arm);
        assert!(springs[5] < k[5]);
        let omega_dt = (springs[5] * (1.0 / arm[5] + 1.0 / inertia)).sqrt() * STEP;
        assert!((omega_dt - MOUNT_OMEGA_DT).abs() < 1e-12, "{omega_dt}");
        // The rest, and the palm, unchanged.
        assert_eq!(&springs[..5], &k[..5]);
        assert_eq!(palm(&k), (mass, inertia));
    }
}
