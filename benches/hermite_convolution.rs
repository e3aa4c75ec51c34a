//! Times one exact Hermite–Fourier convolution for N = 6 … 60 (K = N), fits the exponent of
//! t ∝ N^p, times the frame fit of the paper's 4-module truss (16.7M frames, N = 10), and writes
//! the table to `docs/BENCHMARKS-hermite.md`.
//!
//! `cargo bench --bench hermite_convolution` (seeded; plain harness, no criterion).
//! `-- --quick` skips N = 60 and the frame fit.
//!
//! When `python3` (or `$PYTHON`) has numpy, the same convolutions run side by side in
//! `benches/numpy/hermite_convolution.py` (direct polar-grid quadrature, O(N^5), one thread): its
//! median time goes into the table and its coefficients are compared with ours (largest
//! difference relative to the largest coefficient), so the two algorithms check each other.

use ndarray::Array3;
use std::collections::HashMap;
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

/// Median seconds and relative coefficient difference per N from the numpy script, or `None`
/// (with a note on stderr) when it cannot run.
fn numpy_runs(inputs: &[(usize, Series, Series, Series)]) -> Option<HashMap<usize, (f64, f64)>> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/numpy/hermite_convolution.py");
    let tmp = tempfile::tempdir().expect("temporary directory");
    // HERMITE_NUMPY_DIR keeps the exchanged files (inputs, both results) for a look afterwards.
    let keep = std::env::var_os("HERMITE_NUMPY_DIR").map(std::path::PathBuf::from);
    let dir = keep.as_deref().unwrap_or(tmp.path());
    let scale = |s: &Series| s.scale();
    let (l1, l2) = (scale(&inputs[0].1), scale(&inputs[0].2));
    std::fs::write(dir.join("scales.json"), format!("{{\"l1\": {l1:?}, \"l2\": {l2:?}}}")).expect("write");
    for (n, f, g, r) in inputs {
        let d = dir.join(n.to_string());
        std::fs::create_dir_all(&d).expect("mkdir");
        let ra = r.a() * r.log_factor().exp();
        let rb = r.b() * r.log_factor().exp();
        for (name, arr) in
            [("a1", f.a()), ("b1", f.b()), ("a2", g.a()), ("b2", g.b()), ("ours_a", &ra), ("ours_b", &rb)]
        {
            ndarray_npy::write_npy(d.join(format!("{name}.npy")), arr).expect("write npy");
        }
    }
    let mut cmd = std::process::Command::new(&python);
    cmd.arg(script).arg(dir);
    cmd.args(inputs.iter().map(|i| i.0.to_string()));
    let out = cmd.output().ok().filter(|o| o.status.success());
    let Some(out) = out else {
        eprintln!("numpy baseline skipped: `{python} {script}` failed (is numpy installed?)");
        return None;
    };
    let mut res = HashMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let v: serde_json::Value = serde_json::from_str(line).ok()?;
        let n = v["n"].as_u64()? as usize;
        let seconds = v["seconds"].as_f64()?;
        let ours = &inputs.iter().find(|i| i.0 == n)?.3;
        let d = dir.join(n.to_string());
        let a: Array3<f64> = ndarray_npy::read_npy(d.join("a.npy")).ok()?;
        let b: Array3<f64> = ndarray_npy::read_npy(d.join("b.npy")).ok()?;
        let f = ours.log_factor().exp();
        let scale = a.iter().chain(b.iter()).fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = a
            .iter()
            .zip(ours.a().iter())
            .chain(b.iter().zip(ours.b().iter()))
            .fold(0.0f64, |m, (x, y)| m.max((x - y * f).abs()));
        res.insert(n, (seconds, diff / scale));
    }
    Some(res)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let ns: &[usize] = if quick { &[6, 8, 10, 14, 20, 30, 40] } else { &[6, 8, 10, 14, 20, 30, 40, 60] };
    let threads = rayon::current_num_threads();
    let mut rows = Vec::new();
    let mut inputs = Vec::new();
    println!("{:>4} {:>12} {:>12} {:>8} {:>6}", "N", "plan (s)", "conv (s)", "nodes", "reps");
    for &n in ns {
        // Two different factors (f on the base side), so the numpy twin also checks the order.
        let f = random_series(n, 0.25, n as u64);
        let g = random_series(n, 0.25, 1000 + n as u64);
        let t0 = Instant::now();
        let plan = ConvolutionPlan::new(f.sizes(), g.sizes(), 1.0);
        let plan_t = t0.elapsed().as_secs_f64();
        // warm up, then repeat until ~1 s or 25 runs
        inputs.push((n, f.clone(), g.clone(), plan.execute(&f, &g)));
        let mut times = Vec::new();
        let start = Instant::now();
        while times.len() < 25 && (start.elapsed().as_secs_f64() < 1.0 || times.len() < 3) {
            let t = Instant::now();
            let r = plan.execute(&f, &g);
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

    let numpy = numpy_runs(&inputs);
    let load =
        std::fs::read_to_string("/proc/loadavg").map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "));
    let load = load.unwrap_or_else(|_| "unknown".into());
    let mut md = String::from(
        "# Hermite–Fourier convolution benchmark\n\n\
         `cargo bench --bench hermite_convolution` (benches/hermite_convolution.rs) writes this file: one\n\
         exact convolution `f * g` of two seeded random series with N×N×N terms (K = N), median of\n\
         repeated runs with a prepared `ConvolutionPlan` (plan time listed separately; the\n\
         Laguerre–Gauss blocks it needs are cached process-wide, so the first plan of a run pays for\n\
         them). Algorithm: the Laguerre–Gauss variant, O(N^4) (see `src/hermite/convolver.rs`).\n\n\
         The numpy column is `benches/numpy/hermite_convolution.py` run by the bench on the same\n\
         inputs in the same run (direct polar-grid quadrature of the convolution integral, O(N^5), one\n\
         thread, median time); \"numpy diff\" is the largest difference of its coefficients from ours\n\
         relative to the largest coefficient (both are exact up to rounding).\n\n",
    );
    md += &format!("Machine: {threads} rayon threads (shared 2-core machine), load average at the end {load}.\n\n");
    md += "| N | result terms | radial nodes | plan (s) | convolution (s) | target (s) | numpy O(N^5) (s) | numpy / ours | numpy diff |\n";
    md += "|---|---|---|---|---|---|---|---|---|\n";
    for (n, plan_t, t, nodes, _) in &rows {
        let target = match n {
            10 => "0.002",
            20 => "0.030",
            40 => "0.5",
            _ => "",
        };
        let (np_t, ratio, diff) = match numpy.as_ref().and_then(|m| m.get(n)) {
            Some((s, d)) => (format!("{s:.3e}"), format!("{:.1}", s / t), format!("{d:.1e}")),
            None => ("not run".into(), String::new(), String::new()),
        };
        let p = 3 * (n - 1) + 1;
        md += &format!(
            "| {n} | {p}×{p}×{n} | {nodes} | {plan_t:.3e} | {t:.3e} | {target} | {np_t} | {ratio} | {diff} |\n"
        );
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
