//! The discrete convolution against exact enumeration of small chains split in two.

mod common;

use common::build::paper_chain;
use common::frames::*;
use wsdensity::convolution::{Kernel, Options, coarsen, convolve};
use wsdensity::grid::Spacing;
use wsdensity::histogram::Histogram;
use wsdensity::se2::Frame;

/// A coarse grid on which the 4-module density is still resolved (Δθ = 15°).
const SPACING: Spacing = Spacing { dx: 0.05, dy: 0.05, angles: 24 };

fn opts(kernel: Kernel) -> Options {
    Options { kernel, ..Options::default() }
}

/// `lower * upper` computed on the `r`-times finer grid, coarsened back onto `spacing`.
fn refined_convolution(lower: &[Frame], upper: &[Frame], spacing: Spacing, r: usize, kernel: Kernel) -> Histogram {
    let fine = spacing.refined(r);
    let c = convolve(&bin_frames(lower, fine), &bin_frames(upper, fine), &opts(kernel)).unwrap();
    coarsen(&c, r).unwrap()
}

/// The 4-module paper truss split into two 2-module halves: the convolution of the halves'
/// histograms approaches the exact 4-module histogram as the grid is refined, at second order
/// (odd R nest exactly: R = 1 → 3 should cut the error ~9×; first order would give 3×).
#[test]
fn halves_converge_to_the_whole_at_second_order() {
    let half = paper_frames(4, 2);
    let whole = bin_products(&half, &half, product_grid(&paper_chain(4, 4), SPACING));
    let err: Vec<f64> = [1, 3]
        .iter()
        .map(|&r| {
            let c = refined_convolution(&half, &half, SPACING, r, Kernel::Bilinear);
            assert!((c.mass() / whole.mass() - 1.0).abs() < 1e-12);
            c.relative_l1_xy(&whole)
        })
        .collect();
    eprintln!("relative L1 (xy) R = 1, 3: {err:?}");
    assert!(err[0] < 0.1, "{err:?}");
    assert!(err[0] / err[1] > 6.0, "not second order: {err:?}");
    // Even R: the fine bins on coarse edges are split by linear reconstruction.
    let e2 = refined_convolution(&half, &half, SPACING, 2, Kernel::Bilinear).relative_l1_xy(&whole);
    eprintln!("R = 2: {e2}");
    assert!(e2 < 0.35 * err[0], "R = 2: {e2} vs R = 1: {}", err[0]);
}

/// The moment-corrected splat buys accuracy at no cost: at R = 1 it beats bilinear splatting
/// clearly, and still converges under refinement.
#[test]
fn moment_corrected_kernel_beats_bilinear() {
    let half = paper_frames(4, 2);
    let whole = bin_products(&half, &half, product_grid(&paper_chain(4, 4), SPACING));
    let bl = refined_convolution(&half, &half, SPACING, 1, Kernel::Bilinear).relative_l1_xy(&whole);
    let mc1 = refined_convolution(&half, &half, SPACING, 1, Kernel::MomentCorrected);
    let mc3 = refined_convolution(&half, &half, SPACING, 3, Kernel::MomentCorrected);
    let (e1, e3) = (mc1.relative_l1_xy(&whole), mc3.relative_l1_xy(&whole));
    let bl3 = refined_convolution(&half, &half, SPACING, 1, Kernel::Bilinear).relative_l1(&whole);
    let mc3d = mc1.relative_l1(&whole);
    eprintln!("bilinear R=1 {bl:.4}, moment-corrected R=1 {e1:.4}, R=3 {e3:.4}; 3-D: {bl3:.4} vs {mc3d:.4}");
    assert!(mc3d < bl3, "3-D: {mc3d} vs {bl3}");
    assert!(e1 < 0.6 * bl, "{e1} vs {bl}");
    assert!(e3 < 0.6 * e1, "{e3} vs {e1}");
    assert!((mc1.mass() / whole.mass() - 1.0).abs() < 1e-12);
    // Its negative lobes are small: discretisation error at the boundary.
    assert!(mc1.negative_value_mass() / mc1.mass() < 2e-3);
}

/// (a*b)*c = a*(b*c) up to discretisation, and the gap closes under refinement.
#[test]
fn associativity_closes_under_refinement() {
    let a = paper_frames(4, 2);
    let b = paper_frames(4, 1);
    let c = paper_frames(3, 1);
    let gap: Vec<f64> = [1usize, 3]
        .iter()
        .map(|&r| {
            let fine = SPACING.refined(r);
            let (ha, hb, hc) = (bin_frames(&a, fine), bin_frames(&b, fine), bin_frames(&c, fine));
            let o = Options::default();
            let left = convolve(&convolve(&ha, &hb, &o).unwrap(), &hc, &o).unwrap();
            let right = convolve(&ha, &convolve(&hb, &hc, &o).unwrap(), &o).unwrap();
            assert!((left.log_mass() - right.log_mass()).abs() < 1e-12);
            coarsen(&left, r).unwrap().relative_l1(&coarsen(&right, r).unwrap())
        })
        .collect();
    eprintln!("associativity gap (3-D) R = 1, 3: {gap:?}");
    assert!(gap[0] > 1e-6, "suspiciously exact: {gap:?}");
    assert!(gap[0] < 0.1 && gap[1] < gap[0] / 3.0, "{gap:?}");
}
