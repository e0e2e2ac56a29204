//! Obstacles declared at run time (`docs/protocol.md`, `ObstacleRequest`): added to
//! (or removed from) the clearance monitor's model at once, so the next step watches
//! them; every task validated after is checked against them (they travel in its
//! validation input), and every task validated before — queued, or in validation
//! now — is checked again before it starts (the cell's `world` count moved on). The
//! running task is not re-checked: the monitor slows or stops it as for any other
//! body. Part of `impl CoordinatorCore`: `declare_obstacle`.

use coop_collision::Solid;
use coop_protocol::obstacle::{ObstacleChange, ObstacleReply, ObstacleRequest, ObstacleShape};
use coop_protocol::task::ReplyOutcome;
use coop_protocol::{PROTOCOL_VERSION, Pose};
use nalgebra::Vector3;

use super::CoordinatorCore;
use super::clearance::Object;

/// One obstacle declared at run time.
#[derive(Debug, Clone, PartialEq)]
pub struct DeclaredObstacle {
    /// Its name.
    pub name: String,
    /// Its shape.
    pub shape: ObstacleShape,
    /// Where.
    pub pose: Pose,
}

impl DeclaredObstacle {
    /// Its solid in the collision model.
    pub fn solid(&self) -> Solid {
        solid_of(&self.shape)
    }
}

/// The collision model's solid of `shape`.
pub fn solid_of(shape: &ObstacleShape) -> Solid {
    match *shape {
        ObstacleShape::Box { size } => Solid::Cuboid {
            half: Vector3::from(size) * 0.5,
        },
        ObstacleShape::Cylinder { radius, length } => Solid::Cylinder {
            half_length: 0.5 * length,
            radius,
        },
        ObstacleShape::Sphere { radius } => Solid::Ball { radius },
    }
}

impl CoordinatorCore {
    /// `request` at `now_ns`: accepted (the model changed, the reply says what is
    /// closest to the obstacle now and how many queued tasks will be checked again),
    /// or refused with why (nothing changed).
    pub(super) fn declare_obstacle(&mut self, request: &ObstacleRequest) -> ObstacleReply {
        if let Err(e) = request.validate() {
            return ObstacleReply::refused(format!("malformed: {e}"));
        }
        let Some(monitor) = self.clearance.as_mut() else {
            return ObstacleReply::refused(
                "this cell checks no clearance ([clearance] enabled = false)",
            );
        };
        let name = &request.name;
        let declared = self.obstacles.iter().position(|o| &o.name == name);
        if declared.is_none() && monitor.model().body_named(name).is_some() {
            return ObstacleReply::refused(format!(
                "`{name}` is a body of the scenario; it stays as the scenario declares it"
            ));
        }
        if let Some(k) = declared {
            monitor.model_mut().remove_obstacle(name);
            self.obstacles.remove(k);
        }
        let body = match &request.change {
            ObstacleChange::Remove if declared.is_none() => {
                return ObstacleReply::refused(format!("no obstacle `{name}` was declared"));
            }
            ObstacleChange::Remove => None,
            ObstacleChange::Declare { shape, pose } => {
                let o = DeclaredObstacle {
                    name: name.clone(),
                    shape: *shape,
                    pose: *pose,
                };
                let b = monitor
                    .model_mut()
                    .add_obstacle(name, pose.to_isometry(), o.solid())
                    .expect("checked: the name is free");
                self.obstacles.push(o);
                Some(b)
            }
        };
        monitor.refresh();
        self.world += 1;
        let rechecked = match self.runner.as_mut() {
            Some(r) => r.set_world(self.world),
            None => 0,
        };
        let closest = body.and_then(|b| self.closest_to(b));
        ObstacleReply {
            version: PROTOCOL_VERSION,
            outcome: ReplyOutcome::Accepted,
            reason: None,
            closest,
            rechecked,
            declared: self.obstacles.iter().map(|o| o.name.clone()).collect(),
        }
    }

    /// The body closest to body `b` now (every arm where it last reported, the
    /// object where it is), and how far, m; none before every arm reported.
    fn closest_to(&mut self, b: usize) -> Option<(String, f64)> {
        let q = self.arm_joints()?;
        let object = match &self.runner {
            Some(r) if !r.holds_object() => r.object(),
            _ => None,
        }
        .unwrap_or(*self.controller.state().absolute_pose());
        let monitor = self.clearance.as_mut()?;
        monitor.closest_to(b, |i| &q[i], Object::At(&object))
    }
}
