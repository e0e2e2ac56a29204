//! Composite-rigid-body algorithm for M(q), and g(q) from the same composites.
//!
//! All spatial quantities are expressed with world axes about the arm's base origin
//! (Plücker coordinates, angular part first), so composites are plain sums and no
//! frame changes are needed: M_ij = S_iᵀ I^c_j S_j for i ≤ j, where I^c_j is the
//! inertia of bodies j…n and S_j the joint's motion axis.

use nalgebra::{Matrix3, Vector3, Vector6};

use crate::dynamics::ArmDynamics;
use crate::model::JointKind;

/// Spatial inertia about a fixed reference point: mass m, first moment h = m c and
/// rotational inertia I_O about the point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialInertia {
    /// Mass, kg.
    pub mass: f64,
    /// First moment of mass m·c about the reference point, kg·m.
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the reference point, kg·m².
    pub rotational: Matrix3<f64>,
}

impl SpatialInertia {
    /// Nothing.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            rotational: Matrix3::zeros(),
        }
    }

    /// A body of mass `m`, centre of mass at `c` from the reference point, and
    /// inertia `i_c` about its centre of mass.
    pub fn from_body(m: f64, c: &Vector3<f64>, i_c: &Matrix3<f64>) -> Self {
        Self {
            mass: m,
            first_moment: c * m,
            rotational: i_c + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m,
        }
    }

    /// Momentum [angular about the point; linear] of the body moving with the spatial
    /// velocity `s` = [ω; v] (v: velocity of the body point at the reference point).
    pub fn apply(&self, s: &Vector6<f64>) -> Vector6<f64> {
        let w = s.fixed_rows::<3>(0).into_owned();
        let v = s.fixed_rows::<3>(3).into_owned();
        let h = self.first_moment;
        let ang = self.rotational * w + h.cross(&v);
        let lin = v * self.mass - h.cross(&w);
        Vector6::new(ang.x, ang.y, ang.z, lin.x, lin.y, lin.z)
    }

    fn add(&self, o: &Self) -> Self {
        Self {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }
}

impl ArmDynamics {
    /// M(q) by CRBA and g(q) = Sᵀ I^c a_g with a_g the gravity-trick base
    /// acceleration [0; −g]; both about the base origin.
    pub(crate) fn composite_rigid_body(&mut self) {
        let n = self.dof();
        let p0 = self.model.base.translation.vector;
        let s = &mut self.scratch;
        s.composite[n] = SpatialInertia::zero();
        for i in (0..n).rev() {
            let body = &self.model.bodies[i];
            let own = SpatialInertia::from_body(body.mass, &(self.com[i] - p0), &self.inertia[i]);
            s.composite[i] = s.composite[i + 1].add(&own);
            let z = self.axis[i];
            s.motion[i] = match self.model.joints[i].kind {
                JointKind::Revolute => {
                    let v = (self.pose[i].translation.vector - p0).cross(&z);
                    Vector6::new(z.x, z.y, z.z, v.x, v.y, v.z)
                }
                JointKind::Prismatic => Vector6::new(0.0, 0.0, 0.0, z.x, z.y, z.z),
            };
        }
        let a_g = Vector6::new(
            0.0,
            0.0,
            0.0,
            -self.gravity.x,
            -self.gravity.y,
            -self.gravity.z,
        );
        for j in 0..n {
            let f = s.composite[j].apply(&s.motion[j]);
            for i in 0..=j {
                let mij = s.motion[i].dot(&f);
                self.mass[(i, j)] = mij;
                self.mass[(j, i)] = mij;
            }
            self.mass[(j, j)] += self.model.joints[j].armature;
            self.gravity_torque[j] = s.motion[j].dot(&s.composite[j].apply(&a_g));
        }
    }
}
