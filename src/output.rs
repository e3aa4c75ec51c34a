//! Result directories: `density.npy` and `density.json` (a public interface).
//!
//! * `density.npy` — `f64`, shape `(nx, ny, Nθ)`, C order: the density (frames per unit
//!   volume `dx dy dθ`) in each bin; multiply by `e^log_factor` from the JSON (0 unless the
//!   density would overflow `f64`).
//! * `density.json` — `grid` (`i0, nx, j0, ny, angles, dx, dy`: x bin `i` of the array is
//!   centred at `(i0 + i)·dx`, angle bin `k` at `k·2π/angles` wrapped to `[−π, π)`),
//!   `configurations` (exact, as a decimal string, when it fits 128 bits), `log10_configurations`,
//!   `method`, `settings`, `samples`, `noise_l1` / `noise_l1_xy` (Monte Carlo), `error_estimate`
//!   (`{xy, 3d, how, seconds}`, [`crate::error_estimate`]), `mass` (of the
//!   stored values: the total is `mass · e^log_factor`), `log_factor`, `seconds`, `spec`,
//!   `tool_version`. Every number is finite; only fields that do not apply are `null`
//!   (`configurations` past 128 bits; `samples` and `noise_l1*` of methods that do not sample;
//!   `error_estimate` of results that carry none).
//!
//! Files are written to temporary names in the target directory and renamed into place only
//! when all of them are complete, so an error or an interruption never leaves a half-written
//! or half-replaced result: [`AtomicFiles`] (from [`crate::atomic`], re-exported here) is the
//! crate's one atomic file writer, used by results, pictures (rendered to bytes by
//! [`crate::render`]) and series files ([`crate::hermite::write_series`]).

use crate::error::{Error, Result};
use crate::error_estimate::ErrorEstimate;
use crate::grid::{Grid, Spacing};
use crate::histogram::Histogram;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[cfg(feature = "plots")]
pub use crate::atomic::write_file_picture;
pub use crate::atomic::{AtomicFiles, abandon_pending_writes, write_file};

/// The grid as written in `density.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridJson {
    /// First x index.
    pub i0: i64,
    /// Number of x bins.
    pub nx: usize,
    /// First y index.
    pub j0: i64,
    /// Number of y bins.
    pub ny: usize,
    /// Angle bins.
    pub angles: usize,
    /// x spacing.
    pub dx: f64,
    /// y spacing.
    pub dy: f64,
}

impl From<Grid> for GridJson {
    fn from(g: Grid) -> Self {
        GridJson {
            i0: g.i0,
            nx: g.nx,
            j0: g.j0,
            ny: g.ny,
            angles: g.spacing.angles,
            dx: g.spacing.dx,
            dy: g.spacing.dy,
        }
    }
}

impl GridJson {
    /// Back to a grid, validated.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming `context` for a bad spacing, an empty extent or a grid
    /// that [`Grid::new`] refuses (indices near `i64::MAX`, more than 2^31 bins).
    pub fn to_grid(&self, context: &str) -> Result<Grid> {
        let spacing = Spacing { dx: self.dx, dy: self.dy, angles: self.angles };
        spacing.validate(context)?;
        if self.nx == 0 || self.ny == 0 {
            return Err(Error::invalid(
                context,
                "grid",
                format!("has an empty extent nx = {}, ny = {}", self.nx, self.ny),
            ));
        }
        Grid::new(spacing, self.i0, self.nx, self.j0, self.ny)
            .map_err(|e| Error::invalid(context, "grid", e.to_string()))
    }
}

/// Everything `density.json` records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// The grid.
    pub grid: GridJson,
    /// Exact configuration count as a decimal string, when known and it fits 128 bits.
    pub configurations: Option<String>,
    /// `log10` of the configuration count.
    pub log10_configurations: f64,
    /// How the density was computed (`enumerate`, `sample`, `hermite`, `discrete`, ...).
    pub method: String,
    /// Method settings (free form).
    #[serde(default)]
    pub settings: serde_json::Value,
    /// Monte Carlo samples, if sampled.
    pub samples: Option<u64>,
    /// Expected relative L1 sampling error (3-D), if sampled.
    pub noise_l1: Option<f64>,
    /// Expected relative L1 sampling error of the xy-marginal, if sampled.
    pub noise_l1_xy: Option<f64>,
    /// The result's estimated error ([`crate::error_estimate`]): `xy`, `3d` (relative L1
    /// fractions), `how`, `seconds`; zeros with `how = "exact"` for enumeration, `null` for
    /// results that carry none (products and series evaluated by other commands).
    #[serde(default)]
    pub error_estimate: Option<ErrorEstimate>,
    /// `∫ ρ dμ` of the values stored in `density.npy`; the total mass is
    /// `mass · e^log_factor` (the same number when `log_factor` is 0, as for every result
    /// whose density fits `f64`), so it stays finite past 1.8e308 configurations.
    pub mass: f64,
    /// The array holds `density · e^−log_factor`.
    pub log_factor: f64,
    /// Wall-clock seconds of the computation.
    pub seconds: f64,
    /// The spec's name.
    pub spec: String,
    /// `wsdensity` version.
    pub tool_version: String,
}

/// Creates `dir` (and parents) and checks that files can be written in it.
///
/// # Errors
/// [`Error::Io`] naming `dir` when it cannot be created or written in.
pub fn prepare_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let probe = dir.join(format!(".wsdensity-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| Error::io(dir, e))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Writes `density.npy` into the file set (reserving `dir/density.npy`).
///
/// # Errors
/// [`Error::Io`] naming `dir/density.npy`; [`Error::Cancelled`] after
/// [`abandon_pending_writes`].
pub fn write_density(files: &mut AtomicFiles, dir: &Path, hist: &Histogram) -> Result<()> {
    let path = dir.join("density.npy");
    files.write_with(&path, |tmp| {
        ndarray_npy::write_npy(tmp, &hist.values).map_err(|e| Error::io(&path, std::io::Error::other(e.to_string())))
    })
}

/// Writes `density.json` into the file set.
///
/// # Errors
/// [`Error::InvalidValue`] when a number is not finite (JSON would write `null`, and the
/// file could not be read back), [`Error::Io`] when the file cannot be written.
///
/// # Panics
/// Never: the metadata is plain data with every number checked finite first.
pub fn write_metadata(files: &mut AtomicFiles, dir: &Path, meta: &Metadata) -> Result<()> {
    let path = dir.join("density.json");
    let ctx = path.display().to_string();
    let g = &meta.grid;
    for (field, v) in [
        ("mass", Some(meta.mass)),
        ("log_factor", Some(meta.log_factor)),
        ("log10_configurations", Some(meta.log10_configurations)),
        ("seconds", Some(meta.seconds)),
        ("noise_l1", meta.noise_l1),
        ("noise_l1_xy", meta.noise_l1_xy),
        ("error_estimate.xy", meta.error_estimate.as_ref().map(|e| e.xy)),
        ("error_estimate.3d", meta.error_estimate.as_ref().map(|e| e.three_d)),
        ("error_estimate.seconds", meta.error_estimate.as_ref().map(|e| e.seconds)),
        ("grid.dx", Some(g.dx)),
        ("grid.dy", Some(g.dy)),
    ] {
        if let Some(v) = v.filter(|v| !v.is_finite()) {
            return Err(Error::invalid(
                &ctx,
                field,
                format!("is {v}, which JSON cannot hold; refusing to write a file that cannot be read back"),
            ));
        }
    }
    let text = serde_json::to_string_pretty(meta).expect("metadata serialises");
    files.write(&path, format!("{text}\n").as_bytes())
}

/// Reads a result written by [`write_density`] and [`write_metadata`]: `path` is the
/// directory, its `density.json`, or its `density.npy`.
///
/// # Errors
/// Unreadable files, bad JSON (the field and line), a `.npy` whose shape disagrees with the
/// grid, non-finite values.
pub fn read_histogram(path: &Path) -> Result<(Histogram, Metadata)> {
    read_histogram_limited(path, crate::grid::DEFAULT_MEMORY_LIMIT)
}

/// Largest `density.json` read, in bytes (16 MiB).
pub const MAX_METADATA_BYTES: u64 = 16 << 20;

/// [`read_histogram`] refusing arrays larger than `memory_limit` bytes. The `.npy` header is
/// not trusted: the grid of `density.json` must pass [`Grid::new`], and the file's length must
/// match the data the grid needs, before anything grid-sized is allocated.
///
/// # Errors
/// As [`read_histogram`], plus [`Error::TooMuchMemory`] past `memory_limit` and
/// [`Error::Parse`] naming `density.npy` when its length disagrees with the grid.
pub fn read_histogram_limited(path: &Path, memory_limit: u64) -> Result<(Histogram, Metadata)> {
    let dir = if path.is_dir() { path.to_path_buf() } else { path.parent().unwrap_or(Path::new(".")).to_path_buf() };
    let json_path = dir.join("density.json");
    let npy_path = dir.join("density.npy");
    let text = crate::input::read_text(&json_path, MAX_METADATA_BYTES)?;
    let meta: Metadata =
        serde_json::from_str(&text).map_err(|e| Error::Parse { path: json_path.clone(), message: e.to_string() })?;
    let ctx = json_path.display().to_string();
    let grid = meta.grid.to_grid(&ctx)?;
    grid.check_memory(1, memory_limit, &format!("reading {}", npy_path.display()))?;
    let file_len = std::fs::metadata(&npy_path).map_err(|e| Error::io(&npy_path, e))?.len();
    let data = grid.bytes_f64();
    // A .npy file is a header of at most a few KiB (64 KiB allowed) followed by the data.
    if file_len < data || file_len - data > 65536 + 16 {
        return Err(Error::Parse {
            path: npy_path,
            message: format!(
                "is {file_len} bytes, but the grid {:?} in density.json needs {data} bytes of f64 data plus a header",
                grid.shape()
            ),
        });
    }
    let values: ndarray::Array3<f64> = ndarray_npy::read_npy(&npy_path)
        .map_err(|e| Error::Parse { path: npy_path.clone(), message: format!("not a 3-D f64 .npy array: {e}") })?;
    if values.dim() != grid.shape() {
        return Err(Error::Parse {
            path: npy_path,
            message: format!("shape {:?} disagrees with the grid {:?} in density.json", values.dim(), grid.shape()),
        });
    }
    if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
        return Err(Error::Parse { path: npy_path, message: format!("holds a non-finite value {bad}") });
    }
    if !meta.log_factor.is_finite() {
        return Err(Error::invalid(ctx, "log_factor", format!("must be finite, got {}", meta.log_factor)));
    }
    Ok((Histogram { grid, values, log_factor: meta.log_factor, counts: None }, meta))
}

#[cfg(feature = "plots")]
/// Writes `xy.png` (the xy-marginal heatmap) and `theta.png` (the θ-marginal) into the set.
///
/// # Errors
/// As [`AtomicFiles::write_picture`].
pub fn write_pictures(files: &mut AtomicFiles, dir: &Path, hist: &Histogram, title: &str) -> Result<()> {
    let xy =
        crate::render::xy_heatmap(&hist.xy_marginal(), &hist.grid, hist.log_factor, &format!("{title}: xy-marginal"));
    files.write_picture(&dir.join("xy.png"), xy)?;
    let theta =
        crate::render::theta_plot(&hist.theta_marginal(), &hist.grid, hist.log_factor, &format!("{title}: θ-marginal"));
    files.write_picture(&dir.join("theta.png"), theta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_atomicity() {
        let dir = tempfile::tempdir().unwrap();
        let g = Grid { spacing: Spacing::default(), i0: -2, nx: 3, j0: 1, ny: 2 };
        let h = Histogram::from_counts(g, (0..g.len() as u64).collect());
        let meta = Metadata {
            grid: g.into(),
            configurations: Some("42".into()),
            log10_configurations: 42f64.log10(),
            method: "enumerate".into(),
            settings: serde_json::Value::Null,
            samples: None,
            noise_l1: None,
            noise_l1_xy: None,
            error_estimate: Some(ErrorEstimate::exact()),
            mass: h.mass(),
            log_factor: 0.0,
            seconds: 0.1,
            spec: "t".into(),
            tool_version: "0".into(),
        };
        {
            let mut files = AtomicFiles::new();
            write_density(&mut files, dir.path(), &h).unwrap();
            write_metadata(&mut files, dir.path(), &meta).unwrap();
            // Dropped without commit: nothing lands.
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let mut files = AtomicFiles::new();
        write_density(&mut files, dir.path(), &h).unwrap();
        write_metadata(&mut files, dir.path(), &meta).unwrap();
        files.commit().unwrap();
        let (back, m) = read_histogram(dir.path()).unwrap();
        assert_eq!(back.values, h.values);
        assert_eq!(m, meta);
    }
}
