//! coop's 3D scene: a cell drawn as Foxglove messages, for the live view (`coop-view`)
//! and the records (`run.mcap`). Plain functions from a scenario, a status and a truth
//! to messages; no I/O.
//!
//! # Map
//! - [`geometry`]: what the cell looks like, from its scenario (arm shapes from the
//!   URDF's visuals, or primitives; the object's box; the tables).
//! - [`frames`]: the frame tree (`/tf`, `foxglove.FrameTransforms`): world → each
//!   arm's base → links → tool; the object estimated, referenced, true; the grasps.
//! - [`entities`]: the scene (`/scene`, `foxglove.SceneUpdate`): shapes, forces as
//!   arrows, paths as lines, the cell's state as text.
//! - [`view_frame`]: one picture from a status and a truth ([`Scene::frame`]), with
//!   the joint states and the report's errors.
//! - [`topics`]: the topics, their schemas, a frame encoded for them.
//! - [`record`]: the same topics in a record, at a stated rate.
//! - [`trails`], [`convert`]: paths kept bounded; nalgebra to Foxglove.
//!
//! `docs/recording.md` describes what each topic holds.

pub mod convert;
pub mod entities;
pub mod frames;
pub mod geometry;
pub mod record;
pub mod topics;
pub mod trails;
pub mod view_frame;

pub use geometry::CellGeometry;
pub use view_frame::{Scene, ViewErrors, ViewFrame};
