//! Obstacles declared at run time (`<prefix>/<cell>/obstacles`, a query): something
//! placed in the cell after it started — a box on the table, a fixture — told to the
//! coordinator, which adds it to its collision model (the monitor sees it from the
//! next cycle, every task validated or started after is checked against it) and
//! answers with what the cell now knows of it (`docs/protocol.md`).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{MessageError, PROTOCOL_VERSION, Pose};

/// The longest obstacle name, bytes.
pub const MAX_NAME: usize = 64;

/// User → coordinator: declare or remove one obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ObstacleRequest {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// Its name: unique among the cell's bodies.
    pub name: String,
    /// What to do.
    pub change: ObstacleChange,
}

/// Declare an obstacle (or move one declared before), or remove one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ObstacleChange {
    /// It is there: its shape at its pose (world frame; a box's centre, a cylinder's
    /// centre with its axis along the pose's z).
    Declare {
        /// Its shape.
        shape: ObstacleShape,
        /// Where.
        pose: Pose,
    },
    /// It is gone (only an obstacle declared at run time can be removed).
    Remove,
}

/// A run-time obstacle's shape, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ObstacleShape {
    /// A box of these edges.
    Box {
        /// Edges along the pose's x, y, z.
        size: [f64; 3],
    },
    /// A cylinder along the pose's z.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length.
        length: f64,
    },
    /// A ball.
    Sphere {
        /// Radius.
        radius: f64,
    },
}

impl ObstacleRequest {
    /// Declare `name` of `shape` at `pose`.
    pub fn declare(name: impl Into<String>, shape: ObstacleShape, pose: Pose) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            name: name.into(),
            change: ObstacleChange::Declare { shape, pose },
        }
    }

    /// Remove `name`.
    pub fn remove(name: impl Into<String>) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            name: name.into(),
            change: ObstacleChange::Remove,
        }
    }

    /// Its version, name and numbers: the version this build speaks, a name of 1 to
    /// [`MAX_NAME`] bytes, every size positive and finite, a unit-quaternion pose.
    pub fn validate(&self) -> Result<(), MessageError> {
        if self.version != PROTOCOL_VERSION {
            return Err(MessageError::Version { got: self.version });
        }
        if self.name.trim().is_empty() {
            return Err(MessageError::Invalid {
                field: "name".into(),
                reason: "an obstacle needs a name".into(),
            });
        }
        if self.name.len() > MAX_NAME {
            return Err(MessageError::TooLong {
                field: "name",
                got: self.name.len(),
                max: MAX_NAME,
            });
        }
        let ObstacleChange::Declare { shape, pose } = &self.change else {
            return Ok(());
        };
        pose.validate()?;
        let sizes: Vec<(&'static str, f64)> = match *shape {
            ObstacleShape::Box { size } => {
                vec![("size", size[0]), ("size", size[1]), ("size", size[2])]
            }
            ObstacleShape::Cylinder { radius, length } => {
                vec![("radius", radius), ("length", length)]
            }
            ObstacleShape::Sphere { radius } => vec![("radius", radius)],
        };
        for (field, v) in sizes {
            if !v.is_finite() {
                return Err(MessageError::NotFinite { field });
            }
            if v <= 0.0 {
                return Err(MessageError::Invalid {
                    field: field.into(),
                    reason: format!("{v} m is not a positive size"),
                });
            }
        }
        Ok(())
    }
}

/// Coordinator → user: the answer to an [`ObstacleRequest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ObstacleReply {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// `accepted` or `refused`.
    pub outcome: crate::task::ReplyOutcome,
    /// Why it was refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Accepted: the body closest to it now and how far, m (none: nothing checked
    /// against it, or no arm's state yet).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closest: Option<(String, f64)>,
    /// Accepted: how many queued tasks will be checked again before they run.
    #[serde(default)]
    pub rechecked: u32,
    /// Accepted: the obstacles declared at run time now, by name.
    #[serde(default)]
    pub declared: Vec<String>,
}

impl ObstacleReply {
    /// Refused, with why.
    pub fn refused(reason: impl Into<String>) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            outcome: crate::task::ReplyOutcome::Refused,
            reason: Some(reason.into()),
            closest: None,
            rechecked: 0,
            declared: Vec::new(),
        }
    }
}
