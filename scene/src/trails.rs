//! Paths as lines: the points an object passed, kept sparse and bounded.

use nalgebra::Vector3;

/// A path: a point is added when it is at least `spacing` from the last one; past
/// `capacity` points every other one is dropped, so the whole path stays drawn at a
/// coarser spacing.
#[derive(Debug, Clone)]
pub struct Trail {
    points: Vec<Vector3<f64>>,
    spacing: f64,
    capacity: usize,
}

impl Trail {
    /// An empty path.
    pub fn new(spacing: f64, capacity: usize) -> Self {
        Self {
            points: Vec::new(),
            spacing,
            capacity: capacity.max(2),
        }
    }

    /// Passes through `p` (non-finite points are ignored).
    pub fn push(&mut self, p: Vector3<f64>) {
        if !p.iter().all(|x| x.is_finite()) {
            return;
        }
        match self.points.last() {
            Some(last) if (p - last).norm() < self.spacing => {}
            _ => self.points.push(p),
        }
        if self.points.len() > self.capacity {
            let last = *self.points.last().expect("not empty");
            let mut i = 0;
            self.points.retain(|_| {
                i += 1;
                i % 2 == 1
            });
            if self.points.last() != Some(&last) {
                self.points.push(last);
            }
        }
    }

    /// The points, oldest first.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_path_is_thinned_but_keeps_its_ends() {
        let mut t = Trail::new(0.001, 100);
        for i in 0..1000 {
            t.push(Vector3::new(i as f64 * 0.002, 0.0, 0.0));
        }
        let p = t.points();
        assert!(p.len() <= 100 && p.len() > 25, "{}", p.len());
        assert_eq!(p[0].x, 0.0);
        assert!((p.last().unwrap().x - 999.0 * 0.002).abs() < 1e-12);
        t.push(Vector3::new(f64::NAN, 0.0, 0.0));
        assert!(t.points().iter().all(|p| p.x.is_finite()));
    }

    #[test]
    fn points_closer_than_the_spacing_are_not_added() {
        let mut t = Trail::new(0.01, 100);
        for i in 0..10 {
            t.push(Vector3::new(i as f64 * 0.001, 0.0, 0.0));
        }
        assert_eq!(t.points().len(), 1);
    }
}
