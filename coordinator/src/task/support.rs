//! Whether a box rests on the cell's supports at a pose: the check behind refusing a
//! place pose that puts the object on nothing, and a scenario whose object lies on
//! nothing.
//!
//! The simulated world carries the box at its eight corners (`sim/src/contact.rs`):
//! a box with a bottom corner beyond every support tips about the others and falls.
//! So a pose rests when the box's four lowest corners are level with each other and
//! each lies over a support, at that support's top (within `depth`). A real table
//! would also carry an overhang whose centre of mass stays over it; the check asks
//! more than that, never less.

use nalgebra::{Isometry3, Vector3};

/// A support's top as the service knows it: height (world z, m) and its extent along
/// world x and y, m.
pub type SupportTop = (f64, [f64; 2], [f64; 2]);

/// Why a box does not rest on the supports.
#[derive(Debug, Clone, PartialEq)]
pub enum NotResting {
    /// The cell knows no support.
    NoSupports,
    /// Its bottom is not level: its four lowest corners span `span` m in height.
    Tilted {
        /// Height span of the four lowest corners, m.
        span: f64,
    },
    /// Bottom corner `corner` (world) lies over no support at its top.
    Corner {
        /// The corner, world frame, m.
        corner: Vector3<f64>,
        /// The support under it and how far the corner is above its top (m; negative:
        /// below), if one lies under it.
        under: Option<(usize, f64)>,
    },
}

impl NotResting {
    /// In words, naming supports by `name(index)`.
    pub fn describe(&self, name: &dyn Fn(usize) -> String, supports: &[SupportTop]) -> String {
        match self {
            NotResting::NoSupports => "the cell has no support to rest the object on".into(),
            NotResting::Tilted { span } => format!(
                "its bottom is not level: its lowest corners span {:.1} mm in height",
                span * 1e3
            ),
            NotResting::Corner {
                corner: c,
                under: Some((s, gap)),
            } => format!(
                "its corner at ({:.3}, {:.3}, {:.3}) is {:.1} mm {} the top of {} (z = {:.3})",
                c.x,
                c.y,
                c.z,
                gap.abs() * 1e3,
                if *gap > 0.0 { "above" } else { "below" },
                name(*s),
                supports[*s].0
            ),
            NotResting::Corner {
                corner: c,
                under: None,
            } => {
                let list: Vec<String> = supports
                    .iter()
                    .enumerate()
                    .map(|(i, (_, x, y))| {
                        format!(
                            "{} x [{:.3}, {:.3}] y [{:.3}, {:.3}]",
                            name(i),
                            x[0],
                            x[1],
                            y[0],
                            y[1]
                        )
                    })
                    .collect();
                format!(
                    "its corner at ({:.3}, {:.3}) lies beyond every support ({})",
                    c.x,
                    c.y,
                    list.join("; ")
                )
            }
        }
    }
}

/// The four lowest corners (world) of a box of edges `size` (object x, y, z, centred
/// on the object frame) at `pose`.
pub fn bottom_corners(pose: &Isometry3<f64>, size: &Vector3<f64>) -> [Vector3<f64>; 4] {
    let h = size / 2.0;
    let mut all: Vec<Vector3<f64>> = (0..8)
        .map(|k| {
            let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
            pose * nalgebra::Point3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z)
        })
        .map(|p| p.coords)
        .collect();
    all.sort_by(|a, b| a.z.total_cmp(&b.z));
    [all[0], all[1], all[2], all[3]]
}

/// Whether the box at `pose` rests on `supports`: level within `depth` and every
/// bottom corner over a support, within `depth` of its top.
pub fn rests_on(
    pose: &Isometry3<f64>,
    size: &Vector3<f64>,
    supports: &[SupportTop],
    depth: f64,
) -> Result<(), NotResting> {
    if supports.is_empty() {
        return Err(NotResting::NoSupports);
    }
    let corners = bottom_corners(pose, size);
    let span = corners[3].z - corners[0].z;
    if span > depth {
        return Err(NotResting::Tilted { span });
    }
    for c in corners {
        let gaps: Vec<(usize, f64)> = supports
            .iter()
            .enumerate()
            .filter(|(_, (_, x, y))| (x[0]..=x[1]).contains(&c.x) && (y[0]..=y[1]).contains(&c.y))
            .map(|(i, s)| (i, c.z - s.0))
            .collect();
        if gaps.iter().any(|(_, g)| g.abs() <= depth) {
            continue;
        }
        let under = gaps
            .into_iter()
            .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
        return Err(NotResting::Corner { corner: c, under });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    const TABLE: SupportTop = (0.25, [0.2, 0.7], [-0.25, 0.25]);

    fn at(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        )
    }

    #[test]
    fn a_box_on_the_table_rests_and_one_overhanging_or_above_does_not() {
        let size = Vector3::new(0.4, 0.4, 0.15);
        assert_eq!(
            rests_on(&at(0.45, 0.0, 0.325, 0.0), &size, &[TABLE], 0.01),
            Ok(())
        );
        // Turned 0.2 rad at x = 0.5, a corner reaches x = 0.736, beyond the table.
        let e = rests_on(&at(0.5, 0.0, 0.325, 0.2), &size, &[TABLE], 0.01).unwrap_err();
        let NotResting::Corner { corner, under } = &e else {
            panic!("{e:?}")
        };
        assert!(corner.x > 0.7 && under.is_none(), "{e:?}");
        let text = e.describe(&|_| "`table`".into(), &[TABLE]);
        assert!(
            text.contains("beyond every support") && text.contains("`table`"),
            "{text}"
        );
        // 20 mm above the top: over the table but not on it.
        let e = rests_on(&at(0.45, 0.0, 0.345, 0.0), &size, &[TABLE], 0.01).unwrap_err();
        assert!(
            matches!(e, NotResting::Corner { under: Some((0, g)), .. } if (g - 0.02).abs() < 1e-9),
            "{e:?}"
        );
        // Tilted by 0.1 rad about x: its lowest corners span 40 mm.
        let tilted = Isometry3::from_parts(
            Translation3::new(0.45, 0.0, 0.35),
            UnitQuaternion::from_euler_angles(0.1, 0.0, 0.0),
        );
        assert!(matches!(
            rests_on(&tilted, &size, &[TABLE], 0.01),
            Err(NotResting::Tilted { span }) if span > 0.03
        ));
        assert_eq!(
            rests_on(&at(0.45, 0.0, 0.325, 0.0), &size, &[], 0.01),
            Err(NotResting::NoSupports)
        );
    }

    #[test]
    fn two_tables_at_one_height_carry_a_box_across_their_seam() {
        let size = Vector3::new(0.4, 0.4, 0.15);
        let left = (0.25, [0.0, 0.45], [-0.5, 0.5]);
        let right = (0.25, [0.45, 1.0], [-0.5, 0.5]);
        assert_eq!(
            rests_on(&at(0.45, 0.0, 0.325, 0.0), &size, &[left, right], 0.01),
            Ok(())
        );
        // The right one lower by 50 mm: the corners over it are 50 mm above its top.
        let low = (0.20, [0.45, 1.0], [-0.5, 0.5]);
        assert!(rests_on(&at(0.45, 0.0, 0.325, 0.0), &size, &[left, low], 0.01).is_err());
    }
}
