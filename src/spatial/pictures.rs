//! The pictures of a spatial result (files in [docs/se3.md](../../docs/se3.md), "Files"):
//! `xy.png`, `xz.png`, `yz.png` — projections of the position marginal (frames per length²),
//! one empty voxel a side — and, with the full histogram, `orientation.png` — the tool-axis
//! direction density (frames per steradian) on a longitude–latitude map of the sphere.
//!
//! Pictures follow the planar pictures' rules ([`crate::render`], "Empty bins"), drawn by the
//! same [`crate::render::heatmap`]: a projection's values no larger in magnitude than its most
//! negative value are drawn as empty when the result's negative values are artefacts of the
//! method, i.e. in every projection at most the method's artefact ratio of that projection's
//! peak — [`SPATIAL_ARTEFACT_RATIO`] for the spatial convolution (`method = "discrete"`), the
//! planar `render::ARTEFACT_RATIO` otherwise (counts are never negative, so an enumeration or
//! Monte Carlo picture draws every voxel column that holds a frame). The decision is one for
//! the result, so its three projections agree: when one projection's negatives exceed the
//! ratio, all three draw their negative values (in red) and blank nothing.
//!

use super::histogram::{PositionMarginal, SpatialHistogram};
use super::orientation::{healpix_pixel, offset};
use super::output::SpatialResult;
use super::se3::mat_vec;
use crate::error::Result;
use crate::output::AtomicFiles;
use ndarray::Array2;
use std::path::Path;

/// The tool-axis density (frames per steradian, without the log factor) sampled at the centres
/// of a 2.5° longitude × latitude map: shape `(144, 73)`, longitude `−180° + 2.5°·a`, latitude
/// `−90° + 2.5°·b`. Each point takes the density of the HEALPix pixel holding its direction.
pub fn axis_map(h: &SpatialHistogram) -> Array2<f64> {
    let mass = h.axis_mass();
    let o = h.orientation;
    let per_sr = o.n_pixels() as f64 / (4.0 * std::f64::consts::PI);
    let q = offset();
    Array2::from_shape_fn((144, 73), |(a, b)| {
        let lon = (-180.0 + 2.5 * a as f64).to_radians();
        let lat = (-90.0 + 2.5 * b as f64).to_radians();
        let d = [lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin()];
        // Cells are those of Q·R: the pixel of the direction Q·d.
        let m = mat_vec(&q, &d);
        mass[healpix_pixel(o.nside(), m[2], m[1].atan2(m[0])) as usize] * per_sr
    })
}

/// The spatial convolution's artefact ratio (see the module docs): negative values of a
/// projection whose largest magnitude is at most this fraction of its peak are artefacts.
///
/// Why this bound: counts, bin means and the Gaussian splat of the final product are all
/// non-negative; the only negative weights are those of the zero-sum cross-covariance
/// stencil (docs/se3.md, "Convolution"), which moves mass between neighbouring voxels by at
/// most the cross covariance of one head bin and one tail voxel. On the 8 twisted paper modules
/// (`examples/spatial-twisted.toml`, the default `workspace`) the most negative projection value
/// is 0.9·10⁻⁵ (xy, xz) to 4.8·10⁻⁵ (yz) of the peak, the most negative voxel 2·10⁻⁴ of the
/// largest one, and the measured relative L1 error of the position marginal about 1 %: a
/// value that small is within the method's own error. Larger negative values would not be the
/// stencil's and are drawn (in red, on their own scale).
pub const SPATIAL_ARTEFACT_RATIO: f64 = 1e-3;

/// The artefact ratio the pictures of a result computed by `method` use.
pub fn artefact_ratio(method: &str) -> f64 {
    if method == "discrete" { SPATIAL_ARTEFACT_RATIO } else { crate::render::ARTEFACT_RATIO }
}

/// One projection picture: name, values, the planar grid of its two axes, axis names.
type Projection = (&'static str, Array2<f64>, crate::grid::Grid, (&'static str, &'static str));

/// The projections of a position marginal onto the coordinate planes (one empty voxel a side), frames per length²
/// (without the log factor).
fn projections(p: &PositionMarginal) -> Result<Vec<Projection>> {
    use crate::grid::{Grid, Spacing};
    use ndarray::Axis;
    let g = p.voxels;
    let sp = g.spacing;
    let mut out = Vec::new();
    for (name, axis, (a0, na, da), (b0, nb, db), names) in [
        ("xy", 2, (g.i0, g.nx, sp.dx), (g.j0, g.ny, sp.dy), ("x", "y")),
        ("xz", 1, (g.i0, g.nx, sp.dx), (g.k0, g.nz, sp.dz), ("x", "z")),
        ("yz", 0, (g.j0, g.ny, sp.dy), (g.k0, g.nz, sp.dz), ("y", "z")),
    ] {
        let area = [sp.dy * sp.dz, sp.dx * sp.dz, sp.dx * sp.dy][axis];
        // One empty voxel a side, so the workspace border never runs along the plot's frame
        // (the voxel grid is cropped to the occupied voxels).
        let mut values = Array2::<f64>::zeros((na + 2, nb + 2));
        values.slice_mut(ndarray::s![1..na + 1, 1..nb + 1]).assign(&(p.mass.sum_axis(Axis(axis)) / area));
        let grid = Grid::new(Spacing { dx: da, dy: db, angles: 1 }, a0 - 1, na + 2, b0 - 1, nb + 2)?;
        out.push((name, values, grid, names));
    }
    Ok(out)
}

/// Writes `xy.png`, `xz.png`, `yz.png` and (with a full histogram) `orientation.png` of a
/// result computed by `method` into the set (module docs for the rule of empty voxels).
///
/// # Errors
/// [`crate::Error::Render`] naming the picture, [`crate::Error::InvalidValue`] for a bad grid.
pub fn write_spatial_pictures(
    files: &mut AtomicFiles,
    dir: &Path,
    r: &SpatialResult,
    spec: &str,
    method: &str,
) -> Result<()> {
    let artefact_ratio = artefact_ratio(method);
    let lf = r.position.log_factor;
    let projections = projections(r.position)?;
    // One decision for the result: its negative values are artefacts when those of every
    // projection are; otherwise every projection draws them (and blanks nothing).
    let artefacts = projections.iter().all(|p| crate::render::negative_extent(&p.1).1 <= artefact_ratio);
    let artefact_ratio = if artefacts { artefact_ratio } else { 0.0 };
    for (name, values, grid, names) in projections {
        let title = format!("{spec}: position marginal projected on {name}");
        let png = crate::render::heatmap(&values, &grid, lf, &title, names, "frames per length²", artefact_ratio);
        files.write_picture(&dir.join(format!("{name}.png")), png)?;
    }
    if let Some(h) = r.full {
        use crate::grid::{Grid, Spacing};
        let grid = Grid::new(Spacing { dx: 2.5, dy: 2.5, angles: 1 }, -72, 144, -36, 73)?;
        let png = crate::render::heatmap(
            &axis_map(h),
            &grid,
            h.log_factor,
            &format!("{spec}: tool-axis direction density"),
            ("tool-axis azimuth (°)", "tool-axis elevation (°)"),
            "frames per steradian",
            artefact_ratio,
        );
        files.write_picture(&dir.join("orientation.png"), png)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::enumerate::enumerate;
    use crate::spatial::module::SpatialChain;
    use crate::spatial::module::tests::twisted_truss;
    use crate::spatial::orientation::OrientationGrid;
    use crate::spatial::output::{SpatialMetadata, write_spatial};
    use crate::spatial::voxel::VoxelSpacing;

    /// Pixels of the negative values' red ramp (`render`'s colours: red well above green;
    /// viridis never is).
    fn red_pixels(path: &Path) -> usize {
        let img = image::open(path).unwrap().to_rgb8();
        img.pixels().filter(|p| p.0[0] >= 150 && p.0[0] as i32 - p.0[1] as i32 >= 70 && p.0[2] <= 150).count()
    }

    /// A convolution result's stencil-sized negative values are drawn as empty; the same
    /// values in a result of a method without that bound are drawn in red, and so are a
    /// convolution's negative values past its bound.
    #[test]
    fn convolution_artefacts_are_drawn_empty() {
        let chain = SpatialChain::repeat(twisted_truss(2, std::f64::consts::FRAC_PI_2), 3);
        let h = enumerate(&chain, VoxelSpacing::cubic(0.05), OrientationGrid::new(0), &Default::default()).unwrap();
        let mut pos = h.position();
        let xy = pos.mass.sum_axis(ndarray::Axis(2));
        let peak = xy.iter().fold(0.0f64, |m, v| m.max(*v));
        let ((i, j), _) = xy.indexed_iter().find(|(_, v)| **v == 0.0).expect("an empty column in the box");
        let count = |pos: &PositionMarginal, method: &str| {
            let r = SpatialResult { position: pos, full: None, orientation: h.orientation };
            let meta =
                SpatialMetadata::of(&r, &chain.configurations(), method, serde_json::Value::Null, None, None, 0.0, "t");
            let dir = tempfile::tempdir().unwrap();
            let mut files = AtomicFiles::new();
            write_spatial(&mut files, dir.path(), &r, &meta).unwrap();
            files.commit().unwrap();
            red_pixels(&dir.path().join("xy.png"))
        };
        pos.mass[[i, j, 0]] = -2e-5 * peak;
        assert_eq!(count(&pos, "discrete"), 0);
        assert!(count(&pos, "sample") > 50, "the planar ratio (10⁻⁶) draws a −2·10⁻⁵ value in red");
        pos.mass[[i, j, 0]] = -2e-2 * peak;
        assert!(count(&pos, "discrete") > 50, "past the convolution's ratio (10⁻³) negatives are drawn");
    }
}
