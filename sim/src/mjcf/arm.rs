//! One arm as MJCF: the chain of [`ArmModel`] as nested bodies. Body `i` sits at
//! `origin_i · motion_i(0)` in its parent — the joint's constant offset baked into
//! the placement, so MuJoCo's `qpos` is coop's `q` — and turns (slides) about its
//! joint's axis, which that placement leaves where it was. Each body carries its
//! lumped inertia (the tool in the last one), each joint its limits and armature;
//! the tip is a site.

use std::fmt::Write;

use arm_dynamics::{ArmModel, Joint, JointKind, RigidInertia};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

use super::xml::{escape, num, pose, vec3};

/// The names of arm `i`'s elements start with this.
pub fn prefix(i: usize) -> String {
    format!("arm{i}_")
}

/// The name of the site at arm `prefix`'s tip.
pub fn tip_site(prefix: &str) -> String {
    format!("{prefix}tip")
}

/// Why an arm has no MJCF: a body MuJoCo cannot simulate as coop does.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{model}, body {body}: {reason}")]
pub struct UnphysicalBody {
    /// The arm model's name.
    pub model: String,
    /// The body's name.
    pub body: String,
    /// What is wrong with it.
    pub reason: String,
}

/// The tip's apparent mass, kg, along each of its own axes and apparent inertia,
/// kg·m², about each, at joints `q`: what a force or a moment applied there alone
/// meets, 1 / (J M⁻¹ Jᵀ)ₖₖ in the tip's axes (the whole arm free to move). A tip
/// that cannot move along an axis at `q` (a singular arm) meets an infinite one.
pub fn apparent_inertia(m: &ArmModel, q: &[f64]) -> Result<[f64; 6], arm_dynamics::StateError> {
    let mut d = arm_dynamics::ArmDynamics::new(m.clone());
    d.update_joint_space(q, &vec![0.0; q.len()])?;
    let r = d.tip_pose().rotation.to_rotation_matrix();
    let j = d.jacobian();
    let m_inv_jt = d
        .mass_matrix()
        .clone()
        .cholesky()
        .expect("a mass matrix is positive definite")
        .solve(&j.transpose());
    let inv = j * m_inv_jt;
    let mut out = [0.0; 6];
    for (k, o) in out.iter_mut().enumerate() {
        // The tip's axis k (linear, then angular) in world axes.
        let axis = r.matrix().column(k % 3).into_owned();
        let block = inv.fixed_view::<3, 3>(3 * (k / 3), 3 * (k / 3));
        let mobility = (axis.transpose() * block * axis)[0];
        *o = if mobility > 0.0 {
            1.0 / mobility
        } else {
            f64::INFINITY
        };
    }
    Ok(out)
}

/// A joint's friction as MuJoCo models it: viscous `damping`, N·m·s/rad, and dry
/// `frictionloss`, N·m (a constraint that holds the joint still below it and opposes
/// its motion with it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointDrag {
    /// Viscous friction, N·m·s/rad.
    pub damping: f64,
    /// Dry (Coulomb) friction, N·m.
    pub frictionloss: f64,
}

impl JointDrag {
    /// Per joint, MuJoCo's approximation of the friction `f` (the plant's,
    /// [`PlantToml::joint_friction_model`](crate::scenario::PlantToml::joint_friction_model));
    /// empty when it is zero. Its breakaway (`stiction`) has no MuJoCo counterpart:
    /// a `frictionloss` is the same at rest and in motion, so it is the Coulomb level.
    pub fn of(f: &arm_dynamics::JointFriction) -> Vec<JointDrag> {
        if f.is_zero() {
            return Vec::new();
        }
        f.viscous
            .iter()
            .zip(&f.coulomb)
            .map(|(&damping, &frictionloss)| JointDrag {
                damping,
                frictionloss,
            })
            .collect()
    }

    /// ` damping="…" frictionloss="…"`, each only when not zero.
    fn attributes(&self) -> String {
        let mut a = String::new();
        if self.damping != 0.0 {
            let _ = write!(a, " damping=\"{}\"", num(self.damping));
        }
        if self.frictionloss != 0.0 {
            let _ = write!(a, " frictionloss=\"{}\"", num(self.frictionloss));
        }
        a
    }
}

/// Appends arm `m`'s chain to `out`: a base body at `m.base` (fixed to its parent)
/// and the moving bodies inside it, `indent` levels deep; `at_tip` (MJCF elements
/// in the tip's frame, one per line, unindented) goes into the last body, placed at
/// the tip; `geoms[0]` (the base's) and `geoms[i + 1]` (body i's), where given, go
/// into those bodies the same way; `drag[i]`, where given, is joint i's friction.
/// Fails on a body MuJoCo
/// refuses (no mass, or an inertia that is no rigid body's) unless it is the first,
/// which turns about a fixed axis only and is given an equivalent one ([`physical`]).
pub fn write_chain(
    out: &mut String,
    m: &ArmModel,
    prefix: &str,
    indent: usize,
    at_tip: &str,
    geoms: &[String],
    drag: &[JointDrag],
) -> Result<(), UnphysicalBody> {
    let pad = |d: usize| "  ".repeat(indent + d);
    let body_geoms = |out: &mut String, k: usize, d: usize| {
        for line in geoms.get(k).map_or("", String::as_str).lines() {
            let _ = writeln!(out, "{}{line}", pad(d));
        }
    };
    let _ = writeln!(
        out,
        "{}<body name=\"{}\" {}>",
        pad(0),
        escape(&format!("{prefix}{}", m.base_name)),
        pose(&m.base)
    );
    body_geoms(out, 0, 1);
    for (i, (j, b)) in m.joints.iter().zip(&m.bodies).enumerate() {
        let d = i + 1;
        let name = body_name(m, i);
        let _ = writeln!(
            out,
            "{}<body name=\"{}\" {}>",
            pad(d),
            escape(&format!("{prefix}{name}")),
            pose(&(j.origin * j.motion(0.0)))
        );
        let kind = match j.kind {
            JointKind::Revolute => "hinge",
            JointKind::Prismatic => "slide",
        };
        let range = if j.limits.lower.is_finite() && j.limits.upper.is_finite() {
            format!(" range=\"{} {}\"", num(j.limits.lower), num(j.limits.upper))
        } else {
            String::new()
        };
        let drag = drag.get(i).map_or(String::new(), JointDrag::attributes);
        let _ = writeln!(
            out,
            "{}<joint name=\"{}\" type=\"{kind}\" axis=\"{}\"{range} armature=\"{}\"{drag}/>",
            pad(d + 1),
            escape(&format!("{prefix}{}", j.name)),
            vec3(&j.axis),
            num(j.armature)
        );
        let b = physical(b, j, i == 0).map_err(|reason| UnphysicalBody {
            model: m.name.clone(),
            body: name.clone(),
            reason,
        })?;
        let _ = writeln!(
            out,
            "{}<inertial pos=\"{}\" mass=\"{}\" {}/>",
            pad(d + 1),
            vec3(&b.com),
            num(b.mass),
            principal(&b.inertia)
        );
        body_geoms(out, i + 1, d + 1);
    }
    let _ = writeln!(
        out,
        "{}<site name=\"{}\" {}/>",
        pad(m.dof() + 1),
        escape(&tip_site(prefix)),
        pose(&m.tip)
    );
    if !at_tip.is_empty() {
        let _ = writeln!(
            out,
            "{}<frame name=\"{}\" {}>",
            pad(m.dof() + 1),
            escape(&format!("{prefix}tool")),
            pose(&m.tip)
        );
        for line in at_tip.lines() {
            let _ = writeln!(out, "{}{line}", pad(m.dof() + 2));
        }
        let _ = writeln!(out, "{}</frame>", pad(m.dof() + 1));
    }
    for d in (0..=m.dof()).rev() {
        let _ = writeln!(out, "{}</body>", pad(d));
    }
    Ok(())
}

/// The smallest mass MuJoCo takes for a moving body (its `mjMINVAL` is 1e-15).
const LEAST_MASS: f64 = 1e-12;

/// Moving body `i`'s name in `m`'s chain (before the arm's prefix): the model's,
/// or `link{i}`.
pub fn body_name(m: &ArmModel, i: usize) -> String {
    m.body_names
        .get(i)
        .cloned()
        .unwrap_or_else(|| format!("link{i}"))
}

/// Whether MuJoCo takes `b` as it is: a mass of at least [`LEAST_MASS`], and
/// principal inertias that are positive and satisfy A + B ≥ C.
pub fn rigid(b: &RigidInertia) -> bool {
    let d = b.inertia.symmetric_eigen().eigenvalues;
    let (l0, l1, l2) = (d[0], d[1], d[2]);
    let triangle = l0 + l1 >= l2 && l1 + l2 >= l0 && l0 + l2 >= l1;
    b.mass > LEAST_MASS && d.min() > 0.0 && triangle
}

/// Body `b` as MuJoCo can take it. A DH table may give a body no mass and only its
/// inertia about its joint (PUMA 560's waist: I_yy = 0.35 alone), which no rigid
/// body has. For the first body of a fixed base that is exact to change: it only
/// ever turns about its joint's axis `a`, so only aᵀ I a and the mass's moment
/// about the axis act — it gets `LEAST_MASS` on the axis and I + (aᵀ I a)(1 − a aᵀ).
/// Any other such body is refused with the reason.
fn physical(b: &RigidInertia, j: &Joint, first: bool) -> Result<RigidInertia, String> {
    if rigid(b) {
        return Ok(*b);
    }
    let d = b.inertia.symmetric_eigen().eigenvalues;
    let (l0, l1, l2) = (d[0], d[1], d[2]);
    if !first || j.kind != JointKind::Revolute {
        return Err(format!(
            "mass {} kg and principal inertias {l0}, {l1}, {l2} kg·m² are no rigid body's (MuJoCo needs a positive mass and A + B ≥ C)",
            b.mass
        ));
    }
    let a = j.axis.into_inner();
    let about = a.dot(&(b.inertia * a));
    let inertia = b.inertia + (Matrix3::identity() - a * a.transpose()) * about;
    // The mass's moment about the axis through the joint's origin is unchanged when
    // the body has none.
    let (mass, com) = if b.mass > LEAST_MASS {
        (b.mass, b.com)
    } else {
        (LEAST_MASS, a * a.dot(&b.com))
    };
    Ok(RigidInertia { mass, com, inertia })
}

/// `quat="…" diaginertia="…"`: the inertia tensor on its principal axes, decomposed
/// here (nalgebra's symmetric eigensolver, exact to rounding) rather than by MuJoCo
/// from `fullinertia` (whose iterative solver left 1e-8 of the FR3's mass matrix).
pub fn principal(inertia: &Matrix3<f64>) -> String {
    let e = inertia.symmetric_eigen();
    let mut axes = e.eigenvectors;
    if axes.determinant() < 0.0 {
        axes.column_mut(2).neg_mut();
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
    let l = e.eigenvalues;
    format!(
        "quat=\"{} {} {} {}\" diaginertia=\"{} {} {}\"",
        num(q.w),
        num(q.i),
        num(q.j),
        num(q.k),
        num(l[0]),
        num(l[1]),
        num(l[2])
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_axes_rebuild_the_tensor() {
        let i = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.005, -0.02, 0.005, 0.1);
        let s = principal(&i);
        let nums = |key: &str| -> Vec<f64> {
            s.split(&format!("{key}=\""))
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .split(' ')
                .map(|x| x.parse().unwrap())
                .collect()
        };
        let (q, d) = (nums("quat"), nums("diaginertia"));
        let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
            .to_rotation_matrix();
        let rebuilt = r.matrix()
            * Matrix3::from_diagonal(&nalgebra::Vector3::new(d[0], d[1], d[2]))
            * r.matrix().transpose();
        assert!((rebuilt - i).norm() < 1e-15, "{rebuilt} against {i}");
    }

    #[test]
    fn a_body_no_rigid_body_could_be_is_made_physical_only_where_that_is_exact() {
        let root = coop_testkit::paths::root();
        let puma =
            arm_dynamics::load_arm(root.join("config/arms/puma560.toml"), None, None).unwrap();
        // The waist (mass 0, I_yy only) becomes a body that acts the same about its axis.
        let waist = physical(&puma.bodies[0], &puma.joints[0], true).unwrap();
        let a = puma.joints[0].axis.into_inner();
        let about = |i: &Matrix3<f64>| a.dot(&(i * a));
        assert_eq!(about(&waist.inertia), about(&puma.bodies[0].inertia));
        assert!(waist.mass > 0.0 && waist.com.cross(&a).norm() == 0.0);
        // The same body further down the chain is refused, naming it.
        let mut bad = puma.clone();
        bad.bodies[1] = puma.bodies[0];
        let err = write_chain(&mut String::new(), &bad, "p_", 0, "", &[], &[]).unwrap_err();
        assert_eq!(err.body, bad.body_names[1]);
        assert!(err.to_string().contains("no rigid body's"), "{err}");
    }

    #[test]
    fn the_tips_apparent_inertia_is_what_a_push_on_it_alone_meets() {
        // The FR3 of two-fr3-carry at its start: a unit force or moment on the tip
        // along each of its axes (gravity balanced, at rest) accelerates it along that
        // axis by 1 / the apparent inertia — the forward dynamics, another path.
        let s = coop_scenario::Scenario::load(
            coop_testkit::paths::root().join("config/scenarios/two-fr3-carry.toml"),
        )
        .unwrap();
        let (m, q) = (&s.arms[0].model, &s.arms[0].q_start);
        let apparent = apparent_inertia(m, q).unwrap();
        let mut d = arm_dynamics::ArmDynamics::new(m.clone());
        d.update_joint_space(q, &vec![0.0; q.len()]).unwrap();
        let r = d.tip_pose().rotation.to_rotation_matrix();
        let g: Vec<f64> = d.gravity_torques().iter().copied().collect();
        for (k, a) in apparent.iter().enumerate() {
            let axis = r.matrix().column(k % 3).into_owned();
            let mut h = nalgebra::Vector6::zeros();
            h.fixed_rows_mut::<3>(3 * (k / 3)).copy_from(&axis);
            let mut qdd = vec![0.0; q.len()];
            d.forward_dynamics(&g, &h, &mut qdd).unwrap();
            let acc = d.jacobian() * nalgebra::DVector::from_vec(qdd);
            let along = acc.fixed_rows::<3>(3 * (k / 3)).dot(&axis);
            assert!(
                (along * a - 1.0).abs() < 1e-9,
                "axis {k}: {along} against 1/{a}"
            );
        }
        // Its flange turns about its own axis with little more than link 7.
        assert!(apparent[5] < 2e-4, "{apparent:?}");
    }
}
