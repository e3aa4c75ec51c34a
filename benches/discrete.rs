//! Timing and accuracy of the discrete convolution on the paper's example (Section 4): the
//! 4-module truss histogram convolved with itself gives the 8-module workspace, compared with a
//! seeded Monte Carlo reference (relative L1 of the xy-marginal and in 3-D). Writes
//! `docs/BENCHMARKS-discrete.md`.
//!
//! `cargo bench --bench discrete` (env: `WSD_SAMPLES`, default 1e9; `WSD_MAX_R`, default 4;
//! `WSD_NUMPY_REFINE`, the odd refinement factors the numpy baseline runs, default `1`;
//! `PYTHON`, the interpreter with numpy, default `python3`). With `WSD_SAMPLES` or `WSD_MAX_R`
//! set to other than the defaults the table is printed and the file left alone.
//!
//! When numpy is available, `benches/numpy/discrete_convolution.py` (our own bilinear bin-centre
//! convolution in numpy, one thread) runs in the same process and its result is held to the same
//! reference, and compared with the Rust bilinear row of the same R.

#[path = "../tests/common/mod.rs"]
mod common;

use common::build::paper_chain;
use common::frames::*;
use ndarray::Array3;
use std::fmt::Write;
use std::time::Instant;
use wsdensity::convolution::{Kernel, Options, coarsen, convolve_with_report};
use wsdensity::grid::{Grid, Spacing};
use wsdensity::histogram::Histogram;

fn env(name: &str, default: f64) -> f64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// One measured row.
struct Row {
    kernel: Kernel,
    r: usize,
    grid: (usize, usize, usize),
    t_bin: f64,
    t_conv: f64,
    l1_xy: f64,
    l1_3d: f64,
    mass_err: f64,
    clamped: f64,
    negative: f64,
}

/// The numpy baseline at refinement `r`: (binning s, convolution s, its histogram), or `None`
/// with a note on stderr.
fn numpy_run(r: usize, spacing: Spacing) -> Option<(f64, f64, Histogram)> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/numpy/discrete_convolution.py");
    let dir = tempfile::tempdir().expect("temporary directory");
    let out = std::process::Command::new(&python)
        .arg(script)
        .arg("--out")
        .arg(dir.path())
        .arg("--refine")
        .arg(r.to_string())
        .arg("--dx")
        .arg(spacing.dx.to_string())
        .arg("--angles")
        .arg(spacing.angles.to_string())
        .output()
        .ok()
        .filter(|o| o.status.success());
    let Some(out) = out else {
        eprintln!("numpy baseline skipped: `{python} {script}` failed (is numpy installed?)");
        return None;
    };
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    let values: Array3<f64> = ndarray_npy::read_npy(dir.path().join("density.npy")).ok()?;
    let (nx, ny, _) = values.dim();
    let grid = Grid::new(spacing, v["i0"].as_i64()?, nx, v["j0"].as_i64()?, ny).ok()?;
    let h = Histogram { grid, values, log_factor: 0.0, counts: None };
    Some((v["seconds_binning"].as_f64()?, v["seconds_convolution"].as_f64()?, h))
}

fn main() {
    let samples = env("WSD_SAMPLES", 1e9) as u64;
    let max_r = env("WSD_MAX_R", 4.0) as usize;
    let numpy_refine: Vec<usize> = std::env::var("WSD_NUMPY_REFINE")
        .unwrap_or_else(|_| "1".into())
        .split(',')
        .filter_map(|v| v.trim().parse().ok())
        .collect();
    let write_file = samples == 1_000_000_000 && max_r == 4;
    let spacing = Spacing::default();
    let threads = rayon::current_num_threads();
    println!("threads: {threads}");

    let t = Instant::now();
    let half = paper_frames(4, 2);
    let mut frames4 = Vec::with_capacity(half.len() * half.len());
    for a in &half {
        frames4.extend(half.iter().map(|b| a.compose(b)));
    }
    println!("4-module frames: {} in {:.2} s", frames4.len(), t.elapsed().as_secs_f64());

    let t = Instant::now();
    let grid8 = product_grid(&paper_chain(4, 8), spacing);
    let reference = sample_chain(&half, 4, samples, 0x5eed, grid8);
    let noise = xy_noise(&reference, samples);
    let t_ref = t.elapsed().as_secs_f64();
    println!(
        "Monte Carlo reference: {samples:.3e} samples in {t_ref:.1} s on a {}×{}×{} grid; expected own noise \
         (relative L1, xy) {:.3}%",
        grid8.nx,
        grid8.ny,
        grid8.n_theta(),
        100.0 * noise
    );

    let mut rows = Vec::new();
    let mut bilinear = Vec::new();
    for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
        for r in 1..=max_r {
            let fine = spacing.refined(r);
            let t = Instant::now();
            let h4 = bin_frames(&frames4, fine);
            let t_bin = t.elapsed().as_secs_f64();
            let opts = Options { kernel, ..Options::default() };
            // Best of up to 3 runs (the machine is shared), while a run takes under a second.
            let mut t_conv = f64::INFINITY;
            let mut result = None;
            for _ in 0..3 {
                let t = Instant::now();
                let (c, report) = convolve_with_report(&h4, &h4, &opts).expect("fits in memory");
                let c8 = coarsen(&c, r).expect("ratio divides Nθ");
                t_conv = t_conv.min(t.elapsed().as_secs_f64());
                result = Some((c, report, c8));
                if t_conv > 1.0 {
                    break;
                }
            }
            let (c, report, c8) = result.expect("ran once");
            let want = h4.mass() * h4.mass();
            let row = Row {
                kernel,
                r,
                grid: c.grid.shape(),
                t_bin,
                t_conv,
                l1_xy: c8.relative_l1_xy(&reference),
                l1_3d: c8.relative_l1(&reference),
                mass_err: c8.mass() / want - 1.0,
                clamped: report.clamped_mass,
                negative: c8.negative_value_mass() / c8.value_mass(),
            };
            println!("{}", table_row(&row));
            rows.push(row);
            if kernel == Kernel::Bilinear {
                bilinear.push((r, c8));
            }
        }
    }

    let mut numpy_rows = Vec::new();
    for &r in &numpy_refine {
        if let Some((t_bin, t_conv, h)) = numpy_run(r, spacing) {
            let ours = bilinear.iter().find(|b| b.0 == r).map(|b| h.relative_l1(&b.1));
            let row = format!(
                "| numpy bilinear (`benches/numpy/discrete_convolution.py`, 1 thread) | {r} | {t_bin:.3} | {t_conv:.3} | {:.3}% | {:.2}% | {} | {} |",
                100.0 * h.relative_l1_xy(&reference),
                100.0 * h.relative_l1(&reference),
                ours.map_or("–".into(), |d| format!("{d:.1e}")),
                ours.map_or("–".into(), |_| {
                    let rust = rows.iter().find(|x| x.kernel == Kernel::Bilinear && x.r == r).expect("row");
                    format!("{:.1}×", t_conv / rust.t_conv)
                }),
            );
            println!("{row}");
            numpy_rows.push(row);
        }
    }

    let md = document(&rows, &numpy_rows, samples, noise, grid8, threads);
    if write_file {
        std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/BENCHMARKS-discrete.md"), &md)
            .expect("write docs/BENCHMARKS-discrete.md");
        println!("wrote docs/BENCHMARKS-discrete.md");
    } else {
        println!("{md}");
    }
}

fn table_row(r: &Row) -> String {
    format!(
        "| {:?} | {} | {}×{}×{} | {:.3} | {:.3} | {:.3}% | {:.2}% | {:.1e} | {:.1e} | {:.1e} |",
        r.kernel,
        r.r,
        r.grid.0,
        r.grid.1,
        r.grid.2,
        r.t_bin,
        r.t_conv,
        100.0 * r.l1_xy,
        100.0 * r.l1_3d,
        r.mass_err,
        r.clamped,
        r.negative
    )
}

/// The whole of `docs/BENCHMARKS-discrete.md` from one run.
fn document(rows: &[Row], numpy_rows: &[String], samples: u64, noise: f64, grid8: Grid, threads: usize) -> String {
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into());
    let mut s = String::new();
    let w = &mut s;
    writeln!(w, "# Discrete convolution: the paper's 8-module workspace\n").unwrap();
    writeln!(
        w,
        "Written by `cargo bench --bench discrete` (`benches/discrete.rs`; env `WSD_SAMPLES`, default 1e9, \
         `WSD_MAX_R`, default 4, `WSD_NUMPY_REFINE`, default 1; the file is rewritten only at the defaults). \
         Machine: {} cores, rayon on {threads} threads, release profile; load average at the end of the run \
         {load} (the machine is shared, so times vary between runs).\n",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    )
    .unwrap();
    writeln!(
        w,
        "**Task** (paper, Section 4): the 4-module truss histogram (w = 0.2, legs 4 states in \
         [0.15, 0.25]; 16,777,216 frames, enumerated exactly in the bench helper \
         `tests/common/frames.rs`) convolved with itself gives the 8-module workspace \
         (4^24 ≈ 2.8·10^14 configurations), on the paper grid Δx = Δy = 0.05, Nθ = 50. \
         \"R\" = both histograms binned on `Spacing::refined(R)`, convolved there, then `coarsen`ed back \
         (odd R nest exactly; even R split the fine bins centred on coarse edges by linear \
         reconstruction).\n"
    )
    .unwrap();
    writeln!(
        w,
        "**Reference**: seeded Monte Carlo (seed 0x5eed), {samples:.1e} uniformly random configurations (4 random \
         2-module frames composed per sample), binned on the {}×{}×{} paper grid. Its own expected noise is \
         {:.3}% in relative L1 of the xy-marginal (Poisson, `sqrt(2/(πS))·Σ sqrt(p_b)`), and larger in 3-D \
         (Nθ times more bins), so xy figures near that are at the reference's noise floor.\n",
        grid8.nx,
        grid8.ny,
        grid8.n_theta(),
        100.0 * noise
    )
    .unwrap();
    writeln!(
        w,
        "Times: \"convolution s\" is `convolve` + `coarsen` (best of up to 3 runs while a run is under 1 s); \
         \"binning s\" is binning the 16.7M exact frames onto the (fine) grid, which the caller does once. \
         Mass error: `mass(ρ*ρ)/mass(ρ)² − 1`. Clamped: mass removed by the round-off clamp, relative. \
         Negative mass: relative mass in negative bins (only the moment-corrected kernel has negative \
         weights).\n"
    )
    .unwrap();
    writeln!(
        w,
        "| kernel | R | fine grid (output) | binning s | convolution s | rel. L1 xy | rel. L1 3-D | rel. mass err | clamped | negative mass |"
    )
    .unwrap();
    writeln!(w, "|---|---|---|---|---|---|---|---|---|---|").unwrap();
    for r in rows {
        writeln!(w, "{}", table_row(r)).unwrap();
    }
    writeln!(w, "\n## The numpy baseline, same run\n").unwrap();
    if numpy_rows.is_empty() {
        writeln!(w, "Not run: no `python3` (or `$PYTHON`) with numpy was found.").unwrap();
    } else {
        writeln!(
            w,
            "`benches/numpy/discrete_convolution.py`: our own numpy version of the bilinear bin-centre model \
             (rotated, splatted distal histogram per base angle, FFT products summed per result angle), on \
             one thread; binning includes only the histogram of its own enumerated frames. \"vs Rust\" is \
             the relative 3-D L1 distance from the Rust bilinear row of the same R (the same model computed \
             independently, so it should be at rounding level); \"time / Rust\" the ratio of convolution \
             times.\n"
        )
        .unwrap();
        writeln!(
            w,
            "| baseline | R | binning s | convolution s | rel. L1 xy | rel. L1 3-D | vs Rust (3-D) | time / Rust |"
        )
        .unwrap();
        writeln!(w, "|---|---|---|---|---|---|---|---|").unwrap();
        for r in numpy_rows {
            writeln!(w, "{r}").unwrap();
        }
    }
    writeln!(w, "\n## Against the targets\n").unwrap();
    writeln!(w, "The fastest row meeting each target (xy rel. L1 vs the reference, convolution time):\n").unwrap();
    writeln!(w, "| target | met by | measured |\n|---|---|---|").unwrap();
    for (err, time, label) in
        [(0.035, 0.05, "≤ 3.5% in ≤ 50 ms"), (0.01, 0.5, "≤ 1% in ≤ 0.5 s"), (0.003, 10.0, "≤ 0.3% in ≤ 10 s")]
    {
        let best =
            rows.iter().filter(|r| r.l1_xy <= err && r.t_conv <= time).min_by(|a, b| a.t_conv.total_cmp(&b.t_conv));
        let (by, measured) = match best {
            Some(r) => {
                (format!("{:?}, R = {}", r.kernel, r.r), format!("{:.2}% in {:.3} s", 100.0 * r.l1_xy, r.t_conv))
            }
            None => ("not met in this run".into(), "–".into()),
        };
        writeln!(w, "| {label} | {by} | {measured} |").unwrap();
    }
    let at = |k: Kernel, r: usize| rows.iter().find(|x| x.kernel == k && x.r == r);
    writeln!(w, "\n## Why the moment-corrected kernel wins\n").unwrap();
    writeln!(
        w,
        "The bin-centre model blurs the result, in the weak sense (Sheppard's correction), by the \
         variance `Δ²/12` per axis for each factor's position bins, `(Δθ·|u|)²/12` along the tangent for \
         the base factor's angle bins acting on the distal factor's lever `u`, and bilinear splatting \
         adds `Δ²/6` where a histogram bin holds `Δ²/12`. All are second order, so refinement pays \
         ~4× per halving but costs ~16× (Nθ² angle pairs × 4× the FFT area). `Kernel::MomentCorrected` \
         splats each product with a 3×3 stencil whose covariance cancels that excess and whose mean \
         undoes the radial shrink `(1 − Δθ²/24)` of the angle bins, at the same FFT cost."
    )
    .unwrap();
    if let (Some(b), Some(m)) = (at(Kernel::Bilinear, 1), at(Kernel::MomentCorrected, 1)) {
        writeln!(
            w,
            "In this run it is {:.1}× lower in xy error on the paper grid ({:.2}% → {:.2}%) and {:.1}× lower in 3-D \
             ({:.2}% → {:.2}%): in 3-D the remaining error is the correlation between the base factor's angle \
             error and the lever displacement it causes, which no xy kernel can undo.",
            b.l1_xy / m.l1_xy,
            100.0 * b.l1_xy,
            100.0 * m.l1_xy,
            b.l1_3d / m.l1_3d,
            100.0 * b.l1_3d,
            100.0 * m.l1_3d
        )
        .unwrap();
    }
    s
}
