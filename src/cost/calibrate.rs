//! [`super::Calibration::measure`]: seconds per unit of work, timed on this machine.
//!
//! Each unit is timed on one thread (a one-thread rayon pool) through the crate's own kernels
//! on a small problem whose work is known exactly, best of several repetitions, in process CPU
//! time (`getrusage`: other processes on the machine stretch wall-clock time, much less CPU
//! time). Then each convolution pipeline's [`PipelinePrices`] are fitted to its measured CPU
//! times on reference problems ([`fit_prices`]: the paper's arm at R = 1, 2 and θ 1, 3 and a
//! mixed chain of trusses, an elbow and a slide at R = 2, 4 for binned angles; the Fig. 1
//! binary arm at R = 1, 2 for exact angles), and the Hermite scale is the measured over the
//! counted seconds of the paper's arm with N = 24. The parallel efficiency is the
//! wall-clock speed-up of a two-thread convolution over a one-thread one, so it is only
//! meaningful on an otherwise idle machine.

use super::{Calibration, PipelinePrices, Work};
use crate::convolution::Kernel;
use crate::convolution::discrete::FftPlan;
use crate::convolution::splat::{Rotation, Splatter};
use crate::grid::Spacing;
use crate::manipulator::{Chain, Module, linspace};
use crate::workspace::Method;
use realfft::num_complex::Complex;
use std::hint::black_box;
use std::time::Instant;

/// User plus system CPU seconds of this process so far.
#[cfg(unix)]
fn cpu_now() -> f64 {
    // SAFETY: getrusage only writes the struct it is given, which lives on this stack frame
    // and is fully initialised (zeroed) before the call.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return f64::NAN;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// Best-of-`reps` CPU seconds of `f` (wall-clock seconds where CPU time is not available).
fn best(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            #[cfg(unix)]
            {
                let t = cpu_now();
                let w = Instant::now();
                f();
                let c = cpu_now() - t;
                if c.is_finite() { c } else { w.elapsed().as_secs_f64() }
            }
            #[cfg(not(unix))]
            {
                let w = Instant::now();
                f();
                w.elapsed().as_secs_f64()
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// Best-of-`reps` wall-clock seconds of `f`.
fn best_wall(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn paper(n: usize) -> Chain {
    let l = linspace(4, 0.15, 0.25);
    Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).expect("the paper's truss is valid"), n)
}

fn one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

/// See the module docs.
///
/// # Panics
/// Never on valid built-in inputs (the paper's truss, fixed grids).
pub fn measure() -> Calibration {
    one_thread(|| {
        let spacing = Spacing::default();
        // Enumeration: 4 paper modules, 16.8 million frames.
        let c3 = paper(4);
        let opts = crate::enumerate::EnumerateOptions::default();
        let t = best(3, || {
            black_box(crate::enumerate::enumerate(&c3, spacing, &opts).expect("small chain"));
        });
        let frame = t / c3.configurations().as_f64();
        // Monte Carlo: 2 million samples of the paper's arm.
        let c8 = paper(8);
        let n = 2_000_000u64;
        let so = crate::sample::SampleOptions { samples: n, seed: 1, memory_limit: u64::MAX, progress: None };
        let t = best(3, || {
            black_box(crate::sample::sample(&c8, spacing, &so).expect("paper arm"));
        });
        let sample = t / n as f64;
        // FFT: a full 180 × 180 forward transform.
        let plan = FftPlan::new(180, 180);
        let mut sc = plan.scratch();
        let data: Vec<f64> = (0..180 * 180).map(|i| (i % 7) as f64).collect();
        let mut spec = vec![Complex::<f64>::default(); plan.spectrum_len()];
        let reps = 40;
        let t = best(5, || {
            for _ in 0..reps {
                plan.forward(black_box(&data), 180, 180, &mut spec, &mut sc);
            }
        });
        let fft = t / (reps as f64 * super::transform_units(180, 180, 180));
        // Spectrum multiply-adds.
        let a = spec.clone();
        let mut acc = vec![Complex::<f64>::default(); a.len()];
        let reps = 200;
        let t = best(5, || {
            for _ in 0..reps {
                for (o, (x, y)) in acc.iter_mut().zip(a.iter().zip(black_box(&spec))) {
                    *o += x * y;
                }
            }
        });
        let mac = t / (reps * a.len()) as f64;
        // Splats: a million points under one rotation, both kernels.
        let points: Vec<(f64, f64)> = (0..1_000_000)
            .map(|i| (((i * 37) % 1001) as f64 * 0.001 - 0.5, ((i * 53) % 997) as f64 * 0.001 - 0.5))
            .collect();
        let mut splat = vec![0.0; 64 * 64];
        let mut per_point = |kernel: Kernel| {
            let s = Splatter::new(kernel, &Rotation::new(3, 50, 0.025, 0.025), 64, 30, 30);
            best(5, || {
                for (x, y) in &points {
                    s.add(*x, *y, 1.0, &mut splat);
                }
                black_box(&splat);
            }) / points.len() as f64
        };
        let splat_bilinear = per_point(Kernel::Bilinear);
        let splat_moment = per_point(Kernel::MomentCorrected);
        // Bins: fill and sum a 4-million-bin array.
        let mut big = vec![0.0f64; 4_000_000];
        let t = best(5, || {
            big.fill(1.0);
            black_box(big.iter().sum::<f64>());
        });
        let bin = t / (2.0 * big.len() as f64);
        // Allocations: a fresh 64 MB array written once and summed, less a warm pass over the
        // same number of elements (the first touch of every page faults). Above glibc's largest
        // mmap threshold (32 MB), so every allocation is a fresh mapping, as the grid-sized
        // arrays of a real run are; a 32 MB array is reused from the heap and measures nothing.
        let fresh_len = 8_000_000;
        let t_fresh = best(5, || {
            let mut v = vec![0.0f64; fresh_len];
            v.fill(1.0);
            black_box(v.iter().sum::<f64>());
        });
        let alloc = (t_fresh / fresh_len as f64 - t / big.len() as f64).max(0.0);
        // Hermite: one exact convolution with N = 20 terms per axis.
        let s = crate::hermite::Series::zeros(crate::hermite::Sizes::cube(20), 0.25);
        let _ = crate::hermite::convolve(&s, &s); // plan and Laguerre–Gauss blocks, once
        let t = best(3, || {
            black_box(crate::hermite::convolve(&s, &s));
        });
        let hermite = t / 20f64.powi(4);
        let units = Calibration {
            frame,
            sample,
            fft,
            mac,
            splat_bilinear,
            splat_moment,
            bin,
            alloc,
            hermite,
            binned: PipelinePrices { scale: 1.0, bin, alloc },
            exact: PipelinePrices { scale: 1.0, bin, alloc },
            scale_hermite: 1.0,
            efficiency: 1.0,
            efficiency_direct: 1.0,
        };
        // The pipeline alone: no error-estimate companion run.
        let limits = crate::workspace::Limits { estimate_error: false, ..Default::default() };
        let run = |chain: &Chain, spacing: Spacing, method: Method| {
            let t = best(1, || {
                black_box(crate::workspace::workspace(chain, spacing, method, &limits).expect("reference problem"));
            });
            (super::predict(chain, spacing, method, 1, &units).expect("reference problem").work, t)
        };
        let d = |segment, refine, rt| Method::Discrete {
            segment,
            refine,
            refine_theta: Some(rt),
            kernel: Kernel::MomentCorrected,
        };
        let mixed = mixed_chain();
        let fine = Spacing { dx: 0.02, dy: 0.02, angles: 72 };
        let binned = fit_prices(
            &[
                run(&c8, spacing, d(None, 1, 1)),
                run(&c8, spacing, d(None, 2, 1)),
                run(&c8, spacing, d(None, 2, 3)),
                run(&mixed, fine, d(Some(3), 2, 3)),
                run(&mixed, fine, d(Some(4), 2, 3)),
                run(&mixed, fine, d(Some(4), 4, 3)),
            ],
            &units,
        );
        let l2 = linspace(2, 0.15, 0.25);
        let fig1 = Chain::repeat(Module::truss("vgt", 0.2, &l2, &l2, &l2, false).expect("binary truss"), 10);
        let exact = fit_prices(&[run(&fig1, spacing, d(None, 1, 1)), run(&fig1, spacing, d(None, 2, 3))], &units);
        let hermite = Method::Hermite {
            segment: None,
            order: 24,
            scale: crate::hermite::Scale::Auto,
            truncate: None,
            truncation: crate::hermite::Truncation::Project,
            exact_frames: false,
        };
        // Parallel efficiency: wall-clock speed-up of two threads over one.
        let speedup = |f: &(dyn Fn() + Sync)| {
            let (t1, t2) = wall_one_and_two(f);
            ((t1 / t2 - 1.0).clamp(0.05, 1.0) * 100.0).round() / 100.0
        };
        // The pipelines' efficiency applies to their kernels only (the memory-bound part stays
        // serial, `Work::seconds`): from the one- and two-thread wall times of the reference
        // problem and the one-core split the fitted prices predict for it.
        let reference = d(None, 2, 1);
        let (t1, t2) = wall_one_and_two(&|| {
            black_box(crate::workspace::workspace(&c8, spacing, reference, &limits).expect("reference problem"));
        });
        let with_binned = Calibration { binned, ..units };
        let work = super::predict(&c8, spacing, reference, 1, &with_binned).expect("reference problem").work;
        let (kernels, memory) = work.split_seconds(&with_binned);
        let serial = t1 * memory / (kernels + memory);
        let efficiency = (((t1 - serial) / (t2 - serial).max(1e-9) - 1.0).clamp(0.05, 1.0) * 100.0).round() / 100.0;
        // Enumeration long enough (9 binary trusses, 1.3·10^8 frames, a few tenths of a
        // second) that the workers' start and the merge of their count arrays do not dominate.
        let c5 = Chain::repeat(Module::truss("vgt", 0.2, &l2, &l2, &l2, false).expect("binary truss"), 9);
        let efficiency_direct = speedup(&|| {
            black_box(crate::enumerate::enumerate(&c5, spacing, &opts).expect("small chain"));
        });
        Calibration {
            efficiency,
            efficiency_direct,
            binned,
            exact,
            scale_hermite: {
                let (work, t) = run(&c8, spacing, hermite);
                t / work.cpu_seconds(&units)
            },
            ..units
        }
    })
}

/// Best-of-three wall-clock seconds of `f` in a one-thread and in a two-thread pool.
fn wall_one_and_two(f: &(dyn Fn() + Sync)) -> (f64, f64) {
    let t1 = one_thread(|| best_wall(3, f));
    let t2 = match rayon::ThreadPoolBuilder::new().num_threads(2).build() {
        Ok(pool) => pool.install(|| best_wall(3, f)),
        Err(_) => t1,
    };
    (t1, t2)
}

/// A mixed chain like `examples/mixed-chain.toml` without its table tool (the library cannot
/// read the example's files): two 3-state trusses, two mirrored 18-state ones, a 5-state elbow
/// and a 3-state slide, 0.3 million configurations in segments of a few frames to 10^5 —
/// fine grids of 10^7 bins that hold few frames each, where full-grid passes and fresh arrays,
/// not the kernels, take the time.
fn mixed_chain() -> Chain {
    let l3 = linspace(3, 0.15, 0.25);
    let side = linspace(3, 0.16, 0.24);
    let diag = linspace(2, 0.2, 0.26);
    let vgt = std::sync::Arc::new(Module::truss("vgt", 0.2, &l3, &l3, &l3, false).expect("truss"));
    let mirrored = std::sync::Arc::new(Module::truss("vgt-m", 0.2, &side, &side, &diag, true).expect("truss"));
    let elbow = Module::revolute("elbow", 0.15, &linspace(5, -0.6, 0.6)).expect("revolute");
    let slide = Module::prismatic("slide", &[0.05, 0.1, 0.15]).expect("prismatic");
    Chain::new(vec![vgt.clone(), vgt, mirrored.clone(), mirrored, elbow.into(), slide.into()])
}

/// The prices `(scale, bin, alloc) ≥ 0` that minimise `Σ (predicted / measured − 1)²` over
/// `observations` (each a pipeline's counted work and its measured one-core seconds), where
/// `predicted = scale × kernel seconds + bin × bins + alloc × allocations` at `units`' kernel
/// costs.
///
/// Non-negative least squares in three unknowns, solved exactly by trying every subset of
/// them free (the others zero) and keeping the best non-negative solution: 7 tiny solves,
/// simpler than an iterative NNLS crate for this size. A price no observation determines
/// (e.g. no allocations counted on the exact-angle path) comes out 0.
pub(super) fn fit_prices(observations: &[(Work, f64)], units: &Calibration) -> PipelinePrices {
    let rows: Vec<[f64; 3]> =
        observations.iter().map(|(w, t)| [w.kernel_seconds(units) / t, w.bins / t, w.allocs / t]).collect();
    let mut best: Option<([f64; 3], f64)> = None;
    for subset in 1u32..8 {
        let free: Vec<usize> = (0..3).filter(|k| subset & (1 << k) != 0).collect();
        let a = nalgebra::DMatrix::from_fn(rows.len(), free.len(), |i, j| rows[i][free[j]]);
        let b = nalgebra::DVector::from_element(rows.len(), 1.0);
        let Ok(x) = a.clone().svd(true, true).solve(&b, 1e-12) else { continue };
        if x.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            continue;
        }
        let residual = (&a * &x - &b).norm_squared();
        let mut p = [0.0; 3];
        for (j, &k) in free.iter().enumerate() {
            p[k] = x[j];
        }
        if best.is_none_or(|(_, r)| residual < r) {
            best = Some((p, residual));
        }
    }
    let [scale, bin, alloc] = best.map_or([1.0, units.bin, units.alloc], |(p, _)| p);
    PipelinePrices { scale, bin, alloc }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn work(kernel_fft: f64, bins: f64, allocs: f64) -> Work {
        Work { fft: kernel_fft, bins, allocs, ..Work::default() }
    }

    #[test]
    fn fit_prices_recovers_the_prices_that_made_the_times() {
        let units = Calibration::MEASURED;
        let truth = PipelinePrices { scale: 1.7, bin: 5e-10, alloc: 1.2e-8 };
        let obs: Vec<(Work, f64)> = [(1e9, 1e8, 1e7), (2e9, 5e8, 1e6), (1e8, 1e9, 1e8), (5e9, 2e8, 3e7)]
            .iter()
            .map(|&(f, b, a)| {
                let w = work(f, b, a);
                let t = w.kernel_seconds(&units) * truth.scale + b * truth.bin + a * truth.alloc;
                (w, t)
            })
            .collect();
        let fit = fit_prices(&obs, &units);
        assert!((fit.scale / truth.scale - 1.0).abs() < 1e-9, "{fit:?}");
        assert!((fit.bin / truth.bin - 1.0).abs() < 1e-9, "{fit:?}");
        assert!((fit.alloc / truth.alloc - 1.0).abs() < 1e-9, "{fit:?}");
    }

    #[test]
    fn fit_prices_never_goes_negative_and_leaves_unseen_prices_zero() {
        let units = Calibration::MEASURED;
        // Times that fall with the bins: the free fit would price a bin below zero; no
        // allocations anywhere, so their price stays 0.
        let obs = vec![(work(1e9, 1e8, 0.0), 1.0), (work(1e9, 2e8, 0.0), 0.9), (work(2e9, 1e8, 0.0), 2.0)];
        let fit = fit_prices(&obs, &units);
        assert!(fit.scale > 0.0 && fit.bin >= 0.0 && fit.alloc == 0.0, "{fit:?}");
        assert_eq!(fit.bin, 0.0, "{fit:?}");
    }
}
