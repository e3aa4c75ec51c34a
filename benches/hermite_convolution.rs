//! Times one exact Hermite–Fourier convolution for N = 6 … 60 (K = N), fits the exponent of
//! t ∝ N^p, times the frame fit of the paper's 4-module truss (16.7M frames, N = 10), and writes
//! the table to `docs/BENCHMARKS-hermite.md`.
//!
//! `cargo bench --bench hermite_convolution` (seeded; plain harness, no criterion).
//! `-- --quick` skips N = 60 and the frame fit.

use std::time::Instant;
use wsdensity::hermite::{ConvolutionPlan, Scale, Series, Sizes};
use wsdensity::manipulator::{Chain, Module, linspace};

fn random_series(n: usize, scale: f64, seed: u64) -> Series {
    let mut st = seed;
    let mut next = move || {
        st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((st >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut s = Series::zeros(Sizes::cube(n), scale);
    for v in s.a_mut().iter_mut() {
        *v = next();
    }
    for ((_, _, k), v) in s.b_mut().indexed_iter_mut() {
        if k > 0 {
            *v = next();
        }
    }
    s
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let ns: &[usize] = if quick { &[6, 8, 10, 14, 20, 30, 40] } else { &[6, 8, 10, 14, 20, 30, 40, 60] };
    let threads = rayon::current_num_threads();
    let mut rows = Vec::new();
    println!("{:>4} {:>12} {:>12} {:>8} {:>6}", "N", "plan (s)", "conv (s)", "nodes", "reps");
    for &n in ns {
        let f = random_series(n, 0.25, n as u64);
        let t0 = Instant::now();
        let plan = ConvolutionPlan::new(f.sizes(), f.sizes(), 1.0);
        let plan_t = t0.elapsed().as_secs_f64();
        // warm up, then repeat until ~1 s or 25 runs
        let _ = plan.execute(&f, &f);
        let mut times = Vec::new();
        let start = Instant::now();
        while times.len() < 25 && (start.elapsed().as_secs_f64() < 1.0 || times.len() < 3) {
            let t = Instant::now();
            let r = plan.execute(&f, &f);
            times.push(t.elapsed().as_secs_f64());
            std::hint::black_box(r);
        }
        let t = median(times.clone());
        println!("{n:>4} {plan_t:>12.4e} {t:>12.4e} {:>8} {:>6}", plan.radial_nodes(), times.len());
        rows.push((n, plan_t, t, plan.radial_nodes(), times.len()));
    }
    // Least-squares exponent over N ≥ 14.
    let pts: Vec<(f64, f64)> = rows.iter().filter(|r| r.0 >= 14).map(|r| ((r.0 as f64).ln(), r.2.ln())).collect();
    let m = pts.len() as f64;
    let (sx, sy) = (pts.iter().map(|p| p.0).sum::<f64>(), pts.iter().map(|p| p.1).sum::<f64>());
    let sxx = pts.iter().map(|p| p.0 * p.0).sum::<f64>();
    let sxy = pts.iter().map(|p| p.0 * p.1).sum::<f64>();
    let slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    println!("fitted exponent (N ≥ 14): t ∝ N^{slope:.2}");

    let mut fit_line = String::new();
    if !quick {
        let legs = linspace(4, 0.15, 0.25);
        let module = Module::truss("vgt", 0.2, &legs, &legs, &legs, false).expect("paper truss");
        let frames = Chain::repeat(module, 4).frames();
        let _ = Series::fit_frames(&frames[..100_000], Sizes::cube(10), Scale::Fixed(0.25));
        let t = Instant::now();
        let s = Series::fit_frames(&frames, Sizes::cube(10), Scale::Fixed(0.25)).expect("fit");
        let ft = t.elapsed().as_secs_f64();
        println!("fit of {} frames at N = 10: {ft:.3} s (mass {:.6e})", frames.len(), s.mass());
        fit_line = format!(
            "\nFrame fit (`Series::fit_frames`, paper 4-module truss, {} frames, N = 10, L = 0.25): **{ft:.3} s**.\n",
            frames.len()
        );
    }

    let mut md = String::from(
        "# Hermite–Fourier convolution benchmark\n\n\
         `cargo bench --bench hermite_convolution` (benches/hermite_convolution.rs): one exact convolution\n\
         `f * f` of a seeded random series with N×N×N terms (K = N), median of repeated runs with a\n\
         prepared `ConvolutionPlan` (plan time listed separately; the Laguerre–Gauss blocks it needs are\n\
         cached process-wide, so the first plan of a run pays for them). Algorithm: the Laguerre–Gauss\n\
         variant, O(N^4) (see `src/hermite/convolver.rs`).\n\n",
    );
    md += &format!("Machine: {threads} rayon threads (shared 2-core machine).\n\n");
    md +=
        "| N | result terms | radial nodes | plan (s) | convolution (s) | target (s) | numpy O(N^5) prototype (s) |\n";
    md += "|---|---|---|---|---|---|---|\n";
    for (n, plan_t, t, nodes, _) in &rows {
        let target = match n {
            10 => "0.002",
            20 => "0.030",
            40 => "0.5",
            _ => "",
        };
        let numpy = match n {
            6 => "0.0013",
            10 => "0.0072",
            14 => "0.026",
            20 => "0.135",
            30 => "0.74",
            40 => "3.6",
            60 => "27",
            _ => "",
        };
        let p = 3 * (n - 1) + 1;
        md += &format!("| {n} | {p}×{p}×{n} | {nodes} | {plan_t:.3e} | {t:.3e} | {target} | {numpy} |\n");
    }
    md += &format!("\nFitted exponent over N ≥ 14: t ∝ N^{slope:.2}.\n");
    md += &fit_line;
    if !quick {
        std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/BENCHMARKS-hermite.md"), md)
            .expect("write docs/BENCHMARKS-hermite.md");
        println!("wrote docs/BENCHMARKS-hermite.md");
    } else {
        print!("{md}");
    }
}
