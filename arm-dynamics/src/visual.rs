//! What an arm looks like: primitive shapes attached to its bodies, for viewers
//! (`coop-scene`). Dynamics never read them.

use nalgebra::Isometry3;

/// A primitive shape, centred on its frame's origin; a cylinder's axis is its z axis
/// (URDF's conventions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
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
    /// A sphere.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
}

/// One shape fixed to a body of the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Visual {
    /// The moving body it rides on (`None`: the base, which does not move).
    pub body: Option<usize>,
    /// Its frame in that body's frame (or the base frame).
    pub origin: Isometry3<f64>,
    /// Its shape.
    pub shape: Shape,
    /// Its colour (red, green, blue, alpha in 0–1), when the file names one.
    pub rgba: Option<[f64; 4]>,
}
