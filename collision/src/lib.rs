//! The cell's collision model and its clearance queries (`docs/safety.md`).
//!
//! # Layout
//! - [`solid`]: the primitives (balls, capsules, boxes) and the signed distance of
//!   two placed in the world (closed forms, parry's GJK/EPA for the rest).
//! - `closed` (private): the distances proven exact in closed form — cylinders
//!   side to side, a solid facing a flat face — that spare GJK most calls.
//! - [`body`]: a rigid set of solids with a bounding ball, and what it is.
//! - [`arm`]: an arm's solids from its model's collision geometry (or capsules
//!   between its joints), its body frames, and how far a motion moves them.
//! - [`mesh`]: a collision mesh (STL) as its vertices' convex hull.
//! - [`acm`]: the allowed-collision matrix — the pair classes, the default rules,
//!   the contacts a task makes on purpose.
//! - [`cell`]: the model of a whole cell ([`CellModel`], built by [`CellBuilder`])
//!   and its per-cycle query, [`CellModel::clearance`].
//! - [`limits`]: the margins per class, the monitor's slow and stop distances.
//! - [`sweep`]: the continuous check of a motion between two configurations.
//! - [`plan`]: a path around what is in the way (RRT-Connect and shortcutting),
//!   every edge swept.
//!
//! Everything is plain computation: the coordinator's core runs the query every
//! cycle, task validation runs the sweep, the simulated world measures its truth.

pub mod acm;
pub mod arm;
pub mod body;
pub mod cell;
mod closed;
mod convert;
pub mod limits;
pub mod mesh;
pub mod plan;
pub mod solid;
pub mod sweep;

pub use acm::{Contacts, PairClass, Rule};
pub use body::{Body, BodyKind, Part};
pub use cell::{CellBuilder, CellModel, Clearance, Closest, NameTaken, Pair, Poses, UnknownBody};
pub use limits::Limits;
pub use solid::{Placed, Solid, signed_distance};
