//! Inertial parameters of one rigid body, and how bodies are lumped together.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// Mass, centre of mass and rotational inertia of a rigid body, expressed in the
/// body's own frame. `inertia` is taken about the centre of mass, axes of the body
/// frame (as URDF and DH tables give it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidInertia {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, body axes, kg·m².
    pub inertia: Matrix3<f64>,
}

impl RigidInertia {
    /// A body with no mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The same body described in a frame `pose` in which the body frame sits at
    /// `pose` (so a point `x` of the body frame is `pose * x` in the new frame).
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        Self {
            mass: self.mass,
            com: pose.transform_point(&self.com.into()).coords,
            inertia: r.matrix() * self.inertia * r.matrix().transpose(),
        }
    }

    /// Two bodies rigidly joined into one (parallel-axis theorem), both in the same frame.
    pub fn combined(&self, other: &Self) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self {
                inertia: self.inertia + other.inertia,
                ..Self::zero()
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Self| {
            let d = b.com - com;
            b.inertia + b.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
        };
        Self {
            mass,
            com,
            inertia: shift(self) + shift(other),
        }
    }

    /// What is left of this lumped body when `part` (in the same frame) is taken
    /// out of it: the inverse of [`Self::combined`], so a tool lumped into a link
    /// can be swapped for another. `None` when the part outweighs the body.
    pub fn removed(&self, part: &Self) -> Option<Self> {
        let mass = self.mass - part.mass;
        if mass <= 0.0 {
            return None;
        }
        let com = (self.com * self.mass - part.com * part.mass) / mass;
        // I_total = I_rest + m_rest S(c_rest − c) + I_part + m_part S(c_part − c),
        // S(d) = |d|² 1 − d dᵀ, every tensor about its own centre, c the total's.
        let s = |d: Vector3<f64>| Matrix3::identity() * d.norm_squared() - d * d.transpose();
        let inertia = self.inertia
            - part.inertia
            - s(part.com - self.com) * part.mass
            - s(com - self.com) * mass;
        Some(Self { mass, com, inertia })
    }

    /// Checks the parameters describe a physical body: finite, non-negative mass,
    /// symmetric positive semi-definite inertia. (The triangle inequality is not
    /// required: DH tables often lump a rotor's inertia about one axis, as Corke's
    /// PUMA 560 link 1 does.)
    pub fn physical_error(&self) -> Option<String> {
        let values = [self.mass, self.com.x, self.com.y, self.com.z];
        if values
            .iter()
            .chain(self.inertia.iter())
            .any(|v| !v.is_finite())
        {
            return Some("mass, centre of mass and inertia must be finite".into());
        }
        if self.mass < 0.0 {
            return Some(format!("mass {} is negative", self.mass));
        }
        if (self.inertia - self.inertia.transpose()).abs().max() > 1e-12 {
            return Some("inertia tensor is not symmetric".into());
        }
        let eig = self.inertia.symmetric_eigenvalues();
        let scale = eig.amax().max(1e-300);
        if eig.iter().any(|&e| e < -1e-9 * scale) {
            return Some(format!(
                "inertia tensor is not positive semi-definite (eigenvalues {:.3e}, {:.3e}, {:.3e})",
                eig[0], eig[1], eig[2]
            ));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn combining_two_point_masses_gives_the_dumbbell_inertia() {
        let p = |x: f64| RigidInertia {
            mass: 1.0,
            com: Vector3::new(x, 0.0, 0.0),
            inertia: Matrix3::zeros(),
        };
        let c = p(1.0).combined(&p(-1.0));
        assert_eq!(c.mass, 2.0);
        assert!(c.com.norm() < 1e-15);
        // I_yy = I_zz = Σ m x² = 2, I_xx = 0.
        assert!((c.inertia - Matrix3::from_diagonal(&Vector3::new(0.0, 2.0, 2.0))).norm() < 1e-12);
    }

    #[test]
    fn removing_a_part_undoes_combining_it() {
        let link = RigidInertia {
            mass: 2.0,
            com: Vector3::new(0.1, -0.05, 0.2),
            inertia: Matrix3::new(0.03, 0.001, 0.0, 0.001, 0.02, 0.002, 0.0, 0.002, 0.01),
        };
        let tool = RigidInertia {
            mass: 0.8,
            com: Vector3::new(0.0, 0.02, 0.35),
            inertia: Matrix3::from_diagonal(&Vector3::new(0.004, 0.003, 0.002)),
        };
        let back = link.combined(&tool).removed(&tool).unwrap();
        assert!((back.mass - link.mass).abs() < 1e-12);
        assert!((back.com - link.com).norm() < 1e-12);
        assert!(
            (back.inertia - link.inertia).norm() < 1e-12,
            "{}",
            back.inertia
        );
        assert!(
            tool.removed(&link).is_none(),
            "a part heavier than the body"
        );
    }

    #[test]
    fn transforming_rotates_the_tensor_and_moves_the_com() {
        let b = RigidInertia {
            mass: 2.0,
            com: Vector3::new(1.0, 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0)),
        };
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let t = b.transformed(&pose);
        assert!((t.com - Vector3::new(0.0, 1.0, 1.0)).norm() < 1e-12);
        assert!((t.inertia - Matrix3::from_diagonal(&Vector3::new(2.0, 1.0, 3.0))).norm() < 1e-12);
    }

    #[test]
    fn unphysical_inertias_are_named() {
        let mut b = RigidInertia::zero();
        b.mass = -1.0;
        assert!(b.physical_error().unwrap().contains("negative"));
        let b = RigidInertia {
            mass: 1.0,
            com: Vector3::zeros(),
            inertia: Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -5.0)),
        };
        assert!(
            b.physical_error()
                .unwrap()
                .contains("positive semi-definite")
        );
    }
}
