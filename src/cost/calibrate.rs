//! [`super::Calibration::measure`]: seconds per unit of work, timed on this machine.
//!
//! Each unit is timed on one thread (a one-thread rayon pool) through the crate's own kernels
//! on a small problem whose work is known exactly, best of several repetitions, in process CPU
//! time (`getrusage`: other processes on the machine stretch wall-clock time, much less CPU
//! time). Then each pipeline's scale is its measured CPU time over its counted seconds on a
//! reference problem (the paper's arm at R = 2, θ 1 for binned angles; the Fig. 1 binary arm
//! for exact angles; the paper's arm with N = 24 for Hermite). The parallel efficiency is the
//! wall-clock speed-up of a two-thread convolution over a one-thread one, so it is only
//! meaningful on an otherwise idle machine.

use super::Calibration;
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
            scale_binned: 1.0,
            scale_exact: 1.0,
            scale_hermite: 1.0,
            efficiency: 1.0,
            efficiency_direct: 1.0,
        };
        // Each pipeline's measured CPU time over its counted seconds.
        let scale = |chain: &Chain, method: Method| {
            // The pipeline alone: no error-estimate companion run.
            let limits = crate::workspace::Limits { estimate_error: false, ..Default::default() };
            let t = best(2, || {
                black_box(crate::workspace::workspace(chain, spacing, method, &limits).expect("reference problem"));
            });
            let counted =
                super::predict(chain, spacing, method, 1, &units).expect("reference problem").work.cpu_seconds(&units);
            t / counted
        };
        let binned =
            Method::Discrete { segment: None, refine: 2, refine_theta: Some(1), kernel: Kernel::MomentCorrected };
        let l2 = linspace(2, 0.15, 0.25);
        let fig1 = Chain::repeat(Module::truss("vgt", 0.2, &l2, &l2, &l2, false).expect("binary truss"), 10);
        let exact =
            Method::Discrete { segment: None, refine: 1, refine_theta: Some(1), kernel: Kernel::MomentCorrected };
        let hermite = Method::Hermite {
            segment: None,
            order: 24,
            scale: crate::hermite::Scale::Auto,
            truncate: None,
            truncation: crate::hermite::Truncation::Project,
            exact_frames: false,
        };
        // Parallel efficiency: wall-clock speed-up of two threads over one, for the binned
        // reference and for enumeration.
        let speedup = |f: &(dyn Fn() + Sync)| {
            let t1 = one_thread(|| best_wall(2, f));
            let t2 = match rayon::ThreadPoolBuilder::new().num_threads(2).build() {
                Ok(pool) => pool.install(|| best_wall(2, f)),
                Err(_) => t1,
            };
            ((t1 / t2 - 1.0).clamp(0.05, 1.0) * 100.0).round() / 100.0
        };
        let limits = crate::workspace::Limits { estimate_error: false, ..Default::default() };
        let efficiency = speedup(&|| {
            black_box(crate::workspace::workspace(&c8, spacing, binned, &limits).expect("reference problem"));
        });
        let efficiency_direct = speedup(&|| {
            black_box(crate::enumerate::enumerate(&c3, spacing, &opts).expect("small chain"));
        });
        Calibration {
            efficiency,
            efficiency_direct,
            scale_binned: scale(&c8, binned),
            scale_exact: scale(&fig1, exact),
            scale_hermite: scale(&c8, hermite),
            ..units
        }
    })
}
