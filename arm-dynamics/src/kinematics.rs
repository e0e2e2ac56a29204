//! Forward kinematics and the geometric Jacobian, world frame.

use nalgebra::Vector3;

use crate::dynamics::ArmDynamics;
use crate::model::JointKind;

impl ArmDynamics {
    /// Body poses, joint axes, centres of mass and inertias in the world frame; then
    /// the tip pose, J and the tip twist J q̇.
    pub(crate) fn forward_kinematics(&mut self) {
        let mut t = self.model.base;
        for (i, joint) in self.model.joints.iter().enumerate() {
            t = t * joint.origin * joint.motion(self.q[i]);
            let r = t.rotation.to_rotation_matrix();
            let body = &self.model.bodies[i];
            self.pose[i] = t;
            self.axis[i] = r * joint.axis.into_inner();
            self.com[i] = t.transform_point(&body.com.into()).coords;
            self.inertia[i] = r.matrix() * body.inertia * r.matrix().transpose();
        }
        self.tip = t * self.model.tip;
        let p_tip = self.tip.translation.vector;
        for i in 0..self.dof() {
            let z = self.axis[i];
            let (lin, ang) = match self.model.joints[i].kind {
                JointKind::Revolute => (z.cross(&(p_tip - self.pose[i].translation.vector)), z),
                JointKind::Prismatic => (z, Vector3::zeros()),
            };
            let mut col = self.jacobian.column_mut(i);
            col.fixed_rows_mut::<3>(0).copy_from(&lin);
            col.fixed_rows_mut::<3>(3).copy_from(&ang);
        }
        self.jacobian.mul_to(&self.qd, &mut self.twist);
    }
}
