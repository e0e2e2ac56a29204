//! What an arm occupies: the collision geometry its file gives, attached to its
//! bodies, for the cell's collision model (`coop-collision`). Dynamics never read it.

use nalgebra::Isometry3;

/// A collision primitive, centred on its frame's origin; a cylinder's and a capsule's
/// axis is its z axis (URDF's conventions; a capsule's `length` is its cylinder's).
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A box of edges `size` along x, y, z, m.
    Box {
        /// Edges, m.
        size: [f64; 3],
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Length along z, m.
        length: f64,
    },
    /// A capsule along z: a cylinder of `length` with hemispheres on both ends.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Length of its cylinder along z, m.
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A mesh file, as the URDF names it (not loaded here: `coop-collision` takes
    /// its vertices' convex hull).
    Mesh {
        /// The file name, as written (`package://…` included).
        filename: String,
        /// Its scale along x, y, z.
        scale: [f64; 3],
        /// The file found: relative to the URDF's folder, or `package://name/rest` as
        /// `name/rest` in the URDF's folder or any folder above it (None: not found).
        path: Option<std::path::PathBuf>,
    },
}

/// One collision shape fixed to a body of the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionShape {
    /// The moving body it rides on (`None`: the base, which does not move).
    pub body: Option<usize>,
    /// The link it came from (the URDF link's name).
    pub link: String,
    /// Its frame in that body's frame (or the base frame).
    pub origin: Isometry3<f64>,
    /// Its geometry.
    pub geometry: Geometry,
}
