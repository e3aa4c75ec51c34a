//! Benchmark of exact enumeration and Monte Carlo sampling (plain harness: prints a table and
//! writes it to `docs/BENCHMARKS-enumerate.md`). Run: `cargo bench --bench enumerate`.

use std::time::Instant;
use wsdensity::enumerate::{EnumerateOptions, enumerate};
use wsdensity::sample::{SampleOptions, sample};
use wsdensity::spec::Spec;

fn best_of<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        std::hint::black_box(f());
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

fn main() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/");
    let half = Spec::from_file(format!("{dir}paper-section-4-half.toml").as_ref()).unwrap();
    let fig1 = Spec::from_file(format!("{dir}fig1-binary.toml").as_ref()).unwrap();
    let paper = Spec::paper();
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let mut rows = Vec::new();
    for threads in
        [1, cores].into_iter().filter(|&t| std::env::var("BENCH_THREADS").map_or(true, |v| v == t.to_string()))
    {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            for (spec, reps) in [(&half, 5), (&fig1, 2)] {
                if std::env::var("BENCH_SKIP_ENUMERATE").is_ok() {
                    break;
                }
                let n = spec.chain.configurations().as_f64();
                let t = best_of(reps, || enumerate(&spec.chain, spec.spacing, &EnumerateOptions::default()).unwrap());
                rows.push(format!(
                    "| enumerate {} | {threads} | {n:.3e} frames | {:.1} ms | {:.3e} frames/s |",
                    spec.name,
                    t * 1e3,
                    n / t
                ));
            }
            if std::env::var("BENCH_SKIP_SAMPLE").is_ok() {
                return;
            }
            let samples = 400_000_000u64;
            let opts = SampleOptions { samples, seed: 1, ..SampleOptions::default() };
            let t = best_of(2, || sample(&paper.chain, paper.spacing, &opts).unwrap());
            rows.push(format!(
                "| sample {} (seed 1) | {threads} | {samples:.3e} samples | {:.1} ms | {:.3e} samples/s |",
                paper.name,
                t * 1e3,
                samples as f64 / t
            ));
        });
    }
    // The numpy baseline (benches/numpy/histogram.py), run side by side when numpy is there.
    if std::env::var("BENCH_SKIP_ENUMERATE").is_err() {
        if let Some(row) = numpy_row() {
            rows.push(row);
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into());
    let table = format!(
        "# Enumeration and sampling benchmark\n\nMachine: {cores} cores, load average at the end of the run {load}. Written by `cargo bench --bench enumerate` (best of 2–5 runs; the numpy row runs `benches/numpy/histogram.py` in the same run when numpy is available).\n\n\
         | task | threads | size | time | rate |\n|---|---|---|---|---|\n{}\n",
        rows.join("\n")
    );
    println!("{table}");
    std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/BENCHMARKS-enumerate.md"), table).unwrap();
}

/// `| numpy ... |` from `benches/numpy/histogram.py` on the paper's half arm, or `None` (with a
/// note on stderr) when `python3` (or `$PYTHON`) has no numpy.
fn numpy_row() -> Option<String> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/numpy/histogram.py");
    let out = std::process::Command::new(&python).arg(script).output().ok().filter(|o| o.status.success());
    let Some(out) = out else {
        eprintln!("numpy baseline skipped: `{python} {script}` failed (is numpy installed?)");
        return None;
    };
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    let (frames, seconds) = (v["frames"].as_f64()?, v["seconds"].as_f64()?);
    Some(format!(
        "| numpy brute force (`benches/numpy/histogram.py`, np.histogramdd) | 1 | {frames:.3e} frames | {:.1} ms | {:.3e} frames/s |",
        seconds * 1e3,
        frames / seconds
    ))
}
