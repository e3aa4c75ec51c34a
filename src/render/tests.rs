//! Tests of the pictures: sizes, bins where they belong, degenerate and bad inputs.

use super::*;
use crate::grid::Spacing;
use std::path::Path;

/// Stores a rendered picture at `path` as every result does ([`crate::output::AtomicFiles`]).
fn save(path: &Path, png: Result<Vec<u8>>) -> Result<()> {
    let mut files = crate::output::AtomicFiles::new();
    files.write_picture(path, png)?;
    files.commit()
}
use ndarray::{Array3, Axis};

/// Width and height from a PNG file's IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).expect("picture written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG: {}", path.display());
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
    (be(16), be(20))
}

/// Where pictures go: `$WSDENSITY_KEEP_PICTURES` if set (to look at them), else a temp dir.
fn out_dir() -> (Option<tempfile::TempDir>, PathBuf) {
    match std::env::var_os("WSDENSITY_KEEP_PICTURES") {
        Some(d) => {
            std::fs::create_dir_all(&d).unwrap();
            (None, PathBuf::from(d))
        }
        None => {
            let t = tempfile::tempdir().unwrap();
            let p = t.path().to_path_buf();
            (Some(t), p)
        }
    }
}

fn paper_grid(i0: i64, nx: usize, j0: i64, ny: usize) -> Grid {
    Grid { spacing: Spacing::default(), i0, nx, j0, ny }
}

/// A crescent-shaped density on a 40×30×50 grid (Δx = 0.05): an arc of radius 0.75 about
/// (−0.025, −0.05), denser at the top, orientations near the arc's tangent; total mass 4^12.
/// With `ripple`, a small negative ripple around it, like a truncated series.
fn crescent(ripple: bool) -> (Array3<f64>, Grid) {
    let grid = paper_grid(-20, 40, -6, 30);
    let mut v = Array3::<f64>::zeros(grid.shape());
    for ((i, j, k), val) in v.indexed_iter_mut() {
        let (x, y, t) = (grid.x_centre(i), grid.y_centre(j), grid.theta_centre(k));
        let (dx, dy) = (x + 0.025, y + 0.05);
        let r = (dx * dx + dy * dy).sqrt();
        let phi = dy.atan2(dx);
        let along = if (0.25..PI - 0.25).contains(&phi) {
            1.0
        } else {
            (-((phi - PI / 2.0).abs() - (PI / 2.0 - 0.25)).powi(2) / 0.02).exp()
        };
        let radial = (-(r - 0.75).powi(2) / (2.0 * 0.07f64.powi(2))).exp();
        let tangent = phi - PI / 2.0;
        let orient = ((t - tangent).cos() - 1.0).exp() * 4.0;
        let mut d = along * radial * orient * (1.0 + 1.5 * phi.sin().max(0.0));
        if d < 2e-3 {
            d = 0.0; // outside the workspace
        }
        if ripple && d == 0.0 && r < 1.0 {
            d -= 0.03 * (r * 14.0).sin().max(0.0) * (1.0 - r);
        }
        *val = d;
    }
    let mass = v.sum() * grid.bin_volume();
    v.mapv_inplace(|d| d * 16_777_216.0 / mass);
    (v, grid)
}

fn xy_of(v: &Array3<f64>, grid: &Grid) -> Array2<f64> {
    v.sum_axis(Axis(2)) * grid.spacing.dtheta()
}

fn assert_png(path: &Path, w: std::ops::RangeInclusive<u32>, h: std::ops::RangeInclusive<u32>) {
    let (pw, ph) = png_size(path);
    assert!(w.contains(&pw) && h.contains(&ph), "{}: {pw}×{ph}, expected {w:?} × {h:?}", path.display());
    let dir = path.parent().unwrap();
    let left: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .map(|e| e.file_name())
        .collect();
    assert!(left.is_empty(), "temporary files left behind: {left:?}");
}

#[test]
fn heatmap_of_a_crescent() {
    let (_keep, dir) = out_dir();
    let (v, grid) = crescent(false);
    let p = dir.join("crescent_xy.png");
    save(&p, xy_heatmap(&xy_of(&v, &grid), &grid, 0.0, "Crescent (synthetic), 4¹² frames")).unwrap();
    assert_png(&p, 800..=1000, 500..=800);
    // The same density carried as values · e^λ with λ large enough to overflow f64.
    let p = dir.join("crescent_xy_huge.png");
    save(&p, xy_heatmap(&xy_of(&v, &grid), &grid, 1200.0, "Crescent × e¹²⁰⁰")).unwrap();
    assert_png(&p, 800..=1000, 500..=800);
    let p = dir.join("crescent_xy_ripple.png");
    let (v, grid) = crescent(true);
    save(&p, xy_heatmap(&xy_of(&v, &grid), &grid, 0.0, "Crescent with negative ripples")).unwrap();
    assert_png(&p, 800..=1000, 500..=800);
}

#[test]
fn theta_of_a_crescent() {
    let (_keep, dir) = out_dir();
    let (v, grid) = crescent(false);
    let theta = v.sum_axis(Axis(0)).sum_axis(Axis(0)) * (grid.spacing.dx * grid.spacing.dy);
    let p = dir.join("crescent_theta.png");
    save(&p, theta_plot(&theta, &grid, 0.0, "Crescent (synthetic): θ-marginal")).unwrap();
    assert_png(&p, 800..=1000, 400..=700);
}

#[test]
fn panels_of_crescents() {
    let (_keep, dir) = out_dir();
    let (a, grid) = crescent(false);
    let (b, _) = crescent(true);
    let small = paper_grid(-10, 20, 0, 20);
    let c = Array2::from_shape_fn((20, 20), |(i, j)| if (i + j) % 5 == 0 { 1e6 } else { 0.0 });
    let panels = vec![
        ("exact enumeration".to_string(), xy_of(&a, &grid), grid, 0.0),
        ("Hermite–Fourier".to_string(), xy_of(&b, &grid), grid, 0.0),
        ("a smaller grid".to_string(), c, small, 0.0),
    ];
    let p = dir.join("panels3.png");
    save(&p, side_by_side(&panels, "Three methods, one colour scale")).unwrap();
    assert_png(&p, 800..=1000, 300..=800);
    let mut four = panels.clone();
    four.push(("all zero".to_string(), Array2::zeros((1, 1)), paper_grid(0, 1, 0, 1), 0.0));
    let p = dir.join("panels4.png");
    save(&p, side_by_side(&four, "Four panels")).unwrap();
    assert_png(&p, 700..=1000, 500..=1200);
}

#[test]
fn bins_land_where_they_belong() {
    let dir = tempfile::tempdir().unwrap();
    let grid = paper_grid(-2, 5, -2, 5); // x, y ∈ [−0.125, 0.125]: 640 px, 128 px a bin
    let mut xy = Array2::zeros((5, 5));
    xy[[2, 2]] = 4.0; // centre
    xy[[4, 0]] = 1.0; // bottom right (y grows upwards)
    xy[[0, 4]] = -1.0; // top left, negative
    let p = dir.path().join("bins.png");
    save(&p, xy_heatmap(&xy, &grid, 0.0, "bins")).unwrap();
    let img = image::open(&p).unwrap().to_rgb8();
    let at = |x: u32, y: u32| img.get_pixel(Y_AREA + x, TITLE_H + y).0;
    let white = [255, 255, 255];
    assert_ne!(at(320, 320), white, "centre bin");
    assert_eq!(at(320 + 100, 320), white, "right of the centre bin");
    assert_ne!(at(640 - 30, 640 - 30), white, "bottom right bin");
    assert_eq!(at(30, 640 - 30), white, "bottom left bin");
    let [r, g, _] = at(30, 30);
    assert!(r as i32 > g as i32 + 60, "top left bin should be red, got {:?}", at(30, 30));
    let (r, g, b) = ViridisRGB::get_color(0.0).rgb();
    assert_eq!(at(320, 320), [r, g, b], "the densest bin is darkest");
}

#[test]
fn degenerate_inputs_do_not_panic() {
    let (_keep, dir) = out_dir();
    let cases: Vec<(&str, Grid)> = vec![
        ("single", paper_grid(0, 1, 0, 1)),
        ("column", paper_grid(3, 1, -4, 60)),
        ("row", paper_grid(-50, 200, 0, 1)),
        ("empty", paper_grid(0, 0, 0, 0)),
    ];
    for (name, grid) in cases {
        for fill in [0.0, 2.5, -1.0] {
            let xy = Array2::from_elem((grid.nx, grid.ny), fill);
            let p = dir.join(format!("degenerate_{name}_{fill}.png"));
            save(&p, xy_heatmap(&xy, &grid, 0.0, name)).unwrap();
            let (w, h) = png_size(&p);
            assert!((300..=1000).contains(&w) && (200..=1000).contains(&h), "{name}: {w}×{h}");
            save(&p, side_by_side(&[(name.to_string(), xy, grid, 0.0)], name)).unwrap();
            png_size(&p);
        }
    }
    let many: Vec<_> =
        (0..150).map(|k| (format!("{k}"), Array2::from_elem((1, 1), k as f64), paper_grid(k, 1, 0, 1), 0.0)).collect();
    let p = dir.join("degenerate_many_panels.png");
    save(&p, side_by_side(&many, "150 panels")).unwrap();
    png_size(&p);
    for n_theta in [1, 2, 7] {
        let grid = Grid { spacing: Spacing { dx: 0.05, dy: 0.05, angles: n_theta }, ..paper_grid(0, 1, 0, 1) };
        for (case, fill) in [0.0, 1e-300, -3.0].into_iter().enumerate() {
            let p = dir.join(format!("degenerate_theta_{n_theta}_{case}.png"));
            save(&p, theta_plot(&Array1::from_elem(n_theta, fill), &grid, 0.0, "θ")).unwrap();
            assert_png(&p, 800..=1000, 400..=700);
        }
    }
}

#[test]
fn bad_values_and_paths_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let grid = paper_grid(0, 2, 0, 2);
    let mut xy = Array2::ones((2, 2));
    let missing = dir.path().join("no/such/dir/x.png");
    let e = save(&missing, xy_heatmap(&xy, &grid, 0.0, "t")).unwrap_err();
    assert!(matches!(&e, Error::Io { path, .. } if path == &missing), "{e}");
    assert!(e.to_string().contains("x.png"));
    let p = dir.path().join("nan.png");
    xy[[1, 0]] = f64::NAN;
    let e = save(&p, xy_heatmap(&xy, &grid, 0.0, "t")).unwrap_err();
    assert!(matches!(&e, Error::Render { path, .. } if path == &p), "{e}");
    assert!(e.to_string().contains("bin (1, 0)"), "{e}");
    assert!(!p.exists());
    let e = save(&p, xy_heatmap(&Array2::ones((2, 2)), &grid, f64::INFINITY, "t")).unwrap_err();
    assert!(matches!(e, Error::Render { .. }), "{e}");
    let e = save(&p, side_by_side(&[], "t")).unwrap_err();
    assert!(matches!(e, Error::Render { .. }), "{e}");
    // Writing over an existing picture replaces it.
    save(&p, xy_heatmap(&Array2::ones((2, 2)), &grid, 0.0, "t")).unwrap();
    save(&p, xy_heatmap(&Array2::zeros((2, 2)), &grid, 0.0, "t")).unwrap();
    png_size(&p);
}

#[test]
#[should_panic(expected = "expected an xy-marginal of shape")]
fn wrong_shape_panics() {
    let _ = xy_heatmap(&Array2::ones((3, 2)), &paper_grid(0, 2, 0, 2), 0.0, "t");
}

#[test]
fn ticks_and_labels() {
    let (t, d) = nice_ticks(-1.025, 0.975, 5);
    assert_eq!(d, 1);
    assert_eq!(t, vec![-1.0, -0.5, 0.0, 0.5]);
    assert_eq!(format_tick(-0.0, 1), "0.0");
    assert_eq!(format_tick(-0.001, 1), "0.0");
    assert_eq!(format_tick(-0.5, 1), "−0.5");
    assert_eq!(angle_label(-PI), "−π");
    assert_eq!(with_exponent("a", -3), "a  × 10⁻³");
    let big = Array2::from_elem((1, 1), 2.0);
    let (shown, p) = display_values(&[(&big, 1000.0)], ARTEFACT_RATIO);
    assert_eq!(p, 434); // 2·e^1000 ≈ 3.9·10^434
    assert!((shown[0][[0, 0]] - 3.94).abs() < 0.01);
}

#[test]
fn artefact_negatives_are_empty_and_ripples_are_drawn() {
    let mut v = Array2::from_elem((4, 1), 0.0);
    v[[0, 0]] = 1.0;
    v[[1, 0]] = -1e-9; // the kernel's artefact
    v[[2, 0]] = 5e-10; // smaller than the artefact: indistinguishable from zero
    v[[3, 0]] = 2e-9; // larger: drawn
    assert_eq!(negligible_floor(&v, ARTEFACT_RATIO), 1e-9);
    let (shown, _) = display_values(&[(&v, 0.0)], ARTEFACT_RATIO);
    let col = shown[0].column(0).to_vec();
    assert_eq!((col[1], col[2]), (0.0, 0.0), "{col:?}");
    assert!((col[0] - 1.0).abs() < 1e-12 && (col[3] / 2e-9 - 1.0).abs() < 1e-9, "{col:?}");
    v[[1, 0]] = -1e-3; // a series' ripple: a feature, every nonzero value drawn
    assert_eq!(negligible_floor(&v, ARTEFACT_RATIO), 0.0);
    let (shown, _) = display_values(&[(&v, 0.0)], ARTEFACT_RATIO);
    assert!(shown[0].iter().filter(|x| **x != 0.0).count() == 4);
    // Counts are never negative: nothing is dropped, however small.
    let counts = Array2::from_shape_vec((2, 1), vec![1e15, 1.0]).unwrap();
    assert_eq!(negligible_floor(&counts, ARTEFACT_RATIO), 0.0);
}

/// The ratio is the method's: a −5·10⁻⁵ value is a feature for the planar bound and an artefact
/// for a bound of 10⁻³ (the spatial convolution's).
#[test]
fn the_artefact_ratio_is_the_callers() {
    let v = Array2::from_shape_vec((3, 1), vec![1.0, -5e-5, 3e-5]).unwrap();
    assert_eq!(negligible_floor(&v, ARTEFACT_RATIO), 0.0);
    assert_eq!(negligible_floor(&v, 1e-3), 5e-5);
    let (shown, _) = display_values(&[(&v, 0.0)], 1e-3);
    assert_eq!(shown[0].column(0).to_vec(), vec![1.0, 0.0, 0.0]);
}

/// The picture's right and bottom edges stay white: no label or colour bar runs off it, for
/// tick labels of every magnitude.
#[test]
fn nothing_is_cut_off() {
    let (_keep, dir) = out_dir();
    for (name, ripple_scale) in [("small", 1e-5), ("tiny", 2e-6), ("large", 0.3)] {
        let (mut v, grid) = crescent(true);
        let peak = v.iter().fold(0.0f64, |m, x| m.max(*x));
        let lo = v.iter().fold(0.0f64, |m, x| m.min(*x));
        v.mapv_inplace(|x| if x < 0.0 { x / lo * -ripple_scale * peak } else { x });
        let p = dir.join(format!("crescent_ripple_{name}.png"));
        save(&p, xy_heatmap(&xy_of(&v, &grid), &grid, 30.0, &format!("ripples {ripple_scale:e} of the peak"))).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        let (w, h) = img.dimensions();
        for y in 0..h {
            for x in w - 3..w {
                assert_eq!(img.get_pixel(x, y).0, [255, 255, 255], "{name}: pixel ({x}, {y}) at the right edge");
            }
        }
        for x in 0..w {
            assert_eq!(img.get_pixel(x, h - 1).0, [255, 255, 255], "{name}: pixel ({x}, {}) at the bottom", h - 1);
        }
    }
}

#[test]
fn value_ticks_stay_short() {
    assert_eq!(format_value_tick(-0.00000004, 8), "−4·10⁻⁸");
    assert_eq!(format_value_tick(-0.000025, 6), "−2.5·10⁻⁵");
    assert_eq!(format_value_tick(0.25, 2), "0.25");
    assert_eq!(format_value_tick(0.0, 9), "0.000");
}
