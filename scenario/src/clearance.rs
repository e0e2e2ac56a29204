//! `[[obstacles]]` and `[clearance]`: what else occupies the cell, the distances it
//! keeps, the scenario's changes to the allowed-collision matrix — and the cell's
//! collision model built from them, the arms, the supports and the object
//! (`docs/safety.md`).

use arm_dynamics::dh::PoseToml;
use coop_collision::{CellModel, Contacts, Limits, PairClass, Rule, Solid};
use nalgebra::{Isometry3, Translation3, Vector3};
use serde::Deserialize;

use crate::{Scenario, ScenarioError};

/// `[[obstacles]]`: a fixed body of the cell — a box, a cylinder (along its z) or a
/// sphere at a pose.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleToml {
    /// Its name in messages (unique in the cell).
    pub name: String,
    /// `box` (with `size`), `cylinder` (`radius`, `length`) or `sphere` (`radius`).
    pub shape: ObstacleShape,
    /// A box's edges, m.
    #[serde(default)]
    pub size: Option<[f64; 3]>,
    /// A cylinder's or a sphere's radius, m.
    #[serde(default)]
    pub radius: Option<f64>,
    /// A cylinder's length, m.
    #[serde(default)]
    pub length: Option<f64>,
    /// Its centre's pose in the world.
    #[serde(default)]
    pub pose: PoseToml,
}

/// An obstacle's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleShape {
    /// A box.
    Box,
    /// A cylinder along the pose's z axis.
    Cylinder,
    /// A sphere.
    Sphere,
}

impl ObstacleToml {
    /// Its solid, or the field that is missing or wrong and why.
    pub fn solid(&self) -> Result<Solid, (&'static str, String)> {
        let positive = |name: &'static str, v: Option<f64>| match v {
            Some(v) if v.is_finite() && v > 0.0 => Ok(v),
            Some(v) => Err((name, format!("{v} must be a positive number"))),
            None => Err((name, format!("a {:?} needs its {name}", self.shape))),
        };
        let unused = |name: &'static str, present: bool| {
            if present {
                Err((name, format!("a {:?} has no {name}", self.shape)))
            } else {
                Ok(())
            }
        };
        use coop_protocol::obstacle::ObstacleShape as Shape;
        let shape = match self.shape {
            ObstacleShape::Box => {
                unused("radius", self.radius.is_some())?;
                unused("length", self.length.is_some())?;
                let Some(size) = self.size else {
                    return Err(("size", "a box needs its size".into()));
                };
                for v in size {
                    positive("size", Some(v))?;
                }
                Shape::Box { size }
            }
            ObstacleShape::Cylinder => {
                unused("size", self.size.is_some())?;
                Shape::Cylinder {
                    length: positive("length", self.length)?,
                    radius: positive("radius", self.radius)?,
                }
            }
            ObstacleShape::Sphere => {
                unused("size", self.size.is_some())?;
                unused("length", self.length.is_some())?;
                Shape::Sphere {
                    radius: positive("radius", self.radius)?,
                }
            }
        };
        // The same solid as an obstacle declared at run time.
        Ok(coordinator::core::obstacles::solid_of(&shape))
    }
}

/// `[clearance]`: the distances the cell keeps and the scenario's rules.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClearanceToml {
    /// Check clearance at all (tasks and every cycle). Default true.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// The margin every validated motion keeps, m (default 0.02), …
    #[serde(default = "default_margin")]
    pub margin: f64,
    /// … or per class (`self`, `arms`, `environment`, `object`).
    #[serde(default)]
    pub margins: ClassMargins,
    /// The monitor slows the cell below this, m (default 0.05), …
    #[serde(default = "default_slow")]
    pub slow_distance: f64,
    /// … and below this for one arm's own bodies (default 0.02).
    #[serde(default = "default_self_slow")]
    pub self_slow_distance: f64,
    /// The monitor stops the cell below this, m (default 0.01).
    #[serde(default = "default_stop")]
    pub stop_distance: f64,
    /// How fast a pair may close in at its slow-down distance, m/s (default 0.25;
    /// falling linearly to 0 at the stop distance).
    #[serde(default = "default_closing")]
    pub closing_speed: f64,
    /// Pairs never checked, by body name (`["arm 0 wrist_3_link", "arm 1 wrist_3_link"]`).
    #[serde(default)]
    pub allow: Vec<[String; 2]>,
    /// Pairs always checked, though a default rule would skip them.
    #[serde(default)]
    pub check: Vec<[String; 2]>,
    /// The planner's budget for a move around what is in the way: samples drawn
    /// before the task is refused `no_path` (default 2000).
    #[serde(default = "default_plan_iterations")]
    pub plan_iterations: usize,
}

fn default_plan_iterations() -> usize {
    coop_collision::plan::PlanConfig::default().iterations
}

/// `[clearance.margins]`.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassMargins {
    /// Two bodies of one arm.
    #[serde(rename = "self")]
    pub self_arm: Option<f64>,
    /// Two arms.
    pub arms: Option<f64>,
    /// An arm and a support or obstacle.
    pub environment: Option<f64>,
    /// The object and anything.
    pub object: Option<f64>,
}

fn yes() -> bool {
    true
}
fn default_margin() -> f64 {
    0.02
}
fn default_slow() -> f64 {
    0.05
}
fn default_closing() -> f64 {
    0.25
}
fn default_self_slow() -> f64 {
    0.02
}
fn default_stop() -> f64 {
    0.01
}

impl Default for ClearanceToml {
    fn default() -> Self {
        Self {
            enabled: true,
            margin: default_margin(),
            margins: ClassMargins::default(),
            slow_distance: default_slow(),
            self_slow_distance: default_self_slow(),
            stop_distance: default_stop(),
            closing_speed: default_closing(),
            allow: Vec::new(),
            check: Vec::new(),
            plan_iterations: default_plan_iterations(),
        }
    }
}

impl ClearanceToml {
    /// The limits, or the field that is wrong and why.
    pub fn limits(&self) -> Result<Limits, (String, String)> {
        let m = &self.margins;
        let mut margins = [self.margin; 4];
        for (class, v) in [
            (PairClass::SelfArm, m.self_arm),
            (PairClass::Arms, m.arms),
            (PairClass::Environment, m.environment),
            (PairClass::Object, m.object),
        ] {
            if let Some(v) = v {
                margins[class.index()] = v;
            }
        }
        let bad = |field: String, v: f64| (field, format!("{v} must be a number ≥ 0"));
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return Err(bad("clearance.margin".into(), self.margin));
        }
        for class in PairClass::ALL {
            let v = margins[class.index()];
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(format!("clearance.margins.{}", class.name()), v));
            }
            if v < self.stop_distance {
                let reason = format!(
                    "{v} m is below stop_distance ({} m): a validated motion would stop the cell",
                    self.stop_distance
                );
                return Err((format!("clearance.margins.{}", class.name()), reason));
            }
        }
        if !(self.stop_distance.is_finite() && self.stop_distance >= 0.0) {
            return Err(bad("clearance.stop_distance".into(), self.stop_distance));
        }
        for (name, v) in [
            ("slow_distance", self.slow_distance),
            ("self_slow_distance", self.self_slow_distance),
        ] {
            if !(v.is_finite() && v > self.stop_distance) {
                let reason = format!("{v} must be above stop_distance ({})", self.stop_distance);
                return Err((format!("clearance.{name}"), reason));
            }
        }
        if self.plan_iterations == 0 {
            let reason = "must be at least 1".to_string();
            return Err(("clearance.plan_iterations".into(), reason));
        }
        if !(self.closing_speed.is_finite() && self.closing_speed > 0.0) {
            let reason = format!("{} must be a positive number", self.closing_speed);
            return Err(("clearance.closing_speed".into(), reason));
        }
        let s = self.slow_distance;
        Ok(Limits {
            closing_speed: self.closing_speed,
            margins,
            slow_distance: [self.self_slow_distance, s, s, s],
            stop_distance: self.stop_distance,
            ..Limits::default()
        })
    }
}

/// How far below its top a support's box reaches when it names no `thickness`: to
/// the floor (z = 0), and never thinner than this, m.
const MIN_SUPPORT_THICKNESS: f64 = 0.02;

impl Scenario {
    /// The cell's collision model: every arm (its collision primitives, or capsules of
    /// its `collision_radius` between its joints), every support (a box from its top
    /// down to the floor, or its `thickness`), every obstacle, the object (a box of
    /// its size, when it has one), with the default rules and the scenario's.
    pub fn collision_model(&self) -> Result<CellModel, ScenarioError> {
        let err = |field: &str, reason: String| ScenarioError {
            file: self.file.clone(),
            field: Some(field.to_string()),
            reason,
        };
        let mut b = CellModel::builder();
        for a in &self.arms {
            b = b.arm(&a.model, a.collision_radius);
        }
        for (i, s) in self.supports.iter().enumerate() {
            let name = s.name.clone().unwrap_or_else(|| format!("support {i}"));
            let depth = s.thickness.unwrap_or(s.top).max(MIN_SUPPORT_THICKNESS);
            let half = Vector3::new(
                0.5 * (s.x[1] - s.x[0]),
                0.5 * (s.y[1] - s.y[0]),
                0.5 * depth,
            );
            let centre = Translation3::new(
                0.5 * (s.x[0] + s.x[1]),
                0.5 * (s.y[0] + s.y[1]),
                s.top - 0.5 * depth,
            );
            b = b.support(name, Isometry3::from(centre), half);
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            let solid = o
                .solid()
                .map_err(|(field, reason)| err(&format!("obstacles[{i}].{field}"), reason))?;
            b = b.obstacle(o.name.clone(), o.pose.to_isometry(), solid);
        }
        if let Some(size) = self.object_size {
            b = b.object(match self.object_shape {
                crate::ObjectShape::Box => Solid::Cuboid { half: size * 0.5 },
                crate::ObjectShape::Cylinder => Solid::Cylinder {
                    half_length: 0.5 * size.z,
                    radius: 0.5 * size.x,
                },
            });
        }
        for (field, list, rule) in [
            ("clearance.allow", &self.clearance.allow, Rule::Allowed),
            ("clearance.check", &self.clearance.check, Rule::Checked),
        ] {
            for (k, [x, y]) in list.iter().enumerate() {
                b = b
                    .rule(x, y, rule)
                    .map_err(|e| err(&format!("{field}[{k}]"), e.to_string()))?;
            }
        }
        Ok(b.build())
    }

    /// The clearance monitor's configuration (none: checks disabled). The model was
    /// built once when the scenario loaded, so it cannot fail here.
    pub fn clearance_config(&self) -> Option<coordinator::ClearanceConfig> {
        let limits = self.clearance_limits?;
        let model = self
            .collision_model()
            .expect("the collision model was built when the scenario loaded");
        Some(coordinator::ClearanceConfig { model, limits })
    }

    /// The contacts the cell starts with: a service's object rests on its support,
    /// its grippers open; a scripted scenario's object is grasped and lifted.
    pub fn start_contacts(&self) -> Contacts {
        Contacts {
            gripping: self.service.is_none(),
            resting: self.service.is_some(),
        }
    }
}

impl Scenario {
    /// The cell at its start (every arm at its start joints, the object at its pose,
    /// the start's contacts) keeps at least the stop distance on every checked pair:
    /// a cell that would stop, or that collides, before it moved is refused, naming
    /// the pair.
    pub(crate) fn check_start_clearance(&self) -> Result<(), ScenarioError> {
        let Some(limits) = self.clearance_limits else {
            return Ok(());
        };
        let model = self.collision_model()?;
        let mut poses = model.poses();
        model.place(
            &mut poses,
            |i| &self.arms[i].q_start,
            Some(&self.object_pose),
        );
        let c = model.clearance(&mut poses, self.start_contacts());
        let Some(min) = c
            .min()
            .filter(|m| m.distance.is_nan() || m.distance < limits.stop_distance)
        else {
            return Ok(());
        };
        let bodies = model.bodies();
        let (a, b) = (&bodies[min.a], &bodies[min.b]);
        let field = match a.kind.arm().or(b.kind.arm()) {
            Some(i) => format!("arms[{i}]"),
            None => "object.pose".into(),
        };
        let what = if min.distance < 0.0 {
            format!("pass {:.1} mm into each other", -min.distance * 1e3)
        } else {
            format!(
                "are {:.1} mm apart, below clearance.stop_distance ({:.1} mm)",
                min.distance * 1e3,
                limits.stop_distance * 1e3
            )
        };
        Err(ScenarioError {
            file: self.file.clone(),
            field: Some(field),
            reason: format!(
                "at the start `{}` and `{}` {what} (`coop cell clearance {}` lists every pair)",
                a.name,
                b.name,
                self.file.display()
            ),
        })
    }
}
