//! Recursive Newton–Euler inverse dynamics, in world-frame coordinates.
//!
//! Forward pass: angular velocity and acceleration of each body and the linear
//! acceleration of its origin; gravity enters as an upward acceleration of the base.
//! Backward pass: Newton–Euler at each centre of mass, forces and moments summed
//! tipward-to-base, projected on the joint axes.

use nalgebra::{Vector3, Vector6};

use crate::dynamics::ArmDynamics;
use crate::error::{StateError, check_vector};
use crate::model::JointKind;

impl ArmDynamics {
    /// τ = RNEA(q, q̇, q̈) = M q̈ + c + g at the state of the last update, with the
    /// configured gravity. `out` receives n torques.
    pub fn inverse_dynamics(&mut self, qdd: &[f64], out: &mut [f64]) -> Result<(), StateError> {
        let n = self.dof();
        check_vector("qdd", qdd, n)?;
        if out.len() != n {
            return Err(StateError::WrongSize {
                what: "tau",
                expected: n,
                got: out.len(),
            });
        }
        let g = self.gravity;
        self.rnea_pass(Some(qdd), g, true, out);
        Ok(())
    }

    /// c(q, q̇) and J̇q̇ from one pass with q̈ = 0 and no gravity.
    pub(crate) fn velocity_products(&mut self) {
        let n = self.dof();
        let mut c = std::mem::replace(&mut self.coriolis, nalgebra::DVector::zeros(0));
        self.jdot_qdot = self.rnea_pass(None, Vector3::zeros(), true, c.as_mut_slice());
        debug_assert_eq!(c.len(), n);
        self.coriolis = c;
    }

    /// One RNEA pass; returns the tip's classical acceleration [p̈; ω̇] of the forward
    /// pass (J̇q̇ + J q̈ minus gravity). With `qd_on` false the joint velocities count
    /// as zero.
    pub(crate) fn rnea_pass(
        &mut self,
        qdd: Option<&[f64]>,
        gravity: Vector3<f64>,
        qd_on: bool,
        out: &mut [f64],
    ) -> Vector6<f64> {
        let n = self.dof();
        let s = &mut self.scratch;
        let mut w = Vector3::zeros();
        let mut wd = Vector3::zeros();
        let mut a = -gravity;
        let mut o_prev = self.model.base.translation.vector;
        for i in 0..n {
            let z = self.axis[i];
            let qd = if qd_on { self.qd[i] } else { 0.0 };
            let qdd_i = qdd.map_or(0.0, |v| v[i]);
            let o = self.pose[i].translation.vector;
            let r = o - o_prev;
            // Acceleration of this body's origin, seen as a point of the previous body.
            a += wd.cross(&r) + w.cross(&w.cross(&r));
            match self.model.joints[i].kind {
                JointKind::Revolute => {
                    wd += z * qdd_i + w.cross(&(z * qd));
                    w += z * qd;
                }
                JointKind::Prismatic => {
                    a += w.cross(&(z * qd)) * 2.0 + z * qdd_i;
                }
            }
            s.omega[i] = w;
            s.omega_dot[i] = wd;
            s.acc[i] = a;
            o_prev = o;
        }
        let r_tip = self.tip.translation.vector - o_prev;
        let mut tip_acc = Vector6::zeros();
        if n > 0 {
            let lin = a + wd.cross(&r_tip) + w.cross(&w.cross(&r_tip));
            tip_acc.fixed_rows_mut::<3>(0).copy_from(&lin);
            tip_acc.fixed_rows_mut::<3>(3).copy_from(&wd);
        }
        // Backward pass: f, n are the force and moment (about the body origin) that
        // body i−1 exerts on body i.
        let mut f_next = Vector3::zeros();
        let mut m_next = Vector3::zeros();
        let mut o_next = Vector3::zeros();
        for i in (0..n).rev() {
            let body = &self.model.bodies[i];
            let o = self.pose[i].translation.vector;
            let rc = self.com[i] - o;
            let (w, wd) = (s.omega[i], s.omega_dot[i]);
            let ac = s.acc[i] + wd.cross(&rc) + w.cross(&w.cross(&rc));
            let f_c = ac * body.mass;
            let inertia = &self.inertia[i];
            let m_c = inertia * wd + w.cross(&(inertia * w));
            let f = f_c + f_next;
            let mut m = m_c + rc.cross(&f_c) + m_next;
            if i + 1 < n {
                m += (o_next - o).cross(&f_next);
            }
            let joint = &self.model.joints[i];
            let qdd_i = qdd.map_or(0.0, |v| v[i]);
            out[i] = match joint.kind {
                JointKind::Revolute => self.axis[i].dot(&m),
                JointKind::Prismatic => self.axis[i].dot(&f),
            } + joint.armature * qdd_i;
            f_next = f;
            m_next = m;
            o_next = o;
        }
        tip_acc
    }
}
