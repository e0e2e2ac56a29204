//! An arm's collision geometry in MJCF: the solids of coop's own collision model
//! (`coop_collision::ArmShapes`, what the clearance monitor checks), so that
//! MuJoCo's contacts between an arm and the table, the object, an obstacle or
//! another arm are the ones coop plans against. Convex hulls become MJCF meshes
//! (MuJoCo collides a mesh by its convex hull, as coop does).
//!
//! Who collides with whom is set by `contype`/`conaffinity` bits ([`Bits`]): the
//! cell's fixed bodies and the object on bit 0, arm i's links on bit i + 1. An arm's
//! own links never touch each other (MuJoCo would otherwise see a wrist's hull
//! inside its forearm's), nor its own fingers.

use std::fmt::Write;

use coop_collision::body::Part;
use coop_collision::solid::Solid;

use super::xml::{escape, num, pose};

/// The contact bits of a cell of `arms` arms.
#[derive(Debug, Clone, Copy)]
pub struct Bits {
    arms: usize,
}

impl Bits {
    /// At most 30 arms: one bit each beside the cell's.
    pub fn new(arms: usize) -> Self {
        assert!(arms <= 30, "{arms} arms: MuJoCo's contact bits hold 30");
        Self { arms }
    }

    fn arm(i: usize) -> u32 {
        1 << (i + 1)
    }

    fn arms_but(&self, i: Option<usize>) -> u32 {
        (0..self.arms)
            .filter(|&j| Some(j) != i)
            .map(Self::arm)
            .sum()
    }

    /// The cell's fixed bodies and the object: they touch everything.
    pub fn cell(&self) -> String {
        format!("contype=\"1\" conaffinity=\"{}\"", 1 + self.arms_but(None))
    }

    /// Arm `i`'s links: the cell, the object and the other arms.
    pub fn links(&self, i: usize) -> String {
        format!(
            "contype=\"{}\" conaffinity=\"{}\"",
            Self::arm(i),
            self.arms_but(Some(i))
        )
    }

    /// Arm `i`'s finger pads: the cell, the object and the other arms, not arm `i`.
    pub fn pads(&self, i: usize) -> String {
        format!(
            "contype=\"1\" conaffinity=\"{}\"",
            1 + self.arms_but(Some(i))
        )
    }
}

/// The geoms of one body's `parts`, named `{name}_{k}`, with the contact
/// attributes `bits`; a hull's mesh goes into `assets`.
pub fn geoms(parts: &[Part], name: &str, bits: &str, assets: &mut String) -> String {
    let mut out = String::new();
    for (k, p) in parts.iter().enumerate() {
        let geom = format!("{name}_{k}");
        let shape = match &p.solid {
            Solid::Ball { radius } => format!(
                "type=\"sphere\" size=\"{}\" {}",
                num(*radius),
                pose(&p.origin)
            ),
            Solid::Capsule { a, b, radius } => {
                let (a, b) = (p.origin * a, p.origin * b);
                format!(
                    "type=\"capsule\" fromto=\"{} {} {} {} {} {}\" size=\"{}\"",
                    num(a.x),
                    num(a.y),
                    num(a.z),
                    num(b.x),
                    num(b.y),
                    num(b.z),
                    num(*radius)
                )
            }
            Solid::Cuboid { half } => format!(
                "type=\"box\" size=\"{} {} {}\" {}",
                num(half.x),
                num(half.y),
                num(half.z),
                pose(&p.origin)
            ),
            Solid::Cylinder {
                half_length,
                radius,
            } => format!(
                "type=\"cylinder\" size=\"{} {}\" {}",
                num(*radius),
                num(*half_length),
                pose(&p.origin)
            ),
            Solid::Hull(h) => {
                let mut vertex = String::new();
                for q in &h.points {
                    let _ = write!(vertex, "{} {} {} ", num(q.x), num(q.y), num(q.z));
                }
                let _ = writeln!(
                    assets,
                    "    <mesh name=\"{}\" vertex=\"{}\"/>",
                    escape(&geom),
                    vertex.trim_end()
                );
                format!(
                    "type=\"mesh\" mesh=\"{}\" {}",
                    escape(&geom),
                    pose(&p.origin)
                )
            }
        };
        let _ = writeln!(
            out,
            "<geom name=\"{}\" {shape} {bits} group=\"3\" rgba=\"0.9 0.6 0.1 0.25\"/>",
            escape(&geom)
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_arm_touches_the_cell_and_the_other_arms_never_itself() {
        let b = Bits::new(3);
        let bits = |s: String| -> (u32, u32) {
            let n: Vec<u32> = s.split('"').filter_map(|x| x.parse().ok()).collect();
            (n[0], n[1])
        };
        let touch = |x: (u32, u32), y: (u32, u32)| (x.0 & y.1) != 0 || (y.0 & x.1) != 0;
        let (cell, l0, l1, p0, p1) = (
            bits(b.cell()),
            bits(b.links(0)),
            bits(b.links(1)),
            bits(b.pads(0)),
            bits(b.pads(1)),
        );
        assert!(touch(cell, l0) && touch(cell, p0) && touch(cell, cell));
        assert!(touch(l0, l1) && touch(p0, l1) && touch(p0, p1));
        assert!(
            !touch(l0, l0) && !touch(p0, l0),
            "an arm never touches itself"
        );
    }
}
