//! Spatial result directories (a public interface; formats in
//! [docs/se3.md](../../docs/se3.md), "Files"). Written through the planar
//! [`AtomicFiles`]: every file goes to a temporary name and all are
//! renamed into place together, so an error never leaves a half-written result.
//!
//! Every result:
//! * `position.npy` — `f64 (nx, ny, nz)`, C order (x slowest, z fastest): the position
//!   marginal in frames per length³ (times `e^log_factor`).
//! * `density.json` — [`SpatialMetadata`]: `space = "SE3"`, the voxel grid, the orientation
//!   grid and its cell rule, method, settings, samples and noise (Monte Carlo), the
//!   convolution's error model, mass, log factor, seconds, spec, version.
//! * `position.vti` — VTK XML ImageData (ParaView, VisIt): point data `position` (and
//!   `reachability` when there is a full histogram) on the voxel centres.
//! * `xy.png`, `xz.png`, `yz.png` — projections of the position marginal (frames per length²).
//!
//! The pictures are drawn by [`super::pictures`].
//!
//! Results with the full histogram (enumeration, Monte Carlo; the convolution's final product
//! computes the position marginal only):
//! * `histogram.npy` — the full histogram, sparse: `f64 (n, 3)`, one row per occupied bin in
//!   increasing `(voxel, cell)` order, `[voxel, cell, density]`; `voxel` is the flat C-order
//!   index into `(nx, ny, nz)`, `cell` the orientation cell ([`super::orientation`]), `density`
//!   frames per length³ per unit Haar measure (times `e^log_factor`). Indices are exact in
//!   `f64` (below 2^53).
//! * `reachability.npy` — `f64 (nx, ny, nz)`: fraction of orientation cells reached in each
//!   voxel (the Reuleaux-style reachability index, 0..1).
//! * `orientation.png` — the tool-axis direction density (frames per steradian) on a
//!   longitude–latitude map of the sphere.
//!
//! The VTK file is written by hand: the XML ImageData format is a header, the extent and the
//! numbers; `vtkio` is at a release candidate (0.7.0-rc2, docs/DEPENDENCIES) and would add a
//! dependency tree for thirty lines.

use super::histogram::{PositionMarginal, SpatialHistogram};
use super::orientation::OrientationGrid;
use super::voxel::VoxelGrid;
use crate::error::{Error, Result};
use crate::output::AtomicFiles;
use ndarray::{Array2, Array3};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// The voxel grid as written in `density.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VoxelGridJson {
    /// First x index (voxel `i` of the arrays is centred at `(i0 + i)·dx`).
    pub i0: i64,
    /// Voxels along x.
    pub nx: usize,
    /// First y index.
    pub j0: i64,
    /// Voxels along y.
    pub ny: usize,
    /// First z index.
    pub k0: i64,
    /// Voxels along z.
    pub nz: usize,
    /// Edge along x.
    pub dx: f64,
    /// Edge along y.
    pub dy: f64,
    /// Edge along z.
    pub dz: f64,
}

impl From<VoxelGrid> for VoxelGridJson {
    fn from(g: VoxelGrid) -> Self {
        VoxelGridJson {
            i0: g.i0,
            nx: g.nx,
            j0: g.j0,
            ny: g.ny,
            k0: g.k0,
            nz: g.nz,
            dx: g.spacing.dx,
            dy: g.spacing.dy,
            dz: g.spacing.dz,
        }
    }
}

/// The orientation grid as written in `density.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrientationJson {
    /// Level `r`.
    pub level: u32,
    /// Cells, `72·8^r`.
    pub cells: usize,
    /// HEALPix pixels of the tool axis (ring scheme), `12·4^r`.
    pub pixels: usize,
    /// Intervals of the angle about the tool axis, `6·2^r`.
    pub psi_intervals: usize,
    /// Haar volume of a cell, `8π²/cells`.
    pub cell_volume: f64,
    /// The cell rule, in words.
    pub rule: String,
}

impl From<OrientationGrid> for OrientationJson {
    fn from(o: OrientationGrid) -> Self {
        OrientationJson {
            level: o.level,
            cells: o.len(),
            pixels: o.n_pixels(),
            psi_intervals: o.n_psi(),
            cell_volume: o.cell_volume(),
            rule: "M = Rz(0.1234)·Rx(0.2345)·R = Rz(α)Ry(β)Rz(γ); cell = healpix_ring(Nside = 2^level; cos β, α)·psi_intervals + (floor(γ·psi_intervals/2π + 1/2) mod psi_intervals) (docs/se3.md)".into(),
        }
    }
}

/// Everything a spatial `density.json` records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpatialMetadata {
    /// Always `"SE3"`.
    pub space: String,
    /// The voxels of the arrays.
    pub grid: VoxelGridJson,
    /// The orientation cells (of the full histogram, or of the convolution's factors).
    pub orientation: OrientationJson,
    /// Exact configuration count as a decimal string, when it fits 128 bits.
    pub configurations: Option<String>,
    /// `log10` of the configuration count.
    pub log10_configurations: f64,
    /// `enumerate`, `sample` or `discrete`.
    pub method: String,
    /// Method settings (free form).
    pub settings: serde_json::Value,
    /// Monte Carlo samples.
    pub samples: Option<u64>,
    /// Expected relative L1 sampling error of the full histogram.
    pub noise_l1: Option<f64>,
    /// Expected relative L1 sampling error of the position marginal.
    pub noise_l1_position: Option<f64>,
    /// The convolution's error model, in words (where its error was measured).
    pub error_model: Option<String>,
    /// Occupied bins of the full histogram (`null` without one).
    pub occupied_bins: Option<usize>,
    /// `Σ` of the stored position masses; the number of frames is `mass · e^log_factor`.
    pub mass: f64,
    /// Arrays hold values times `e^−log_factor`.
    pub log_factor: f64,
    /// Wall-clock seconds of the computation.
    pub seconds: f64,
    /// The spec's name.
    pub spec: String,
    /// `wsdensity` version.
    pub tool_version: String,
}

/// What a spatial result holds: the position marginal, and the full histogram where the method
/// computes one.
#[derive(Debug, Clone, Copy)]
pub struct SpatialResult<'a> {
    /// The position marginal (written as `position.npy`).
    pub position: &'a PositionMarginal,
    /// The full histogram (enumeration, Monte Carlo), if any.
    pub full: Option<&'a SpatialHistogram>,
    /// The orientation grid the result was computed with.
    pub orientation: OrientationGrid,
}

impl SpatialMetadata {
    /// The metadata of a result; `sampled` is `(samples, noise_l1, noise_l1_position)`.
    #[allow(clippy::too_many_arguments)]
    pub fn of(
        r: &SpatialResult,
        configurations: &crate::manipulator::Count,
        method: &str,
        settings: serde_json::Value,
        sampled: Option<(u64, f64, f64)>,
        error_model: Option<String>,
        seconds: f64,
        spec: &str,
    ) -> SpatialMetadata {
        SpatialMetadata {
            space: "SE3".into(),
            grid: r.position.voxels.into(),
            orientation: r.orientation.into(),
            configurations: configurations.exact.map(|n| n.to_string()),
            log10_configurations: configurations.log10(),
            method: method.into(),
            settings,
            samples: sampled.map(|s| s.0),
            noise_l1: sampled.map(|s| s.1),
            noise_l1_position: sampled.map(|s| s.2),
            error_model,
            occupied_bins: r.full.map(|h| h.occupied()),
            mass: r.position.mass_sum(),
            log_factor: r.position.log_factor,
            seconds,
            spec: spec.into(),
            tool_version: env!("CARGO_PKG_VERSION").into(),
        }
    }
}

fn npy<A: ndarray_npy::WritableElement, D: ndarray::Dimension>(
    files: &mut AtomicFiles,
    path: &Path,
    a: &ndarray::Array<A, D>,
) -> Result<()> {
    files.write_with(path, |tmp| {
        ndarray_npy::write_npy(tmp, a).map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))
    })
}

/// The VTK XML ImageData text of `arrays` (name, values of shape `(nx, ny, nz)`) on the voxel
/// centres of `g`: the extent is the voxel indices, the origin 0 and the spacing the voxel
/// edges, so point `(i, j, k)` sits at `(i·dx, j·dy, k·dz)`; VTK orders points x fastest.
pub fn vti_text(g: &VoxelGrid, arrays: &[(&str, &Array3<f64>)]) -> String {
    let ext = format!(
        "{} {} {} {} {} {}",
        g.i0,
        g.i0 + g.nx as i64 - 1,
        g.j0,
        g.j0 + g.ny as i64 - 1,
        g.k0,
        g.k0 + g.nz as i64 - 1
    );
    let sp = g.spacing;
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(s, "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\">");
    let _ =
        writeln!(s, "  <ImageData WholeExtent=\"{ext}\" Origin=\"0 0 0\" Spacing=\"{} {} {}\">", sp.dx, sp.dy, sp.dz);
    let _ = writeln!(s, "    <Piece Extent=\"{ext}\">");
    let _ = writeln!(s, "      <PointData Scalars=\"{}\">", arrays.first().map(|a| a.0).unwrap_or("position"));
    for (name, a) in arrays {
        let _ = writeln!(s, "        <DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">");
        for k in 0..g.nz {
            for j in 0..g.ny {
                let row: Vec<String> = (0..g.nx).map(|i| format!("{:e}", a[[i, j, k]])).collect();
                let _ = writeln!(s, "          {}", row.join(" "));
            }
        }
        let _ = writeln!(s, "        </DataArray>");
    }
    let _ = writeln!(s, "      </PointData>\n      <CellData/>\n    </Piece>\n  </ImageData>\n</VTKFile>");
    s
}

/// Checks that the numbers `density.json` records are finite (JSON cannot hold others).
fn check_finite(path: &Path, meta: &SpatialMetadata) -> Result<()> {
    for (field, v) in [
        ("mass", Some(meta.mass)),
        ("log_factor", Some(meta.log_factor)),
        ("log10_configurations", Some(meta.log10_configurations)),
        ("seconds", Some(meta.seconds)),
        ("noise_l1", meta.noise_l1),
        ("noise_l1_position", meta.noise_l1_position),
    ] {
        if let Some(v) = v.filter(|v| !v.is_finite()) {
            return Err(Error::invalid(
                path.display().to_string(),
                field,
                format!("is {v}, which JSON cannot hold; refusing to write a file that cannot be read back"),
            ));
        }
    }
    Ok(())
}

/// Writes every file of a spatial result (see the module docs) into the set; the caller
/// commits it.
///
/// # Errors
/// [`Error::Io`] and [`Error::Render`] naming the file, [`Error::InvalidValue`] for a
/// non-finite number in the metadata.
///
/// # Panics
/// Never: the reachability array exists whenever the full histogram does, and the metadata is
/// plain data.
pub fn write_spatial(files: &mut AtomicFiles, dir: &Path, r: &SpatialResult, meta: &SpatialMetadata) -> Result<()> {
    let json = dir.join("density.json");
    check_finite(&json, meta)?;
    let position = r.position.density_values();
    npy(files, &dir.join("position.npy"), &position)?;
    let reach = r.full.map(|h| h.reachability());
    if let Some(h) = r.full {
        let inv = 1.0 / h.bin_volume();
        let mut rows = Array2::<f64>::zeros((h.occupied(), 3));
        for (n, (&k, &m)) in h.keys.iter().zip(&h.mass).enumerate() {
            let (v, c) = h.split_key(k);
            rows[[n, 0]] = v as f64;
            rows[[n, 1]] = c as f64;
            rows[[n, 2]] = m * inv;
        }
        npy(files, &dir.join("histogram.npy"), &rows)?;
        npy(files, &dir.join("reachability.npy"), reach.as_ref().expect("full histogram"))?;
    }
    let text = serde_json::to_string_pretty(meta).expect("metadata serialises");
    files.write(&json, format!("{text}\n").as_bytes())?;
    let mut arrays = vec![("position", &position)];
    if let Some(reach) = &reach {
        arrays.push(("reachability", reach));
    }
    files.write(&dir.join("position.vti"), vti_text(&r.position.voxels, &arrays).as_bytes())?;
    #[cfg(feature = "plots")]
    super::pictures::write_spatial_pictures(files, dir, r, &meta.spec, &meta.method)?;
    Ok(())
}

/// True when the result directory (or its `density.json`) at `path` is a spatial result
/// (`"space": "SE3"`).
pub fn is_spatial_result(path: &Path) -> bool {
    let dir = if path.is_dir() { path } else { path.parent().unwrap_or(Path::new(".")) };
    let Ok(text) = crate::input::read_text(&dir.join("density.json"), crate::output::MAX_METADATA_BYTES) else {
        return false;
    };
    serde_json::from_str::<serde_json::Value>(&text)
        .is_ok_and(|v| v.get("space").and_then(|s| s.as_str()) == Some("SE3"))
}

/// Reads the position marginal and metadata of a spatial result (`path`: the directory or
/// its `density.json`), refusing arrays past `memory_limit` bytes before reading them.
///
/// # Errors
/// [`Error::Parse`] for bad JSON or a `position.npy` whose shape disagrees with the grid or
/// holds non-finite values, [`Error::TooMuchMemory`], [`Error::Io`].
pub fn read_spatial_position(path: &Path, memory_limit: u64) -> Result<(PositionMarginal, SpatialMetadata)> {
    let dir = if path.is_dir() { path.to_path_buf() } else { path.parent().unwrap_or(Path::new(".")).to_path_buf() };
    let json = dir.join("density.json");
    let text = crate::input::read_text(&json, crate::output::MAX_METADATA_BYTES)?;
    let meta: SpatialMetadata =
        serde_json::from_str(&text).map_err(|e| Error::Parse { path: json.clone(), message: e.to_string() })?;
    let g = meta.grid;
    let spacing = super::voxel::VoxelSpacing { dx: g.dx, dy: g.dy, dz: g.dz };
    spacing.validate(&json.display().to_string())?;
    let voxels = VoxelGrid { spacing, i0: g.i0, nx: g.nx, j0: g.j0, ny: g.ny, k0: g.k0, nz: g.nz };
    voxels.check_memory(8, 2, memory_limit, &format!("reading {}", dir.join("position.npy").display()))?;
    let npy_path = dir.join("position.npy");
    let values: Array3<f64> = ndarray_npy::read_npy(&npy_path)
        .map_err(|e| Error::Parse { path: npy_path.clone(), message: format!("not a 3-D f64 .npy array: {e}") })?;
    if values.dim() != voxels.shape() {
        return Err(Error::Parse {
            path: npy_path,
            message: format!("shape {:?} disagrees with the grid {:?} in density.json", values.dim(), voxels.shape()),
        });
    }
    if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
        return Err(Error::Parse { path: npy_path, message: format!("holds a non-finite value {bad}") });
    }
    let vol = spacing.volume();
    let p = PositionMarginal { voxels, mass: values.mapv(|v| v * vol), log_factor: meta.log_factor, centroids: None };
    Ok((p, meta))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::enumerate::enumerate;
    use crate::spatial::module::SpatialChain;
    use crate::spatial::module::tests::twisted_truss;
    use crate::spatial::orientation::OrientationGrid;
    use crate::spatial::voxel::VoxelSpacing;

    #[test]
    fn writes_readable_files() {
        let chain = SpatialChain::repeat(twisted_truss(2, std::f64::consts::FRAC_PI_2), 3);
        let h = enumerate(&chain, VoxelSpacing::cubic(0.05), OrientationGrid::new(1), &Default::default()).unwrap();
        let pos = h.position();
        let r = SpatialResult { position: &pos, full: Some(&h), orientation: h.orientation };
        let meta = SpatialMetadata::of(
            &r,
            &chain.configurations(),
            "enumerate",
            serde_json::Value::Null,
            None,
            None,
            0.0,
            "t",
        );
        let dir = tempfile::tempdir().unwrap();
        {
            // Dropped without commit: nothing lands.
            let mut files = AtomicFiles::new();
            write_spatial(&mut files, dir.path(), &r, &meta).unwrap();
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let mut files = AtomicFiles::new();
        write_spatial(&mut files, dir.path(), &r, &meta).unwrap();
        files.commit().unwrap();
        let p: Array3<f64> = ndarray_npy::read_npy(dir.path().join("position.npy")).unwrap();
        assert_eq!(p.dim(), h.voxels.shape());
        assert!((p.sum() * 0.05f64.powi(3) - 512.0).abs() < 1e-9);
        let rows: Array2<f64> = ndarray_npy::read_npy(dir.path().join("histogram.npy")).unwrap();
        assert!((rows.column(2).sum() * h.bin_volume() - 512.0).abs() < 1e-9);
        // Rows are the occupied bins in order, and the voxel column sums to position.npy.
        let mut again = Array3::<f64>::zeros(p.dim());
        for row in rows.rows() {
            let (i, j, k) = h.voxels.unravel(row[0] as usize);
            again[[i, j, k]] += row[2] * h.orientation.cell_volume();
        }
        assert!((&again - &p).iter().all(|d| d.abs() < 1e-9 * p.iter().fold(0.0f64, |m, v| m.max(*v))));
        let vti = std::fs::read_to_string(dir.path().join("position.vti")).unwrap();
        assert!(vti.contains("<VTKFile type=\"ImageData\""));
        assert_eq!(vti.matches("<DataArray").count(), 2);
        let numbers = vti
            .split("format=\"ascii\">")
            .nth(1)
            .unwrap()
            .split("</DataArray>")
            .next()
            .unwrap()
            .split_whitespace()
            .count();
        assert_eq!(numbers, h.voxels.len());
        #[cfg(feature = "plots")]
        {
            // The map integrates to the frame count (2.5° cells, cos-latitude area; pole rows half).
            let map = super::super::pictures::axis_map(&h);
            let area: f64 = map
                .indexed_iter()
                .map(|((_, b), v)| {
                    let w = if b == 0 || b == 72 { 0.0 } else { 1.0 };
                    w * v * (2.5f64.to_radians().powi(2)) * (-90.0 + 2.5 * b as f64).to_radians().cos()
                })
                .sum();
            assert!((area / 512.0 - 1.0).abs() < 0.05, "{area}");
        }
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("density.json")).unwrap()).unwrap();
        assert_eq!(json["space"], "SE3");
        assert_eq!(json["orientation"]["cells"], 576);
        assert!(is_spatial_result(dir.path()));
        let (back, m) = read_spatial_position(dir.path(), 1 << 30).unwrap();
        assert_eq!(m, meta);
        assert!(back.relative_l1(&pos) < 1e-12);
        #[cfg(feature = "plots")]
        for f in ["xy.png", "xz.png", "yz.png", "orientation.png"] {
            assert!(dir.path().join(f).exists(), "{f}");
        }
        assert!(dir.path().join("reachability.npy").exists());
    }
}
