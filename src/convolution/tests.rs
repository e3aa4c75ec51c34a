//! The FFT path against its slow twin, mass, round-off and exact delta cases.

use super::discrete::{PairPath, clamp_round_off, convolve_raw_paths};
use super::*;
use crate::grid::Spacing;
use crate::histogram::{Histogram, relative_l1};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A seeded random histogram: about `fill` of the bins non-zero, values in `[0, 1)`.
fn random_histogram(grid: Grid, fill: f64, seed: u64) -> Histogram {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut h = Histogram::zeros(grid);
    for v in h.values.iter_mut() {
        if rng.random::<f64>() < fill {
            *v = rng.random::<f64>();
        }
    }
    h
}

fn grid(dx: f64, dy: f64, angles: usize, i0: i64, nx: usize, j0: i64, ny: usize) -> Grid {
    Grid { spacing: Spacing { dx, dy, angles }, i0, nx, j0, ny }
}

/// The shared check: FFT result = direct double loop (relative L1 and bin by bin), the
/// round-off bound holds, the clamp removes only round-off, and mass multiplies.
/// Every pair path ([`PairPath`]) is checked; the returned worst ratio is the FFT path's.
fn check_against_direct(a: &Histogram, b: &Histogram, kernel: Kernel) -> f64 {
    let mut worst_fft = 0.0;
    for path in [PairPath::Fft, PairPath::Direct, PairPath::Auto] {
        let w = check_path_against_direct(a, b, kernel, path);
        if path == PairPath::Fft {
            worst_fft = w;
        }
    }
    worst_fft
}

fn check_path_against_direct(a: &Histogram, b: &Histogram, kernel: Kernel, path: PairPath) -> f64 {
    let opts = Options { kernel, ..Options::default() };
    let direct = convolve_direct(a, b, kernel).unwrap();
    let (raw, tau) = convolve_raw_paths(a, b, 1, &opts, path).unwrap();
    assert_eq!(raw.grid, direct.grid);
    // Pairs summed in space carry only the summation order's round-off.
    let scale = direct.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut worst = 0.0f64;
    for ((idx, r), d) in raw.values.indexed_iter().zip(direct.values.iter()) {
        let err = (r - d).abs();
        let bound = tau[idx.2] + 1e-13 * scale;
        assert!(err <= bound, "{path:?}, bin {idx:?}: |fast − direct| = {err:e} exceeds the bound {bound:e}");
        worst = worst.max(err / bound);
    }
    let mut clamped = raw.clone();
    let report = clamp_round_off(&mut clamped, &tau);
    assert!(report.clamped_mass < 1e-13, "{report:?}");
    let rel = relative_l1(clamped.values.view().into_dyn(), direct.values.view().into_dyn());
    assert!(rel < 1e-10, "relative L1 {rel:e}");
    let want = a.mass() * b.mass();
    assert!((clamped.mass() / want - 1.0).abs() < 1e-12, "mass {} vs {want}", clamped.mass());
    assert!((direct.mass() / want - 1.0).abs() < 1e-12, "direct mass {} vs {want}", direct.mass());
    if kernel == Kernel::Bilinear {
        assert_eq!(clamped.negative_value_mass(), 0.0);
    }
    worst
}

#[test]
fn fft_matches_direct_on_random_histograms() {
    let cases = [
        (grid(0.05, 0.05, 1, -3, 5, 2, 4), grid(0.05, 0.05, 1, 0, 3, -2, 6)),
        (grid(0.05, 0.05, 4, -3, 5, -7, 4), grid(0.05, 0.05, 4, -4, 7, 1, 3)),
        (grid(0.1, 0.07, 7, 2, 6, -1, 9), grid(0.1, 0.07, 7, -5, 4, -6, 5)),
        (grid(0.05, 0.05, 12, -10, 3, 0, 11), grid(0.05, 0.05, 12, -2, 9, -9, 4)),
    ];
    let mut worst = 0.0f64;
    for (n, (ga, gb)) in cases.iter().enumerate() {
        let a = random_histogram(*ga, 0.6, 10 + n as u64);
        let b = random_histogram(*gb, 0.4, 20 + n as u64);
        for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
            worst = worst.max(check_against_direct(&a, &b, kernel));
        }
    }
    // The bound is a bound, but not a wildly loose one.
    assert!(worst > 1e-4, "round-off bound looser than expected: worst error/bound = {worst:e}");
}

#[test]
fn mismatched_spacings_are_refused() {
    let a = random_histogram(grid(0.05, 0.05, 8, 0, 3, 0, 3), 1.0, 1);
    for g in [grid(0.04, 0.05, 8, 0, 3, 0, 3), grid(0.05, 0.06, 8, 0, 3, 0, 3), grid(0.05, 0.05, 9, 0, 3, 0, 3)] {
        let b = random_histogram(g, 1.0, 2);
        let e = convolve(&a, &b, &Options::default()).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, crate::Error::Mismatch(_)), "{msg}");
        assert!(msg.contains("Δx = 0.05") && msg.contains(&format!("Nθ = {}", g.spacing.angles)), "{msg}");
    }
}

#[test]
fn memory_limit_is_enforced() {
    let a = random_histogram(grid(0.05, 0.05, 8, 0, 10, 0, 10), 1.0, 1);
    let opts = Options { memory_limit: 1 << 16, ..Options::default() };
    assert!(matches!(convolve(&a, &a, &opts), Err(crate::Error::TooMuchMemory { .. })));
    assert!(matches!(power(&a, 5, &opts), Err(crate::Error::TooMuchMemory { .. })));
}

/// `normalised` moves a positive finite sum into the log factor and leaves any other
/// density as it is (cargo-mutants `chains.rs:15`: `>=` divided an empty density by 0, `||`
/// a negative or infinite one by its sum, and no test had such a density).
#[test]
fn normalised_leaves_densities_without_a_positive_finite_sum_alone() {
    let mut h = random_histogram(grid(0.05, 0.05, 4, 0, 3, 0, 2), 1.0, 9);
    h.log_factor = 2.0;
    let s = h.values.sum();
    let n = super::chains::normalised(&h);
    assert!((n.values.sum() - 1.0).abs() < 1e-12 && (n.log_factor - 2.0 - s.ln()).abs() < 1e-12);
    let zero = Histogram::zeros(h.grid);
    let mut negative = h.clone();
    negative.values.mapv_inplace(|v| -v);
    let mut infinite = h.clone();
    infinite.values[[1, 1, 1]] = f64::INFINITY;
    for d in [zero, negative, infinite] {
        let n = super::chains::normalised(&d);
        assert!(n.values == d.values && n.log_factor == d.log_factor, "{:?} → {:?}", d.values, n.values);
    }
}

/// Pairs summed in space and pairs by FFT landing in one output angle are added
/// (cargo-mutants `discrete.rs:403:61`: the space sums subtracted or multiplied in a mixed
/// output angle passed, because no test had one): a dense slice of ρ1 goes by FFT and a
/// one-bin slice in space under [`PairPath::Auto`], and both reach output angle 1.
#[test]
fn auto_path_adds_space_and_fft_pairs_in_one_output_angle() {
    let mut a = random_histogram(grid(0.05, 0.05, 2, 0, 12, 0, 12), 1.0, 3);
    a.values.slice_mut(ndarray::s![.., .., 1]).fill(0.0);
    a.values[[5, 7, 1]] = 2.0;
    let b = random_histogram(grid(0.05, 0.05, 2, -2, 5, 1, 5), 1.0, 4);
    check_path_against_direct(&a, &b, Kernel::Bilinear, PairPath::Auto);
}

/// The FFT path's round-off bound for one output angle is `8ε·log2(Px·Py)·V` times the sum over
/// pairs of `‖ρ1 slice‖₂·‖splat‖₂`: worked out by hand for a delta against two bins of
/// ρ2 on different rows, each on a lattice point (so its splat is the bin's value at one point).
/// cargo-mutants `discrete.rs:677:62`, `679:64` (the splat's norm: rows past the first, squares)
/// loosened the bound without any test failing, since the tests check only that it holds.
#[test]
fn fft_round_off_bound_is_the_documented_product_of_norms() {
    let sp = Spacing { dx: 0.05, dy: 0.05, angles: 4 };
    let a = delta(sp, 0, 0, 0);
    let mut b = Histogram::zeros(Grid { spacing: sp, i0: 0, nx: 3, j0: 0, ny: 2 });
    b.values[[0, 0, 1]] = 2.0;
    b.values[[2, 1, 1]] = 3.0;
    let (raw, tau) = convolve_raw_paths(&a, &b, 1, &Options::default(), PairPath::Fft).unwrap();
    let (px, py) = (super::discrete::smooth(raw.grid.nx), super::discrete::smooth(raw.grid.ny));
    let c = 8.0 * f64::EPSILON * ((px * py) as f64).log2() * raw.grid.bin_volume();
    let want = c * a.values[[0, 0, 0]] * 13f64.sqrt();
    assert_eq!(tau.len(), 4);
    assert!((tau[1] / want - 1.0).abs() < 1e-12, "τ {tau:?} against {want:e}");
    assert!(tau[0] == 0.0 && tau[2] == 0.0 && tau[3] == 0.0, "{tau:?}");
}

/// The FFT path's memory estimate is the documented sum — one spectrum of `(Py/2 + 1)·Px`
/// complex values per angle of ρ1 and two per worker, and two output arrays — and its limit is
/// inclusive, with the refusal reporting both in MiB (cargo-mutants: 23 mutants of
/// `memory_needed_angles` and of the refusal in `convolve_raw_paths` passed every test).
#[test]
fn memory_estimate_is_the_documented_sum_and_its_limit_is_inclusive() {
    use super::discrete::{memory_needed, memory_needed_angles};
    // 40 × 30 × 8: 5-smooth already, Px = 40, Py/2 + 1 = 16.
    let g = grid(0.05, 0.05, 8, 0, 40, 0, 30);
    assert_eq!(memory_needed_angles(&g, 2, 8), (8 + 2 * 2) * 40 * 16 * 16 + 2 * (40 * 30 * 8 * 8));
    assert_eq!(memory_needed_angles(&g, 1, 4), (8 + 2) * 40 * 16 * 16 + 2 * (40 * 30 * 4 * 8));
    assert_eq!(memory_needed(&g, 3), memory_needed_angles(&g, 3, 8));
    // 41 × 31 × 6: Px = 45, Py = 32, Py/2 + 1 = 17.
    let g = grid(0.05, 0.05, 6, 0, 41, 0, 31);
    assert_eq!(memory_needed(&g, 1), (6 + 2) * 45 * 17 * 16 + 2 * (41 * 31 * 6 * 8));
    let a = random_histogram(grid(0.05, 0.05, 8, 0, 10, 0, 10), 1.0, 1);
    let out = output_grid(&a.grid, &a.grid, Kernel::Bilinear).unwrap();
    let need = memory_needed(&out, 1);
    let at = |memory_limit| convolve(&a, &a, &Options { memory_limit, threads: 1, ..Options::default() });
    assert!(at(need).is_ok(), "a limit of exactly the estimate is enough");
    match at(need - 1) {
        Err(crate::Error::TooMuchMemory { needed_mib, limit_mib, .. }) => {
            assert_eq!((needed_mib, limit_mib), (need as f64 / 1048576.0, (need - 1) as f64 / 1048576.0));
        }
        other => panic!("expected TooMuchMemory, got {other:?}"),
    }
}

/// The memory estimate counts one FFT worker per thread of the pool the convolution runs in
/// (`threads: 0`) or per thread asked for, and the refusal names that count (cargo-mutants
/// `discrete.rs:601:32`: `threads == 0` made `!=` estimated one worker in a two-thread pool).
#[test]
fn memory_refusal_names_the_fft_workers_it_counted() {
    let a = random_histogram(grid(0.05, 0.05, 8, 0, 10, 0, 10), 1.0, 1);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    for (threads, want) in [(0, "(2 FFT workers)"), (1, "(1 FFT workers)"), (2, "(2 FFT workers)")] {
        let opts = Options { memory_limit: 1 << 16, threads, ..Options::default() };
        let msg = pool.install(|| convolve(&a, &a, &opts)).unwrap_err().to_string();
        assert!(msg.contains(want), "threads {threads}: {msg}");
    }
}

/// A histogram with one frame at bin `(i, j, k)` (mass 1).
fn delta(spacing: Spacing, i: i64, j: i64, k: usize) -> Histogram {
    let g = Grid { spacing, i0: i, nx: 1, j0: j, ny: 1 };
    let mut h = Histogram::zeros(g);
    h.values[[0, 0, k]] = 1.0 / g.bin_volume();
    h
}

#[test]
fn delta_moves_a_histogram_by_the_group_law() {
    let sp = Spacing { dx: 0.05, dy: 0.05, angles: 12 };
    let rho = random_histogram(grid(0.05, 0.05, 12, -3, 6, 2, 4), 0.7, 5);
    // Base side: δ = (t, β) with t on the lattice and β a multiple of π/2 maps the bin
    // (u, φ) to (t + R(β)u, β + φ) exactly.
    for (ti, tj, q) in [(2i64, -3i64, 0usize), (-1, 4, 1), (3, 0, 2), (0, 0, 3)] {
        let k = q * 3; // β = q·π/2
        let d = delta(sp, ti, tj, k);
        let out = convolve(&d, &rho, &Options::default()).unwrap();
        let mut want = Histogram::zeros(out.grid);
        for ((i, j, l), &v) in rho.values.indexed_iter() {
            let (u, w) = (rho.grid.i0 + i as i64, rho.grid.j0 + j as i64);
            let (ru, rw) = match q {
                0 => (u, w),
                1 => (-w, u),
                2 => (-u, -w),
                _ => (w, -u),
            };
            let oi = (ti + ru - out.grid.i0) as usize;
            let oj = (tj + rw - out.grid.j0) as usize;
            want.values[[oi, oj, (k + l) % 12]] = v;
        }
        let err = relative_l1(out.values.view().into_dyn(), want.values.view().into_dyn());
        assert!(err < 1e-12, "δ = ({ti}, {tj}, {q}·π/2): relative L1 {err:e}");
    }
    // Distal side: δ = (0, β) only turns every frame: (u, φ)·(0, β) = (u, φ + β).
    for k in [1usize, 5, 11] {
        let out = convolve(&rho, &delta(sp, 0, 0, k), &Options::default()).unwrap();
        let mut want = Histogram::zeros(out.grid);
        for ((i, j, l), &v) in rho.values.indexed_iter() {
            let oi = (rho.grid.i0 + i as i64 - out.grid.i0) as usize;
            let oj = (rho.grid.j0 + j as i64 - out.grid.j0) as usize;
            want.values[[oi, oj, (k + l) % 12]] = v;
        }
        let err = relative_l1(out.values.view().into_dyn(), want.values.view().into_dyn());
        assert!(err < 1e-12, "δ = (0, 0, {k}Δθ): relative L1 {err:e}");
    }
}

#[test]
fn power_and_chain_agree_with_repeated_convolution() {
    let h = random_histogram(grid(0.05, 0.05, 6, -2, 4, 0, 3), 0.5, 9);
    let opts = Options::default();
    let h2 = convolve(&h, &h, &opts).unwrap();
    let h3 = convolve(&h2, &h, &opts).unwrap();
    let h5 = convolve(&convolve(&h3, &h, &opts).unwrap(), &h, &opts).unwrap();
    for (b, want) in [(1usize, &h), (2, &h2), (3, &h3), (5, &h5)] {
        let p = power(&h, b, &opts).unwrap();
        assert!((p.log_mass() - want.log_mass()).abs() < 1e-12, "b = {b}");
        assert!((p.values.sum() - 1.0).abs() < 1e-12);
        // Binary powers group the factors differently: equal up to discretisation.
        let d = p.relative_l1(want);
        assert!(d < 0.2, "b = {b}: {d}");
        if b <= 2 {
            assert!(d < 1e-12, "b = {b}: {d}");
        }
    }
    let c = chain(&[h.clone(), h.clone(), h.clone()], &opts).unwrap();
    assert!(c.relative_l1(&h3) < 1e-12);
    assert!((c.log_mass() - h3.log_mass()).abs() < 1e-12);
}

#[test]
fn long_chains_do_not_overflow() {
    // 10^12 configurations a segment, 40 segments: 10^480 configurations.
    let mut h = random_histogram(grid(0.05, 0.05, 4, -1, 3, 0, 2), 1.0, 3);
    let s = h.value_mass();
    h.values.mapv_inplace(|v| v * 1e12 / s);
    let p = power(&h, 40, &Options::default()).unwrap();
    assert!(p.log_mass() / std::f64::consts::LN_10 > 308.0);
    let want = 40.0 * 1e12f64.ln();
    assert!((p.log_mass() - want).abs() < 1e-9, "{} vs {want}", p.log_mass());
    assert!(p.values.iter().all(|v| v.is_finite()));
}

#[test]
fn worker_count_changes_only_round_off() {
    let a = random_histogram(grid(0.05, 0.05, 9, -4, 7, 1, 5), 0.5, 31);
    let b = random_histogram(grid(0.05, 0.05, 9, -2, 5, -3, 6), 0.5, 32);
    let one = convolve(&a, &b, &Options { threads: 1, ..Options::default() }).unwrap();
    for threads in [2, 3, 8] {
        let many = convolve(&a, &b, &Options { threads, ..Options::default() }).unwrap();
        assert_eq!(many.grid, one.grid);
        assert!(many.relative_l1(&one) < 1e-13, "{threads} workers");
    }
}

#[test]
fn empty_factor_gives_an_empty_product() {
    let a = random_histogram(grid(0.05, 0.05, 6, -4, 7, 1, 5), 0.5, 41);
    let z = Histogram::zeros(grid(0.05, 0.05, 6, 0, 3, 0, 2));
    for (x, y) in [(&a, &z), (&z, &a)] {
        let (h, report) = convolve_with_report(x, y, &Options::default()).unwrap();
        assert_eq!(h.values.iter().filter(|v| **v != 0.0).count(), 0);
        assert_eq!(report.clamped_bins, 0);
    }
}

/// The θ-coarsened pass equals the direct loop coarsened afterwards (odd factors), and refuses
/// even ones.
#[test]
fn theta_coarsened_matches_direct_then_coarsen() {
    let cases = [(9usize, 3usize), (15, 5), (12, 3), (6, 1)];
    for (n, (angles, r)) in cases.iter().enumerate() {
        let a = random_histogram(grid(0.05, 0.04, *angles, -3, 5, 1, 4), 0.5, 50 + n as u64);
        let b = random_histogram(grid(0.05, 0.04, *angles, -2, 4, -3, 5), 0.4, 60 + n as u64);
        for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
            let opts = Options { kernel, ..Options::default() };
            let want = coarsen_axes(&convolve_direct(&a, &b, kernel).unwrap(), 1, 1, *r).unwrap();
            let (got, report) = convolve_theta_coarsened(&a, &b, *r, &opts).unwrap();
            assert_eq!(got.grid, want.grid, "Nθ = {angles}, r = {r}");
            assert!(report.clamped_mass < 1e-13, "{report:?}");
            let rel = relative_l1(got.values.view().into_dyn(), want.values.view().into_dyn());
            assert!(rel < 1e-10, "Nθ = {angles}, r = {r}, {kernel:?}: relative L1 {rel:e}");
            assert!((got.mass() / (a.mass() * b.mass()) - 1.0).abs() < 1e-12);
            // Both pair paths, forced (the automatic choice takes one of them per slice).
            for path in [PairPath::Fft, PairPath::Direct] {
                let (raw, _) = convolve_raw_paths(&a, &b, *r, &opts, path).unwrap();
                let rel = relative_l1(raw.values.view().into_dyn(), want.values.view().into_dyn());
                assert!(rel < 1e-10, "Nθ = {angles}, r = {r}, {kernel:?}, {path:?}: relative L1 {rel:e}");
            }
        }
    }
    let a = random_histogram(grid(0.05, 0.05, 12, 0, 3, 0, 3), 0.5, 70);
    for r in [0usize, 2, 5] {
        let e = convolve_theta_coarsened(&a, &a, r, &Options::default()).unwrap_err();
        assert!(e.to_string().contains(&format!("got {r}")), "{e}");
    }
}

/// The pipeline of runs coarsens θ on its last convolution: the same as the plain pipeline
/// coarsened afterwards.
#[test]
fn runs_fuse_the_final_theta_coarsening() {
    let h = random_histogram(grid(0.05, 0.05, 9, -2, 4, 0, 3), 0.5, 80);
    let g = random_histogram(grid(0.05, 0.05, 9, -1, 3, -1, 3), 0.6, 81);
    let opts = Options::default();
    for runs in [vec![(&h, 1usize)], vec![(&h, 2)], vec![(&h, 3)], vec![(&h, 2), (&g, 1)], vec![(&g, 1), (&h, 4)]] {
        let parts: Vec<Histogram> = runs.iter().map(|(x, c)| power(x, *c, &opts).unwrap()).collect();
        let want = coarsen_axes(&chain(&parts, &opts).unwrap(), 1, 1, 3).unwrap();
        let list: Vec<(Histogram, usize)> = runs.iter().map(|(x, c)| ((*x).clone(), *c)).collect();
        let got = runs_coarsened(&list, 3, &opts).unwrap();
        assert_eq!(got.grid, want.grid);
        assert!((got.log_mass() - want.log_mass()).abs() < 1e-12);
        assert!(got.relative_l1(&want) < 1e-10, "{:?}", runs.iter().map(|r| r.1).collect::<Vec<_>>());
    }
}

/// The reach of ρ2 worked by hand: bin centres x ∈ {−0.1, …, 0.3} (Δx = 0.1), y = 0.4
/// (Δy = 0.05); the farthest centre is (0.3, 0.4) at r2 = 0.5, so `⌈r2/Δ⌉ + 1` gives 7 and
/// 12 bilinear, and with the moment-corrected factor `1 + Δθ²/24` (Nθ = 4: 1.1028)
/// r2 = 0.5514 gives 7 and 13 (cargo-mutants `130:55`: the last bin's index one too far,
/// which the direct twin shares, so only the output grid grew).
#[test]
fn reach_is_the_farthest_bin_centre_in_bins_plus_one() {
    let b = Grid { spacing: Spacing { dx: 0.1, dy: 0.05, angles: 4 }, i0: -1, nx: 5, j0: 8, ny: 1 };
    assert_eq!(reach(&b, Kernel::Bilinear), (7, 12));
    assert_eq!(reach(&b, Kernel::MomentCorrected), (7, 13));
    // The same with x and y exchanged (`131:55`, the y twin).
    let b = Grid { spacing: Spacing { dx: 0.05, dy: 0.1, angles: 4 }, i0: 8, nx: 1, j0: -1, ny: 5 };
    assert_eq!(reach(&b, Kernel::Bilinear), (12, 7));
    assert_eq!(reach(&b, Kernel::MomentCorrected), (13, 7));
}

/// Log factors multiply: the direct twin's result carries the sum of its factors' (cargo-mutants
/// `direct.rs:46:64`; every other direct convolution had log factors 0).
#[test]
fn direct_convolution_adds_log_factors() {
    let g = Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 4 }, i0: -2, nx: 5, j0: -2, ny: 5 };
    let mut a = random_histogram(g, 0.5, 11);
    let mut b = random_histogram(g, 0.5, 12);
    (a.log_factor, b.log_factor) = (2.0, 0.5);
    assert_eq!(convolve_direct(&a, &b, Kernel::Bilinear).unwrap().log_factor, 2.5);
}
