//! The physical world: K arms (joint-space rigid-body dynamics of the *plant* model),
//! one free rigid object, and one 6-D spring–damper grasp per arm, stepped with
//! semi-implicit (symplectic) Euler at a fixed physics step.
//!
//! Grasp i connects end-effector frame e_i to the object's grasp frame g_i = o · ᵒT_gᵢ
//! while its gripper holds the object ([`World::set_gripper`]: closed within the capture
//! tolerance of g_i). An object with a size rests on the scenario's supports
//! ([`crate::contact`]).
//! With K, C diagonal in grasp-frame axes (world form R_g K R_gᵀ):
//!   f = K_t (p_g − p_e) + C_t (v_g − v_e),   m = K_r log(R_g R_eᵀ) + C_r (ω_g − ω_e),
//! the wrench on the end-effector about its origin; the object receives −f and
//! −m − (p_e − p_o) × f about its centre of mass, so the spring is massless and
//! conserves momentum.

use arm_dynamics::{ArmDynamics, RigidInertia};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};

pub use crate::body::Body;
use crate::contact::{Contact, Support};
use crate::plant::{Actuation, plant_model, plant_tool};
use crate::scenario::Scenario;

/// One simulated arm (its true dynamics and joint state).
#[derive(Debug, Clone)]
pub struct PlantArm {
    dynamics: ArmDynamics,
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Torque command held since the last control cycle: what the robot is sent (less
    /// g(q) when it compensates gravity itself, `gravity_by_robot`).
    pub tau_command: Vec<f64>,
    /// Net joint torque of the last step: the command saturated at the arm's limits,
    /// lagged, with ripple, minus friction.
    pub tau_applied: Vec<f64>,
    /// Brakes on: the joints are held still (an arm that receives no torque for a
    /// while brakes, as real arms do).
    pub braked: bool,
    /// From command to joint torque: saturation, lag, ripple, friction.
    pub actuation: Actuation,
    /// The tool beyond the wrist sensor, as the plant has it (tip frame).
    pub tool: Option<RigidInertia>,
    /// The robot adds its own gravity compensation g(q) to the torque it is sent, at
    /// every physics step (`[plant] gravity_by_robot`, as an FR3 does).
    pub gravity_by_robot: bool,
    /// The torque sent plus the robot's g(q) (no allocation per step).
    tau_robot: Vec<f64>,
    qdd: Vec<f64>,
}

/// The world's state and parameters.
#[derive(Debug, Clone)]
pub struct World {
    /// The arms.
    pub arms: Vec<PlantArm>,
    /// The carried object.
    pub object: Body,
    grasp_offsets: Vec<Isometry3<f64>>,
    /// The scenario's grasp frames ᵒT_gᵢ, where a gripper must close to capture.
    nominal_grasps: Vec<Isometry3<f64>>,
    /// Per arm, where its fingers hold relative to its tool frame (identity but in
    /// an uncalibrated cell, `[[plant.arms]] grasp`).
    grasp_errors: Vec<Isometry3<f64>>,
    stiffness: Vector6<f64>,
    damping: Vector6<f64>,
    /// Gravity, world frame, m/s².
    pub gravity: Vector3<f64>,
    dt: f64,
    /// Spring wrench on each end-effector (world frame, about its origin), last step.
    pub grasp_wrench: Vec<Vector6<f64>>,
    /// Per arm, whether its gripper holds the object (closed within the capture
    /// tolerance of its grasp frame): only then does its grasp spring act.
    pub engaged: Vec<bool>,
    /// Per arm, whether its gripper is closed (on the object or on nothing).
    gripper_closed: Vec<bool>,
    /// How far from its grasp frame a gripper may close and still capture the
    /// object: position, m, and angle, rad.
    capture: (f64, f64),
    /// The supports (tables) the object may rest on, when it has a size.
    contact: Option<Contact>,
    time_ns: u64,
    step_ns: u64,
}

fn world_diag(r: &UnitQuaternion<f64>, d: &Vector3<f64>) -> Matrix3<f64> {
    let m = r.to_rotation_matrix();
    m.matrix() * Matrix3::from_diagonal(d) * m.matrix().transpose()
}

impl World {
    /// The world of `scenario` at t = 0: arms at their (unloaded) grasp frames, the
    /// object at rest where its weight and the grasp springs balance; with
    /// `[service]`, the arms away from it, grippers open, the object on its support.
    pub fn new(scenario: &Scenario) -> Self {
        let plant = &scenario.plant;
        let arms = scenario
            .arms
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let seed = scenario.seed.wrapping_add(i as u64);
                let model = plant_model(&a.model, plant, a.tool.as_ref(), i, seed);
                let n = model.dof();
                let effort = model.effort_limits();
                let mut dynamics = ArmDynamics::new(model);
                dynamics.set_gravity(scenario.gravity);
                dynamics
                    .update_joint_space(&a.q_start, &vec![0.0; n])
                    .expect("scenario q0 is valid");
                PlantArm {
                    dynamics,
                    q: a.q_start.clone(),
                    qd: vec![0.0; n],
                    tau_command: vec![0.0; n],
                    tau_applied: vec![0.0; n],
                    braked: false,
                    actuation: Actuation::new(effort, plant),
                    tool: a
                        .tool
                        .as_ref()
                        .map(|t| plant_tool(t, plant, &plant.arm_errors(i))),
                    gravity_by_robot: plant.gravity_by_robot,
                    tau_robot: vec![0.0; n],
                    qdd: vec![0.0; n],
                }
            })
            .collect();
        let k = scenario.arms.len();
        let grasp_errors: Vec<Isometry3<f64>> =
            (0..k).map(|i| plant.arm_errors(i).grasp_error()).collect();
        let mut world = Self {
            arms,
            object: Body {
                mass: scenario.object_mass * (1.0 + plant.payload_mass_error),
                inertia: scenario.object_inertia_matrix() * (1.0 + plant.payload_inertia_error),
                pose: scenario.object_pose * plant.object.pose_error(),
                velocity: Vector3::zeros(),
                angular_velocity: Vector3::zeros(),
            },
            // A scripted scenario starts holding: where its fingers really hold.
            grasp_offsets: (scenario.arms.iter().zip(&grasp_errors))
                .map(|(a, e)| a.grasp * e)
                .collect(),
            nominal_grasps: scenario.arms.iter().map(|a| a.grasp).collect(),
            grasp_errors,
            stiffness: Vector6::from(scenario.grasp_stiffness),
            damping: Vector6::from(scenario.grasp_damping),
            gravity: scenario.gravity,
            dt: scenario.physics_step_ns as f64 * 1e-9,
            grasp_wrench: vec![Vector6::zeros(); k],
            // A scripted scenario starts grasped; a service with open grippers.
            engaged: vec![scenario.service.is_none(); k],
            gripper_closed: vec![scenario.service.is_none(); k],
            capture: (scenario.capture.position, scenario.capture.angle),
            contact: scenario.object_size.map(|size| {
                let supports = scenario
                    .supports
                    .iter()
                    .map(|s| Support {
                        top: s.top,
                        x: (s.x[0], s.x[1]),
                        y: (s.y[0], s.y[1]),
                        stiffness: s.stiffness,
                        damping: s.damping,
                        friction: s.friction,
                    })
                    .collect();
                Contact::new(size, supports)
            }),
            time_ns: 0,
            step_ns: scenario.physics_step_ns,
        };
        world.settle_object();
        world
    }

    /// Opens (`closed` false) or closes arm `i`'s gripper. Closing an open gripper
    /// captures the
    /// object only when the end-effector is within the capture tolerance of its grasp
    /// frame (a gripper closed elsewhere holds nothing, no wrench, until it is opened
    /// and closed again), and holds it where it closed (the offset from the nominal grasp frame stays, as with real
    /// fingers); opening lets go.
    /// Returns whether the gripper now holds the object.
    pub fn set_gripper(&mut self, i: usize, closed: bool) -> bool {
        let was_closed = std::mem::replace(&mut self.gripper_closed[i], closed);
        if !closed {
            self.engaged[i] = false;
        } else if !was_closed {
            let g = self.object.pose * self.nominal_grasps[i];
            let e = self.arms[i].dynamics.tip_pose();
            let dp = (g.translation.vector - e.translation.vector).norm();
            let da = (g.rotation * e.rotation.inverse()).angle();
            self.engaged[i] = dp <= self.capture.0 && da <= self.capture.1;
            if self.engaged[i] {
                // The fingers take the object where they close: the grasp's rest
                // pose is the end-effector's pose relative to the object now (and
                // the fingers' own offset from the tool frame, `[[plant.arms]] grasp`).
                self.grasp_offsets[i] = self.object.pose.inverse() * e * self.grasp_errors[i];
            }
        }
        self.compute_grasp_wrenches();
        self.engaged[i]
    }

    /// Whether arm `i`'s gripper is closed (on the object or on nothing).
    pub fn gripper_closed(&self, i: usize) -> bool {
        self.gripper_closed[i]
    }

    /// How far arm `i`'s tool is from its grasp frame on the object, m (the
    /// scenario's grasp frame, where its gripper must close to capture).
    pub fn grasp_gap(&self, i: usize) -> f64 {
        let g = self.object.pose * self.nominal_grasps[i];
        let e = self.arms[i].dynamics.tip_pose();
        (g.translation.vector - e.translation.vector).norm()
    }

    /// The total force the supports carry, N (0 without supports).
    pub fn support_force(&self) -> f64 {
        self.contact.as_ref().map_or(0.0, Contact::normal_force)
    }

    /// Net wrench on the object (gravity, grasp springs, supports) at its current
    /// pose, with the arms where they are: [force; moment about the centre of mass].
    /// Refreshes the grasp wrenches; with `advance`, the supports' friction anchors
    /// follow (a physics step).
    fn object_net_wrench(&mut self, advance: bool) -> Vector6<f64> {
        self.compute_grasp_wrenches();
        let mut force = self.gravity * self.object.mass;
        let mut moment = Vector3::zeros();
        if let Some(c) = self.contact.as_mut() {
            let w = c.wrench(&self.object, advance);
            force += w.fixed_rows::<3>(0);
            moment += w.fixed_rows::<3>(3);
        }
        let p_o = self.object.pose.translation.vector;
        for (arm, h) in self.arms.iter().zip(&self.grasp_wrench) {
            let f = h.fixed_rows::<3>(0).into_owned();
            let p_e = arm.dynamics.tip_pose().translation.vector;
            force -= f;
            moment -= h.fixed_rows::<3>(3) + (p_e - p_o).cross(&f);
        }
        Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }

    /// Moves the object (arms fixed) to where gravity and the grasp springs balance, so
    /// a run starts in static equilibrium instead of with the object dropping into its
    /// grasps. Newton's method on the 6-D pose with a finite-difference Jacobian.
    pub fn settle_object(&mut self) {
        let perturb = |pose: &Isometry3<f64>, dx: &Vector6<f64>| {
            Isometry3::from_parts(
                Translation3::from(pose.translation.vector + dx.fixed_rows::<3>(0)),
                UnitQuaternion::from_scaled_axis(dx.fixed_rows::<3>(3).into_owned())
                    * pose.rotation,
            )
        };
        for _ in 0..20 {
            let base = self.object.pose;
            let f0 = self.object_net_wrench(false);
            if f0.norm() < 1e-9 {
                break;
            }
            let h = 1e-7;
            let mut jac = nalgebra::Matrix6::zeros();
            for c in 0..6 {
                self.object.pose = perturb(&base, &Vector6::ith(c, h));
                jac.set_column(c, &((self.object_net_wrench(false) - f0) / h));
            }
            let Some(step) = jac.lu().solve(&f0) else {
                break;
            };
            self.object.pose = perturb(&base, &(-step));
        }
        self.compute_grasp_wrenches();
    }

    /// Simulated time, ns.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// The physics step, ns.
    pub fn step_ns(&self) -> u64 {
        self.step_ns
    }

    /// The plant model workspace of arm `i` (state of the last step).
    pub fn arm_dynamics(&self, i: usize) -> &ArmDynamics {
        &self.arms[i].dynamics
    }

    /// Holds `tau` on arm `i` until the next call.
    pub fn set_torque(&mut self, i: usize, tau: &[f64]) {
        self.arms[i].tau_command.copy_from_slice(tau);
    }

    /// World pose of grasp frame i on the object.
    pub fn grasp_frame(&self, i: usize) -> Isometry3<f64> {
        self.object.pose * self.grasp_offsets[i]
    }

    /// Spring–damper wrenches of all grasps at the current state (see module doc).
    fn compute_grasp_wrenches(&mut self) {
        let o = &self.object;
        let p_o = o.pose.translation.vector;
        for i in 0..self.arms.len() {
            if !self.engaged[i] {
                self.grasp_wrench[i] = Vector6::zeros();
                continue;
            }
            let g = o.pose * self.grasp_offsets[i];
            let e = self.arms[i].dynamics.tip_pose();
            let ve = self.arms[i].dynamics.tip_twist();
            let p_g = g.translation.vector;
            let v_g = o.velocity + o.angular_velocity.cross(&(p_g - p_o));
            let e_p = p_g - e.translation.vector;
            let e_r = (g.rotation * e.rotation.inverse()).scaled_axis();
            let kt = world_diag(&g.rotation, &self.stiffness.fixed_rows::<3>(0).into_owned());
            let kr = world_diag(&g.rotation, &self.stiffness.fixed_rows::<3>(3).into_owned());
            let ct = world_diag(&g.rotation, &self.damping.fixed_rows::<3>(0).into_owned());
            let cr = world_diag(&g.rotation, &self.damping.fixed_rows::<3>(3).into_owned());
            let f = kt * e_p + ct * (v_g - ve.fixed_rows::<3>(0));
            let m = kr * e_r + cr * (o.angular_velocity - ve.fixed_rows::<3>(3));
            self.grasp_wrench[i] = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        }
    }

    /// One physics step with the held torques.
    pub fn step(&mut self) {
        let net = self.object_net_wrench(true);
        let (force, moment) = (
            net.fixed_rows::<3>(0).into_owned(),
            net.fixed_rows::<3>(3).into_owned(),
        );
        let dt = self.dt;
        for (arm, h) in self.arms.iter_mut().zip(&self.grasp_wrench) {
            let tau = if arm.gravity_by_robot {
                let g = arm.dynamics.gravity_torques();
                for (k, t) in arm.tau_robot.iter_mut().enumerate() {
                    *t = arm.tau_command[k] + g[k];
                }
                &arm.tau_robot
            } else {
                &arm.tau_command
            };
            arm.actuation
                .applied(tau, &arm.q, &arm.qd, dt, &mut arm.tau_applied);
            if arm.braked {
                arm.qd.iter_mut().for_each(|v| *v = 0.0);
            } else {
                arm.dynamics
                    .forward_dynamics(&arm.tau_applied, h, &mut arm.qdd)
                    .expect("finite plant state");
                for k in 0..arm.q.len() {
                    arm.qd[k] += dt * arm.qdd[k];
                    arm.q[k] += dt * arm.qd[k];
                }
            }
            arm.dynamics
                .update_joint_space(&arm.q, &arm.qd)
                .expect("finite plant state");
        }
        let o = &mut self.object;
        let i_world = world_diag(&o.pose.rotation, &o.inertia.diagonal());
        let w = o.angular_velocity;
        let alpha =
            i_world.try_inverse().expect("positive inertia") * (moment - w.cross(&(i_world * w)));
        o.velocity += dt * force / o.mass;
        o.angular_velocity += dt * alpha;
        o.pose = Isometry3::from_parts(
            Translation3::from(o.pose.translation.vector + dt * o.velocity),
            UnitQuaternion::from_scaled_axis(o.angular_velocity * dt) * o.pose.rotation,
        );
        self.time_ns += self.step_ns;
    }

    /// The true spring wrench on end-effector i expressed in the end-effector frame
    /// (what an ideal wrist sensor reads).
    pub fn tip_frame_wrench(&self, i: usize) -> Vector6<f64> {
        let r = self.arms[i].dynamics.tip_pose().rotation.inverse();
        let h = &self.grasp_wrench[i];
        let f = r * h.fixed_rows::<3>(0).into_owned();
        let m = r * h.fixed_rows::<3>(3).into_owned();
        Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
    }

    /// Refreshes the grasp wrenches for the current state (after construction or
    /// external edits), so sensors read the present, not the last step.
    pub fn refresh(&mut self) {
        self.compute_grasp_wrenches();
    }
}
