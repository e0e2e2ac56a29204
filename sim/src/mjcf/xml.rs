//! MJCF attribute values. Numbers are written in Rust's shortest round-trip form, so
//! MuJoCo parses back the very `f64` coop holds (the cross-check compares to 1e-9).

use nalgebra::{Isometry3, Vector3};

/// `x y z`.
pub fn vec3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", num(v.x), num(v.y), num(v.z))
}

/// One number; a non-finite one is a bug upstream (the models are validated).
pub fn num(x: f64) -> String {
    debug_assert!(x.is_finite(), "a non-finite number in a model: {x}");
    format!("{x:?}")
}

/// `pos="…" quat="…"` of a pose (MuJoCo's quaternion order: w x y z).
pub fn pose(p: &Isometry3<f64>) -> String {
    let q = p.rotation;
    format!(
        "pos=\"{}\" quat=\"{} {} {} {}\"",
        vec3(&p.translation.vector),
        num(q.w),
        num(q.i),
        num(q.j),
        num(q.k)
    )
}

/// A whole MJCF document: model `name`, the `<option>` attributes, the world body's
/// elements and what follows it (`<sensor>` and the like), each already indented.
pub fn document(name: &str, option: &str, worldbody: &str, after: &str) -> String {
    format!(
        "<mujoco model=\"{}\">\n  <compiler angle=\"radian\" inertiafromgeom=\"false\" autolimits=\"true\"/>\n  <option {option}/>\n  <worldbody>\n{worldbody}  </worldbody>\n{after}</mujoco>\n",
        escape(name)
    )
}

/// A name as an attribute value (`&`, `<`, `>` and `"` escaped).
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_and_quaternions_are_w_first() {
        for x in [0.1, 1.0 / 3.0, -2.5e-17, 123456.789] {
            assert_eq!(num(x).parse::<f64>().unwrap(), x);
        }
        let p = Isometry3::new(
            Vector3::new(1.0, 2.0, 3.0),
            Vector3::z() * std::f64::consts::PI,
        );
        let s = pose(&p);
        assert!(s.starts_with("pos=\"1.0 2.0 3.0\" quat=\""), "{s}");
        let q: Vec<f64> = s
            .split("quat=\"")
            .nth(1)
            .unwrap()
            .trim_end_matches('"')
            .split(' ')
            .map(|x| x.parse().unwrap())
            .collect();
        // A half turn about z: w = 0, k = ±1.
        assert!(
            q[0].abs() < 1e-15 && (q[3].abs() - 1.0).abs() < 1e-15,
            "{q:?}"
        );
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
