//! Accuracy study of the Hermite–Fourier pipeline on the paper's example (Section 4): the
//! 4-module truss (w = 0.2, legs 4 states in [0.15, 0.25], 64 states a module) is fitted
//! exactly from its 16.7M frames, squared to 8 modules, and its bin averages on the paper grid
//! (Δx = Δy = 0.05, 50 angles) are compared with
//!
//! * the exact 4-module histogram (fit quality), and
//! * a seeded Monte Carlo histogram of the 8-module chain (pairs of uniformly drawn 4-module
//!   frames composed — exactly the 8-module distribution), for the convolution.
//!
//! `cargo run --release --example hermite_accuracy [-- samples_millions] [--scan]`
//! (`--scan`: scale multipliers 0.5–1.0 of the Auto rule for each N)
//! Prints one row per (N, scale rule): relative L1 of the xy-marginal and in 3-D.

use rayon::prelude::*;
use std::time::Instant;
use wsdensity::grid::{Grid, Spacing};
use wsdensity::hermite::{Scale, Series, Sizes, auto_scale, convolve};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::{Chain, Module, linspace};
use wsdensity::se2::Frame;

/// A scale rule: N ↦ L.
type ScaleRule = Box<dyn Fn(usize) -> f64>;

fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn histogram(grid: Grid, frames: impl Iterator<Item = Frame>) -> Vec<u64> {
    let mut c = vec![0u64; grid.len()];
    for f in frames {
        if let Some(i) = grid.locate(f.x, f.y, f.theta) {
            c[i] += 1;
        }
    }
    c
}

fn main() {
    let mut md = String::new();
    let mut out = |line: String| {
        println!("{line}");
        md.push_str(&line);
        md.push('\n');
    };
    let millions: usize = std::env::args().skip(1).find_map(|s| s.parse().ok()).unwrap_or(32);
    let legs = linspace(4, 0.15, 0.25);
    let module = Module::truss("vgt", 0.2, &legs, &legs, &legs, false).expect("paper truss");
    let chain4 = Chain::repeat(module.clone(), 4);
    let chain8 = Chain::repeat(module, 8);
    let frames = chain4.frames();
    let spacing = Spacing::default();
    let g4 = Grid::covering(spacing, &chain4.position_bounds(), 1);
    let g8 = Grid::covering(spacing, &chain8.position_bounds(), 1);
    let h4 = Histogram::from_counts(g4, histogram(g4, frames.iter().copied()));

    // Monte Carlo reference for 8 modules.
    let t = Instant::now();
    let samples = millions * 1_000_000;
    let per = 1_000_000;
    let half = |range: std::ops::Range<usize>| {
        range
            .into_par_iter()
            .map(|c| {
                let mut st = 0xDEAD_BEEF ^ (c as u64).wrapping_mul(0x2545_F491_4F6C_DD1D);
                let n = frames.len() as u64;
                histogram(
                    g8,
                    (0..per).map(|_| {
                        let a = frames[(splitmix(&mut st) % n) as usize];
                        let b = frames[(splitmix(&mut st) % n) as usize];
                        a.compose(&b)
                    }),
                )
            })
            .reduce(
                || vec![0u64; g8.len()],
                |mut a, b| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    a
                },
            )
    };
    let chunks = samples / per;
    let c1 = half(0..chunks / 2);
    let c2 = half(chunks / 2..chunks);
    // Noise floor of the full reference ≈ (relative L1 between the halves) / 2.
    let (ha, hb) = (Histogram::from_counts(g8, c1.clone()), Histogram::from_counts(g8, c2.clone()));
    let floor = (ha.relative_l1_xy(&hb) / 2.0, ha.relative_l1(&hb) / 2.0);
    let counts: Vec<u64> = c1.iter().zip(&c2).map(|(a, b)| a + b).collect();
    let mut h8 = Histogram::from_counts(g8, counts);
    h8.counts = None;
    h8.log_factor = (64f64.powi(8) / samples as f64).ln();
    out(format!(
        "Monte Carlo 8-module reference: {samples} samples in {:.1} s; grids {}×{}×50 (4 modules), {}×{}×50 (8)",
        t.elapsed().as_secs_f64(),
        g4.nx,
        g4.ny,
        g8.nx,
        g8.ny
    ));
    out(format!("Monte Carlo noise floor (relative L1): xy {:.4}, 3-D {:.4}", floor.0, floor.1));

    let r2: f64 = frames.iter().map(|f| f.x * f.x + f.y * f.y).sum::<f64>() / frames.len() as f64;
    let rmax = frames.iter().map(|f| f.x.hypot(f.y)).fold(0.0, f64::max);
    out(format!("E[x²+y²] (4 modules) = {r2:.5}, max |t| = {rmax:.5}"));
    out("| N | scale rule | L | fit 4 xy | fit 4 3-D | 8 full xy | 8 full 3-D | 8 cut-to-N xy | 8 cut 3-D | 8 proj-to-N xy | 8 proj 3-D | mass error 8 |"
        .to_string());
    out("|---|---|---|---|---|---|---|---|---|---|---|---|".to_string());
    let rules: Vec<(&str, ScaleRule)> = vec![
        ("paper L = 0.25", Box::new(|_| 0.25)),
        ("sqrt(E r²/N)", Box::new(move |n| (r2 / n as f64).sqrt())),
        ("0.8 · sqrt(E r²/N)", Box::new(move |n| 0.8 * (r2 / n as f64).sqrt())),
        ("0.9 · sqrt(E r²/N)", Box::new(move |n| 0.9 * (r2 / n as f64).sqrt())),
        ("max|t|/sqrt(2N)", Box::new(move |n| rmax / (2.0 * n as f64).sqrt())),
        ("1.2 · sqrt(E r²/N)", Box::new(move |n| 1.2 * (r2 / n as f64).sqrt())),
        ("sqrt(E r²/(2N))", Box::new(move |n| (r2 / (2 * n) as f64).sqrt())),
        ("sqrt(E r²/sqrt(N))", Box::new(move |n| (r2 / (n as f64).sqrt()).sqrt())),
    ];
    let scan = std::env::args().any(|a| a == "--scan");
    for n in [10usize, 14, 20] {
        let mut cases: Vec<(String, f64)> = rules.iter().map(|(name, rule)| (name.to_string(), rule(n))).collect();
        if scan {
            cases = [0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
                .iter()
                .map(|c| (format!("{c} · Auto"), c * (r2 / n as f64).sqrt()))
                .collect();
        } else if n != 10 {
            cases.retain(|(name, _)| !name.starts_with("1.2") && !name.contains("2N)") && !name.contains("sqrt(N)"));
        }
        for (name, l) in &cases {
            let l = *l;
            let s = Series::fit_frames(&frames, Sizes::cube(n), Scale::Fixed(l)).expect("fit");
            let b4 = s.bin_averages(&g4);
            let r = convolve(&s, &s);
            let cut = r.truncate(Sizes::cube(n));
            let b8 = r.bin_averages(&g8);
            let c8 = cut.bin_averages(&g8);
            // Projection onto N terms at the Auto scale of the 8-module series itself.
            let ([mx, my], cov) = (r.mean(), r.covariance());
            let l8 = auto_scale(cov[0][0] + cov[1][1] + mx * mx + my * my, Sizes::cube(n));
            let p8 = r.project(Sizes::cube(n), l8).bin_averages(&g8);
            let mass_err = (r.log_mass() - 8.0 * 64f64.ln()).exp() - 1.0;
            out(format!(
                "| {n} | {name} | {l:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {mass_err:+.2e} |",
                b4.relative_l1_xy(&h4),
                b4.relative_l1(&h4),
                b8.relative_l1_xy(&h8),
                b8.relative_l1(&h8),
                c8.relative_l1_xy(&h8),
                c8.relative_l1(&h8),
                p8.relative_l1_xy(&h8),
                p8.relative_l1(&h8),
            ));
        }
    }
    if !scan {
        let text = format!(
            "# Hermite–Fourier accuracy study\n\n`cargo run --release --example hermite_accuracy` \
             (examples/hermite_accuracy.rs): paper Section 4 truss, N×N×N terms fitted exactly from the \
             16,777,216 frames of 4 modules, squared (exact convolution) to 8 modules; bin averages on the \
             paper grid (Δx = Δy = 0.05, 50 angles) compared by relative L1 with the exact 4-module \
             histogram (\"fit 4\") and a seeded Monte Carlo histogram of 8 modules (\"8 full\": the \
             untruncated square, 3(N−1)+1 terms a position axis; \"8 cut-to-N\": truncated back to N, as \
             in the paper; \"8 proj-to-N\": projected onto N terms at the Auto scale of the 8-module series, \
             `Series::project`). Mass error: relative error of the squared series' mass against 64^8.\n\n```text\n{md}```\n"
        );
        std::fs::write("ACCURACY-hermite.md", text).expect("write ACCURACY-hermite.md");
    }
}
