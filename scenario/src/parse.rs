//! Scenario text → a validated [`Scenario`]: each section checked on its own, every
//! error naming the file, the field and the reason; the arms loaded, tooled and placed
//! at their grasps by inverse kinematics.

use std::path::Path;

use arm_dynamics::{ArmDynamics, RigidInertia, inverse_kinematics, load_arm};
use coordinator::{InternalChange, InternalSchedule, Trajectory, Waypoint};
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3, Vector6};

use crate::{
    ArmSpec, ArmToml, DriverKind, DriverSpec, File, ModelFit, Scenario, ScenarioError,
    ScheduledTask, ServiceToml,
};

/// Errors about one file.
struct Checker<'a> {
    path: &'a Path,
}

impl Checker<'_> {
    fn err(&self, field: Option<&str>, reason: String) -> ScenarioError {
        ScenarioError {
            file: self.path.to_path_buf(),
            field: field.map(str::to_string),
            reason,
        }
    }

    fn positive(&self, field: &str, v: f64) -> Result<(), ScenarioError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.err(Some(field), format!("{v} must be a positive number")))
        }
    }

    /// Durations, periods, the object and the grasps; returns (period, step) in ns.
    fn timing_object_grasp(&self, f: &File) -> Result<(u64, u64), ScenarioError> {
        self.positive("duration", f.duration)?;
        self.positive("control_period", f.control_period)?;
        self.positive("physics_step", f.physics_step)?;
        self.positive("object.mass", f.object.mass)?;
        self.positive("grasp.fingers.grip_force", f.grasp.fingers.grip_force)?;
        self.positive("grasp.fingers.friction", f.grasp.fingers.friction)?;
        self.positive("grasp.fingers.opening", f.grasp.fingers.opening)?;
        if !(f.settle_time >= 0.0 && f.settle_time < f.duration) {
            let reason = format!("{} must lie in [0, duration)", f.settle_time);
            return Err(self.err(Some("settle_time"), reason));
        }
        let control_period_ns = (f.control_period * 1e9).round() as u64;
        let physics_step_ns = (f.physics_step * 1e9).round() as u64;
        if control_period_ns == 0 {
            // Positive but below a nanosecond: the cores count time in ns.
            let reason = format!("{} s is shorter than 1 ns", f.control_period);
            return Err(self.err(Some("control_period"), reason));
        }
        if physics_step_ns == 0 || !control_period_ns.is_multiple_of(physics_step_ns) {
            let reason = format!(
                "{} s must divide control_period {} s",
                f.physics_step, f.control_period
            );
            return Err(self.err(Some("physics_step"), reason));
        }
        for (i, v) in f.object.inertia.iter().enumerate() {
            self.positive(&format!("object.inertia[{i}]"), *v)?;
        }
        for (i, v) in f.grasp.stiffness.iter().enumerate() {
            self.positive(&format!("grasp.stiffness[{i}]"), *v)?;
        }
        for (i, v) in f.grasp.damping.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0) {
                let field = format!("grasp.damping[{i}]");
                return Err(self.err(Some(&field), format!("{v} must be ≥ 0")));
            }
        }
        Ok((control_period_ns, physics_step_ns))
    }

    /// Arm `i`: its model (with tool and armature), placed by IK at its grasp on the
    /// object at `object_pose`, away from singular configurations.
    fn arm(
        &self,
        i: usize,
        a: &ArmToml,
        dir: &Path,
        object_pose: &Isometry3<f64>,
        service: Option<&ServiceToml>,
    ) -> Result<ArmSpec, ScenarioError> {
        let field = |s: &str| format!("arms[{i}].{s}");
        let loaded = load_arm(dir.join(&a.model), a.base_link.as_deref(), a.tip.as_deref())
            .map_err(|e| self.err(Some(&field("model")), e.to_string()))?;
        let tool = a.tool.map(|t| RigidInertia {
            mass: t.mass,
            com: Vector3::from(t.com),
            inertia: Matrix3::from_diagonal(&Vector3::from(t.inertia)),
        });
        if let Some(reason) = tool.as_ref().and_then(|t| t.physical_error()) {
            return Err(self.err(Some(&field("tool")), reason));
        }
        let friction = a.friction.as_ref().map(|f| f.model());
        if let Some(f) = &friction {
            f.check(loaded.dof()).map_err(|e| {
                let name = field(&format!("friction.{}", e.field));
                self.err(Some(&name), e.reason)
            })?;
        }
        if let Some(arm) = &a.armature
            && (arm.len() != loaded.dof() || arm.iter().any(|x| !(x.is_finite() && *x >= 0.0)))
        {
            let reason = format!("needs {} values ≥ 0", loaded.dof());
            return Err(self.err(Some(&field("armature")), reason));
        }
        let fit = ModelFit {
            tip: a.tip.clone(),
            base_link: a.base_link.clone(),
            base: a.base.to_isometry(),
            armature: a.armature.clone(),
        };
        let model = fit
            .apply(loaded, tool.as_ref())
            .map_err(|e| self.err(Some(&field("armature")), e))?;
        if a.q0.len() != model.dof() {
            let reason = format!("{} values for a {}-joint arm", a.q0.len(), model.dof());
            return Err(self.err(Some(&field("q0")), reason));
        }
        let grasp = a.grasp.to_isometry();
        let mut dynamics = ArmDynamics::new(model.clone());
        let q0 = inverse_kinematics(&mut dynamics, &(object_pose * grasp), &a.q0).map_err(|e| {
            let reason = format!("the arm cannot reach its grasp from q0: {e}");
            self.err(Some(&field("grasp")), reason)
        })?;
        dynamics
            .update(&q0, &vec![0.0; q0.len()])
            .map_err(|e| self.err(Some(&field("q0")), e.to_string()))?;
        if let Err(e) = dynamics.task_space() {
            let reason =
                format!("the arm reaches its grasp only at a singular configuration ({e})");
            return Err(self.err(Some(&field("grasp")), reason));
        }
        let start = a.start.as_ref().map(|p| (p.to_isometry(), field("start")));
        let q_start = self.start_of(&mut dynamics, (object_pose * grasp, &q0), start, service)?;
        let driver = self.driver(i, a, model.dof())?;
        Ok(ArmSpec {
            name: a.name.clone().unwrap_or_else(|| format!("arm{i}")),
            model,
            q0,
            q_start,
            grasp,
            tool,
            friction,
            driver,
            fit,
            collision_radius: self.collision_radius(i, a.collision_radius)?,
            model_file: dir.join(&a.model),
            wrist_bias: None,
        })
    }

    /// Arm `i`'s `collision_radius`: positive, 0.05 m unless given.
    fn collision_radius(&self, i: usize, r: Option<f64>) -> Result<f64, ScenarioError> {
        let r = r.unwrap_or(0.05);
        self.positive(&format!("arms[{i}].collision_radius"), r)?;
        Ok(r)
    }

    /// Arm `i`'s driver (`dof` joints): the simulated arm, or an FR3 at its address.
    fn driver(&self, i: usize, a: &ArmToml, dof: usize) -> Result<DriverSpec, ScenarioError> {
        let field = |s: &str| format!("arms[{i}].{s}");
        Ok(match (a.driver, &a.address) {
            (DriverKind::Sim, None) if a.realtime.is_none() && a.robot_wrench.is_none() => {
                DriverSpec::Sim
            }
            (DriverKind::Sim, _) => {
                let reason =
                    "address, realtime and robot_wrench are for driver = \"franka\"".into();
                return Err(self.err(Some(&field("driver")), reason));
            }
            (DriverKind::Franka, None) => {
                let reason = "driver = \"franka\" needs the robot's address".into();
                return Err(self.err(Some(&field("address")), reason));
            }
            (DriverKind::Franka, Some(address)) => {
                if dof != 7 {
                    let reason = format!("an FR3 has 7 joints, the model has {dof}");
                    return Err(self.err(Some(&field("model")), reason));
                }
                DriverSpec::Franka {
                    address: address.clone(),
                    realtime: a.realtime.unwrap_or(true),
                    robot_wrench: a.robot_wrench.unwrap_or(false),
                }
            }
        })
    }

    /// Where a service's arm starts: its tool at `start` when given, else
    /// `start_clearance` back from its grasp at `grasp_pose` (solved from `q0`, its
    /// joints there); a scripted arm starts at its grasp.
    fn start_of(
        &self,
        dynamics: &mut ArmDynamics,
        (grasp_pose, q0): (Isometry3<f64>, &[f64]),
        start: Option<(Isometry3<f64>, String)>,
        service: Option<&ServiceToml>,
    ) -> Result<Vec<f64>, ScenarioError> {
        Ok(match service {
            None => q0.to_vec(),
            Some(_) if let Some((start, field)) = start => inverse_kinematics(dynamics, &start, q0)
                .map_err(|e| {
                    let reason = format!("the arm cannot reach its start from its grasp: {e}");
                    self.err(Some(&field), reason)
                })?,
            Some(s) => {
                let back = nalgebra::Translation3::new(0.0, 0.0, -s.start_clearance);
                let start = grasp_pose * back;
                inverse_kinematics(dynamics, &start, q0).map_err(|e| {
                    let reason = format!(
                        "the arm cannot reach its start, {} m back from its grasp: {e}",
                        s.start_clearance
                    );
                    self.err(Some("service.start_clearance"), reason)
                })?
            }
        })
    }

    /// The task: the absolute motion and the internal wrench schedule of `k` arms.
    fn task(&self, f: &File, k: usize) -> Result<(Trajectory, InternalSchedule), ScenarioError> {
        let Some(task) = &f.task else {
            if f.service.is_none() {
                let reason = "a scenario needs a scripted [task] or a [service]".into();
                return Err(self.err(Some("task"), reason));
            }
            // A service runs its tasks; until the first, the object lies where it is.
            let p = f.object.pose.to_isometry();
            let hold = Trajectory::hold(p.translation.vector, p.rotation);
            let none = InternalSchedule::new(k - 1, Vec::new())
                .map_err(|e| self.err(Some("task"), e.to_string()))?;
            return Ok((hold, none));
        };
        let waypoints = task
            .waypoints
            .iter()
            .map(|w| Waypoint {
                time: w.at,
                position: Vector3::from(w.xyz),
                orientation: UnitQuaternion::from_euler_angles(w.rpy[0], w.rpy[1], w.rpy[2]),
            })
            .collect();
        let trajectory = Trajectory::new(waypoints, task.timing)
            .map_err(|e| self.err(Some("task.waypoints"), e.to_string()))?;
        let changes = task
            .internal
            .iter()
            .map(|c| InternalChange {
                time: c.at,
                ramp: c.ramp,
                pair: c.pair,
                wrench: Vector6::from(c.wrench),
            })
            .collect();
        let internal = InternalSchedule::new(k - 1, changes)
            .map_err(|e| self.err(Some("task.internal"), e.to_string()))?;
        Ok((trajectory, internal))
    }

    /// `[agent]`.
    fn agent(&self, f: &File) -> Result<(), ScenarioError> {
        let a = &f.agent;
        self.positive("agent.max_torque_rate", a.max_torque_rate)?;
        self.positive("agent.command_validity", a.command_validity)?;
        if !(a.carried_wrench_filter.is_finite() && a.carried_wrench_filter >= 0.0) {
            let reason = format!("{} s: must be ≥ 0", a.carried_wrench_filter);
            return Err(self.err(Some("agent.carried_wrench_filter"), reason));
        }
        if !(a.max_command_validity.is_finite() && a.max_command_validity >= a.command_validity) {
            let reason = format!(
                "{} s: must be at least agent.command_validity ({} s)",
                a.max_command_validity, a.command_validity
            );
            return Err(self.err(Some("agent.max_command_validity"), reason));
        }
        if let Some(w) = a.command_wait
            && !(w.is_finite() && w >= 0.0 && w < f.control_period)
        {
            let reason = format!("{w} s: must be ≥ 0 and shorter than the control period");
            return Err(self.err(Some("agent.command_wait"), reason));
        }
        if !(a.hold_time >= 0.0 && a.null_space_damping >= 0.0) {
            let reason = "hold_time and null_space_damping must be ≥ 0".into();
            return Err(self.err(Some("agent"), reason));
        }
        Ok(())
    }

    /// `[network]`, `[trip]`, `[sensors]`, `[plant]`.
    fn network_trip_sensors_plant(&self, f: &File) -> Result<(), ScenarioError> {
        f.network
            .check()
            .map_err(|(field, reason)| self.err(Some(&field), reason))?;
        for (name, v) in [
            ("trip.internal_force_error", f.trip.internal_force_error),
            ("trip.position_error", f.trip.position_error),
            ("trip.after", f.trip.after),
            ("trip.saturation_after", f.trip.saturation_after),
        ] {
            self.positive(name, v)?;
        }
        let s = &f.sensors;
        if s.force_noise
            .iter()
            .chain(&s.force_drift)
            .chain([
                &s.force_lowpass_hz,
                &s.encoder_noise,
                &s.velocity_noise,
                &s.encoder_resolution,
            ])
            .any(|v| !(v.is_finite() && *v >= 0.0))
        {
            let reason =
                "noise and drift levels, the resolution and the low-pass cut-off must be ≥ 0"
                    .into();
            return Err(self.err(Some("sensors"), reason));
        }
        let p = &f.plant;
        for (name, e) in [
            ("plant.link_mass_error", p.link_mass_error),
            ("plant.tool_mass_error", p.tool_mass_error),
            ("plant.payload_mass_error", p.payload_mass_error),
            ("plant.payload_inertia_error", p.payload_inertia_error),
        ] {
            if !(e.is_finite() && e > -1.0) {
                let reason = format!("{e}: a relative error must be finite and > −1");
                return Err(self.err(Some(name), reason));
            }
        }
        for (name, v) in [
            ("plant.com_error", p.com_error),
            ("plant.joint_friction", p.joint_friction),
            ("plant.actuator_lag", p.actuator_lag),
            ("plant.torque_ripple", p.torque_ripple),
            ("plant.ripple_periods", p.ripple_periods),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(self.err(Some(name), format!("{v} must be ≥ 0")));
            }
        }
        let capture = (f.grasp.capture.position, f.grasp.capture.angle);
        if let Some((field, reason)) =
            crate::imperfections::check(&p.arms, &p.object, f.arms.len(), capture)
        {
            return Err(self.err(Some(&field), reason));
        }
        if p.torque_ripple >= 1.0 {
            let reason = format!("{} must be below 1", p.torque_ripple);
            return Err(self.err(Some("plant.torque_ripple"), reason));
        }
        for (j, rf) in p.robot_faults.iter().enumerate() {
            let field = |name: &str| format!("plant.robot_faults[{j}].{name}");
            if rf.arm as usize >= f.arms.len() {
                let reason = format!("arm {}: the scenario has {} arms", rf.arm, f.arms.len());
                return Err(self.err(Some(&field("arm")), reason));
            }
            if !(rf.at.is_finite() && rf.at >= 0.0) {
                let reason = format!("{}: a time must be finite and ≥ 0", rf.at);
                return Err(self.err(Some(&field("at")), reason));
            }
            if !crate::real_arm::ROBOT_FAULT_KINDS.contains(&rf.kind.as_str()) {
                let reason = format!(
                    "{:?}: not a kind of robot fault (one of {})",
                    rf.kind,
                    crate::real_arm::ROBOT_FAULT_KINDS.join(", ")
                );
                return Err(self.err(Some(&field("kind")), reason));
            }
        }
        Ok(())
    }
}

/// How far from a support's top a service's object may start, m (the world settles
/// it onto the support).
const START_REST: f64 = 0.005;

impl Checker<'_> {
    /// `[object] size`, `[grasp] capture` and `[[supports]]`.
    fn supports(&self, f: &File) -> Result<(), ScenarioError> {
        if let Some(size) = f.object.size {
            for (i, v) in size.iter().enumerate() {
                self.positive(&format!("object.size[{i}]"), *v)?;
            }
            if f.object.shape == crate::ObjectShape::Cylinder && size[0] != size[1] {
                let reason = format!(
                    "a cylinder is as wide along x as along y, not {} and {}",
                    size[0], size[1]
                );
                return Err(self.err(Some("object.size"), reason));
            }
        }
        self.positive("grasp.capture.position", f.grasp.capture.position)?;
        self.positive("grasp.capture.angle", f.grasp.capture.angle)?;
        if !f.supports.is_empty() && f.object.size.is_none() {
            let reason = "supports need the object's size (`[object] size`)".into();
            return Err(self.err(Some("object.size"), reason));
        }
        for (i, s) in f.supports.iter().enumerate() {
            let field = |name: &str| format!("supports[{i}].{name}");
            if !s.top.is_finite() {
                return Err(self.err(Some(&field("top")), format!("{} is not finite", s.top)));
            }
            for (name, [lo, hi]) in [("x", s.x), ("y", s.y)] {
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    let reason = format!("[{lo}, {hi}] must be finite, low < high");
                    return Err(self.err(Some(&field(name)), reason));
                }
            }
            self.positive(&field("stiffness"), s.stiffness)?;
            self.positive(&field("friction"), s.friction)?;
            if !(s.damping.is_finite() && s.damping >= 0.0) {
                let reason = format!("{} must be ≥ 0", s.damping);
                return Err(self.err(Some(&field("damping")), reason));
            }
        }
        // A service starts with open grippers: its object must lie on a support, or it
        // falls the moment the run starts.
        if let (Some(_), Some(size)) = (&f.service, f.object.size) {
            let tops: Vec<_> = f.supports.iter().map(|t| (t.top, t.x, t.y)).collect();
            let name = |i: usize| match &f.supports[i].name {
                Some(n) => format!("`{n}` (supports[{i}])"),
                None => format!("supports[{i}]"),
            };
            let pose = f.object.pose.to_isometry();
            coordinator::task::support::rests_on(&pose, &Vector3::from(size), &tops, START_REST)
                .map_err(|e| {
                    let reason = format!(
                        "the object rests on no support (a service starts with open grippers): {}",
                        e.describe(&name, &tops)
                    );
                    self.err(Some("object.pose"), reason)
                })?;
        }
        Ok(())
    }
}

impl Checker<'_> {
    /// `[clearance]` and the obstacles' names: the limits (none when disabled).
    fn clearance(&self, f: &File) -> Result<Option<coop_collision::Limits>, ScenarioError> {
        let mut names: Vec<&str> = f
            .supports
            .iter()
            .filter_map(|s| s.name.as_deref())
            .collect();
        names.push("object");
        for (i, o) in f.obstacles.iter().enumerate() {
            if names.contains(&o.name.as_str()) {
                let reason = format!("`{}` names another body of the cell", o.name);
                return Err(self.err(Some(&format!("obstacles[{i}].name")), reason));
            }
            names.push(&o.name);
        }
        for (i, s) in f.supports.iter().enumerate() {
            if let Some(t) = s.thickness {
                self.positive(&format!("supports[{i}].thickness"), t)?;
            }
        }
        let limits = f
            .clearance
            .limits()
            .map_err(|(field, reason)| self.err(Some(&field), reason))?;
        Ok(f.clearance.enabled.then_some(limits))
    }
}

impl Checker<'_> {
    /// `[service]` and `[[tasks]]`: numbers, squeeze sizes, the requests themselves.
    fn service(&self, f: &File, k: usize) -> Result<Vec<ScheduledTask>, ScenarioError> {
        let Some(s) = &f.service else {
            if !f.tasks.is_empty() {
                let reason = "tasks need a [service]".into();
                return Err(self.err(Some("tasks"), reason));
            }
            return Ok(Vec::new());
        };
        for (field, v) in s.numbers() {
            self.positive(field, v)?;
        }
        if s.squeeze.len() != k - 1 || s.squeeze.iter().flatten().any(|v| !v.is_finite()) {
            let reason = format!("needs {} finite wrenches (one per pair)", k - 1);
            return Err(self.err(Some("service.squeeze"), reason));
        }
        let mut tasks = Vec::new();
        for (i, t) in f.tasks.iter().enumerate() {
            let request = t.request();
            if !(t.at.is_finite() && t.at >= 0.0) {
                let reason = format!("{} s: must be ≥ 0", t.at);
                return Err(self.err(Some(&format!("tasks[{i}].at")), reason));
            }
            request
                .validate(k - 1)
                .map_err(|e| self.err(Some(&format!("tasks[{i}]")), e.to_string()))?;
            tasks.push(ScheduledTask { at: t.at, request });
        }
        tasks.sort_by(|a, b| a.at.total_cmp(&b.at));
        Ok(tasks)
    }
}

impl Scenario {
    /// Parses scenario text; relative model paths are resolved against `path`'s folder.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let scenario = Self::parse_unchecked_start(text, path)?;
        scenario.check_start_clearance()?;
        Ok(scenario)
    }

    /// [`Self::parse`] without the start's clearance check, for tools that show why a
    /// cell fails it (`coop cell clearance`).
    pub fn parse_unchecked_start(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let c = Checker { path };
        let f: File = toml::from_str(text)
            .map_err(|e| c.err(None, e.to_string().trim().replace('\n', " ")))?;
        let (control_period_ns, physics_step_ns) = c.timing_object_grasp(&f)?;
        let k = f.arms.len();
        if k < 2 {
            let reason = format!("a cooperative task needs at least 2 arms, found {k}");
            return Err(c.err(Some("arms"), reason));
        }
        f.controller
            .right_inverse(k)
            .map_err(|e| c.err(Some(&format!("controller.{}", e.field)), e.reason))?;
        let object_pose = f.object.pose.to_isometry();
        let dir = path.parent().unwrap_or(Path::new("."));
        let arms = (f.arms.iter().enumerate())
            .map(|(i, a)| c.arm(i, a, dir, &object_pose, f.service.as_ref()))
            .collect::<Result<Vec<_>, _>>()?;
        let (trajectory, internal) = c.task(&f, k)?;
        c.agent(&f)?;
        c.network_trip_sensors_plant(&f)?;
        for (i, a) in arms.iter().enumerate() {
            if let Some(fr) = &f.plant.friction {
                fr.model().check(a.model.dof()).map_err(|e| {
                    let reason = format!("{} (arm {i}, {} joints)", e.reason, a.model.dof());
                    c.err(Some(&format!("plant.friction.{}", e.field)), reason)
                })?;
            }
        }
        f.schedule
            .check()
            .map_err(|e| c.err(Some(&e.field), e.reason))?;
        f.agent
            .estimation
            .check(&arms)
            .map_err(|(field, reason)| c.err(Some(&field), reason))?;
        c.supports(&f)?;
        let tasks = c.service(&f, k)?;
        let clearance_limits = c.clearance(&f)?;
        let scenario = Self {
            name: f.name,
            file: path.to_path_buf(),
            source: text.to_string(),
            duration: f.duration,
            seed: f.seed,
            settle_time: f.settle_time,
            control_period_ns,
            physics_step_ns,
            gravity: Vector3::from(f.gravity),
            object_mass: f.object.mass,
            object_inertia: Vector3::from(f.object.inertia),
            calibration: None,
            object_pose,
            grasp_stiffness: f.grasp.stiffness,
            grasp_damping: f.grasp.damping,
            capture: f.grasp.capture,
            fingers: f.grasp.fingers,
            object_size: f.object.size.map(Vector3::from),
            object_shape: f.object.shape,
            supports: f.supports,
            obstacles: f.obstacles,
            clearance: f.clearance,
            clearance_limits,
            service: f.service,
            tasks,
            arms,
            controller: f.controller,
            deflection_correction: f.estimation.deflection_correction,
            agent: f.agent,
            trajectory,
            internal,
            sensors: f.sensors,
            plant: f.plant,
            network: f.network,
            trip: f.trip,
            schedule: f.schedule,
        };
        // The collision model's names and shapes are checked here, once.
        scenario.collision_model()?;
        Ok(scenario)
    }
}
