//! Straightforward references for the discrete convolution: exact frames of a chain, their
//! histogram, the exact histogram of all products of two frame lists, and a seeded Monte Carlo
//! sampler of products. Shared by the integration tests and the discrete bench.
#![allow(dead_code)]

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use wsdensity::grid::{Bounds, Grid, Spacing};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::Chain;
use wsdensity::se2::Frame;

/// Every end frame of `count` paper modules.
pub fn paper_frames(states: usize, count: usize) -> Vec<Frame> {
    super::build::paper_chain(states, count).frames()
}

/// The histogram of frames on the grid covering them (pad 0); exact counts.
pub fn bin_frames(frames: &[Frame], spacing: Spacing) -> Histogram {
    let g = Grid::covering(spacing, &Bounds::of_points(frames.iter().map(|f| [f.x, f.y])), 0).unwrap();
    let mut counts = vec![0u64; g.len()];
    for f in frames {
        counts[g.locate(f.x, f.y, f.theta).expect("grid covers the frames")] += 1;
    }
    Histogram::from_counts(g, counts)
}

/// The grid covering every product `lower[i]·upper[j]` (from the convex-hull bound of the
/// chain, plus one bin).
pub fn product_grid(chain: &Chain, spacing: Spacing) -> Grid {
    Grid::covering(spacing, &chain.position_bounds(), 1).unwrap()
}

fn parallel_counts(n_jobs: usize, grid: &Grid, job: impl Fn(usize, &mut [u64]) + Sync) -> Vec<u64> {
    (0..n_jobs)
        .into_par_iter()
        .fold(
            || vec![0u64; grid.len()],
            |mut c, t| {
                job(t, &mut c);
                c
            },
        )
        .reduce(
            || vec![0u64; grid.len()],
            |mut a, b| {
                a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                a
            },
        )
}

/// The exact histogram of every product `lower[i]·upper[j]` on `grid`.
///
/// # Panics
/// When a product falls outside `grid`.
pub fn bin_products(lower: &[Frame], upper: &[Frame], grid: Grid) -> Histogram {
    let jobs = 64.min(lower.len());
    let chunk = lower.len().div_ceil(jobs);
    let counts = parallel_counts(jobs, &grid, |t, c| {
        for a in lower.iter().skip(t * chunk).take(chunk) {
            for b in upper {
                let p = a.compose(b);
                c[grid.locate(p.x, p.y, p.theta).expect("grid covers the products")] += 1;
            }
        }
    });
    Histogram::from_counts(grid, counts)
}

/// A seeded Monte Carlo histogram of the chain made of `parts` copies of the segment whose
/// frames are `segment`: each sample composes `parts` uniformly random segment frames (so every
/// module state is uniform and independent), `samples` in all; scaled to the full count
/// `|segment|^parts`. Products use `(c, s)` products, no trigonometry, and the segment list is
/// small enough to stay in cache. Its own noise: see [`xy_noise`].
pub fn sample_chain(segment: &[Frame], parts: usize, samples: u64, seed: u64, grid: Grid) -> Histogram {
    let jobs = 256u64;
    let per = samples.div_ceil(jobs);
    let counts = parallel_counts(jobs as usize, &grid, |t, c| {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ (t as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        for _ in 0..per {
            let (mut x, mut y, mut co, mut si, mut th) = (0.0, 0.0, 1.0, 0.0, 0.0);
            for _ in 0..parts {
                let b = &segment[rng.random_range(0..segment.len())];
                x += co * b.x - si * b.y;
                y += si * b.x + co * b.y;
                (co, si) = (co * b.c - si * b.s, si * b.c + co * b.s);
                th += b.theta;
            }
            c[grid.locate(x, y, th).expect("grid covers the chain")] += 1;
        }
    });
    let n: u64 = counts.iter().sum();
    let mut h = Histogram::from_counts(grid, counts);
    h.counts = None;
    let scale = (segment.len() as f64).powi(parts as i32) / n as f64;
    h.values.mapv_inplace(|v| v * scale);
    h
}

/// The expected relative L1 noise of the xy-marginal of a Monte Carlo histogram drawn with
/// `samples` samples (Poisson bins, `E|n − λ| ≈ sqrt(2λ/π)`): `sqrt(2/(π·S))·Σ_b sqrt(p_b)`.
pub fn xy_noise(h: &Histogram, samples: u64) -> f64 {
    let m = h.values.sum_axis(ndarray::Axis(2));
    let total = m.sum();
    let s: f64 = m.iter().map(|v| (v / total).max(0.0).sqrt()).sum();
    (2.0 / (std::f64::consts::PI * samples as f64)).sqrt() * s
}
