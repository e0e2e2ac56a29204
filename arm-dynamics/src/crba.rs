//! Composite-rigid-body algorithm for M(q), and g(q) from the same composites.
//!
//! All spatial quantities are expressed with world axes about the arm's base origin
//! (Plücker coordinates, angular part first), so composites are plain sums and no
//! frame changes are needed: M_ij = S_iᵀ I^c_j S_j for i ≤ j, where I^c_j is the
//! inertia of bodies j…n and S_j the joint's motion axis.

use nalgebra::Vector6;

use crate::dynamics::ArmDynamics;
use crate::model::JointKind;
pub use crate::spatial::SpatialInertia;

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
