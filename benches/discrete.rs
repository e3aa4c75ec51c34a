//! Timing and accuracy of the discrete convolution on the paper's example (Section 4): the
//! 4-module truss histogram convolved with itself gives the 8-module workspace, compared with a
//! seeded Monte Carlo reference (relative L1 of the xy-marginal).
//!
//! `cargo bench --bench discrete` (env: `WSD_SAMPLES`, default 1e9; `WSD_MAX_R`, default 4).

#[path = "../tests/common/mod.rs"]
mod common;

use common::build::paper_chain;
use common::frames::*;
use std::time::Instant;
use wsdensity::convolution::{Kernel, Options, coarsen, convolve_with_report};
use wsdensity::grid::Spacing;

fn env(name: &str, default: f64) -> f64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn main() {
    let samples = env("WSD_SAMPLES", 1e9) as u64;
    let max_r = env("WSD_MAX_R", 4.0) as usize;
    let spacing = Spacing::default();
    println!("threads: {}", rayon::current_num_threads());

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
    println!(
        "Monte Carlo reference: {samples:.3e} samples in {:.1} s on a {}×{}×{} grid; expected own noise \
         (relative L1, xy) {:.3}%",
        t.elapsed().as_secs_f64(),
        grid8.nx,
        grid8.ny,
        grid8.n_theta(),
        100.0 * noise
    );

    println!();
    println!(
        "| kernel | R | fine grid (output) | binning s | convolution s | rel. L1 xy | rel. L1 3-D | rel. mass err | clamped | negative mass |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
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
            println!(
                "| {kernel:?} | {r} | {}×{}×{} | {t_bin:.3} | {t_conv:.3} | {:.3}% | {:.2}% | {:.1e} | {:.1e} | {:.1e} |",
                c.grid.nx,
                c.grid.ny,
                c.grid.n_theta(),
                100.0 * c8.relative_l1_xy(&reference),
                100.0 * c8.relative_l1(&reference),
                c8.mass() / want - 1.0,
                report.clamped_mass,
                c8.negative_value_mass() / c8.value_mass(),
            );
        }
    }
}
