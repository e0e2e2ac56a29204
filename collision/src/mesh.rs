//! A URDF's collision mesh as the convex hull of its vertices (STL, binary or
//! ASCII). The hull holds the mesh, so distances to it are never larger than to the
//! mesh: conservative by how far the hull bulges past the mesh's concave parts.

use std::path::Path;

use nalgebra::Point3;

use crate::solid::Hull;

/// The hull of the STL file at `path`, its vertices scaled by `scale`; or why not.
pub fn hull_of(path: &Path, scale: [f64; 3]) -> Result<Hull, String> {
    let mut file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mesh = stl_io::read_stl(&mut file)
        .map_err(|e| format!("{}: not an STL mesh: {e}", path.display()))?;
    let points: Vec<Point3<f64>> = mesh
        .vertices
        .iter()
        .map(|v| {
            Point3::new(
                f64::from(v.0[0]) * scale[0],
                f64::from(v.0[1]) * scale[1],
                f64::from(v.0[2]) * scale[2],
            )
        })
        .collect();
    if points
        .iter()
        .any(|p| !p.coords.iter().all(|x| x.is_finite()))
    {
        return Err(format!("{}: a vertex is not finite", path.display()));
    }
    Hull::new(points).ok_or_else(|| format!("{}: its vertices span no volume", path.display()))
}
