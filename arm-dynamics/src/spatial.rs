//! Spatial inertia about a fixed reference point (Plücker coordinates, angular part
//! first): what the composite-rigid-body algorithm (`crba.rs`) sums and the model
//! workspace (`dynamics.rs`) keeps per body.

use nalgebra::{Matrix3, Vector3, Vector6};

/// Spatial inertia about a fixed reference point: mass m, first moment h = m c and
/// rotational inertia I_O about the point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialInertia {
    /// Mass, kg.
    pub mass: f64,
    /// First moment of mass m·c about the reference point, kg·m.
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the reference point, kg·m².
    pub rotational: Matrix3<f64>,
}

impl SpatialInertia {
    /// Nothing.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            rotational: Matrix3::zeros(),
        }
    }

    /// A body of mass `m`, centre of mass at `c` from the reference point, and
    /// inertia `i_c` about its centre of mass.
    pub fn from_body(m: f64, c: &Vector3<f64>, i_c: &Matrix3<f64>) -> Self {
        Self {
            mass: m,
            first_moment: c * m,
            rotational: i_c + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m,
        }
    }

    /// Momentum [angular about the point; linear] of the body moving with the spatial
    /// velocity `s` = [ω; v] (v: velocity of the body point at the reference point).
    pub fn apply(&self, s: &Vector6<f64>) -> Vector6<f64> {
        let w = s.fixed_rows::<3>(0).into_owned();
        let v = s.fixed_rows::<3>(3).into_owned();
        let h = self.first_moment;
        let ang = self.rotational * w + h.cross(&v);
        let lin = v * self.mass - h.cross(&w);
        Vector6::new(ang.x, ang.y, ang.z, lin.x, lin.y, lin.z)
    }

    /// The two bodies as one.
    pub(crate) fn add(&self, o: &Self) -> Self {
        Self {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }
}
