//! Accuracy study of the Hermite–Fourier pipeline on the paper's example (Section 4), writing
//! `docs/ACCURACY-hermite.md`.
//!
//! Pipeline timed stage by stage, as the CLI would run it: exact enumeration of the 4-module
//! segment on a fine grid, [`Series::fit_histogram`] (bin-centre quadrature) with N×N×N terms,
//! exact square ([`Convolver`], a fresh one each time so plan building is included), bin
//! averages on the paper grid (Δx = Δy = 0.05, 50 angles). References: the exact 4-module
//! histogram (fit quality) and seeded Monte Carlo histograms from
//! [`wsdensity::sample::sample`] (8 modules: 10^9 samples; 16 and 32 modules: 3·10^8), cached
//! under `/tmp/wsdensity-hermite-refs/` by (modules, samples, seed, code version): the version key
//! hashes the sampler's source files (`tests/common/code_version.rs`), so a changed sampler
//! computes its references afresh (delete the directory to regenerate anyway).
//!
//! `cargo run --release --example hermite_accuracy [-- --quick]`

#[path = "../tests/common/code_version.rs"]
mod code_version;

use std::io::{Read, Write};
use std::path::PathBuf;
use std::time::Instant;
use wsdensity::enumerate::{EnumerateOptions, enumerate};
use wsdensity::grid::{Grid, Spacing};
use wsdensity::hermite::{
    Convolver, Moments, RECOMMENDED_FIT_SPACING, Scale, Series, Sizes, auto_scale, auto_scale_for, projection_scale,
};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::Chain;
use wsdensity::sample::{SampleOptions, sample};
use wsdensity::spec::Spec;

/// A cached Monte Carlo reference: histogram and its expected xy / 3-D noise.
fn reference(chain: &Chain, samples: u64, seed: u64) -> (Histogram, f64, f64, f64) {
    let dir = PathBuf::from("/tmp/wsdensity-hermite-refs");
    std::fs::create_dir_all(&dir).expect("cache dir");
    let version = code_version::key(code_version::SAMPLER);
    let path = dir.join(format!("ref-{}mod-{samples}-{seed}-{version}.bin", chain.len()));
    let spacing = Spacing::default();
    if let Ok(mut f) = std::fs::File::open(&path) {
        let mut buf = Vec::new();
        f.read_to_end(&mut buf).expect("read cache");
        let w: Vec<[u8; 8]> = buf.chunks_exact(8).map(|c| c.try_into().unwrap()).collect();
        let i = |k: usize| i64::from_le_bytes(w[k]);
        let x = |k: usize| f64::from_le_bytes(w[k]);
        let grid = Grid { spacing, i0: i(0), nx: i(1) as usize, j0: i(2), ny: i(3) as usize };
        let vals: Vec<f64> = (7..w.len()).map(x).collect();
        let values = ndarray::Array3::from_shape_vec(grid.shape(), vals).expect("cached shape");
        return (Histogram { grid, values, log_factor: x(4), counts: None }, x(5), x(6), 0.0);
    }
    let t = Instant::now();
    let s = sample(chain, spacing, &SampleOptions { samples, seed, ..SampleOptions::default() }).expect("sample");
    let secs = t.elapsed().as_secs_f64();
    let g = s.histogram.grid;
    let mut out = Vec::new();
    for v in [g.i0, g.nx as i64, g.j0, g.ny as i64] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in [s.histogram.log_factor, s.noise_l1_xy, s.noise_l1] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in s.histogram.values.iter() {
        out.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::File::create(&path).and_then(|mut f| f.write_all(&out)).expect("write cache");
    let mut h = s.histogram;
    h.counts = None;
    (h, s.noise_l1_xy, s.noise_l1, secs)
}

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let mut md = String::new();
    let mut out = |line: String| {
        println!("{line}");
        md.push_str(&line);
        md.push('\n');
    };
    let spec = Spec::paper();
    let seg = spec.chain.slice(0..4);
    let module = spec.chain.modules[0].as_ref().clone();
    let paper = Spacing::default();
    let opts = EnumerateOptions::default();
    let h4 = enumerate(&seg, paper, &opts).expect("exact 4-module histogram");
    let (r8, n8xy, n8, t8) = reference(&spec.chain, 1_000_000_000, 8);
    out(format!(
        "8-module Monte Carlo reference: 10^9 samples (seed 8){}; expected noise (relative L1) xy {n8xy:.4}, 3-D {n8:.4}",
        if t8 > 0.0 { format!(", {t8:.1} s") } else { String::new() }
    ));

    // Fine-grid fit versus the exact frame fit (coefficient relative L2 distance).
    out(String::new());
    out("Fit from a fine exact histogram vs the exact fit from the 16,777,216 frames (relative L2 distance of the coefficients, L = 0.15): bin-centre quadrature (`fit_histogram`) and bin-integrated basis (`fit_histogram_binned`).".into());
    out(String::new());
    out("| N | Δx = Δy | angles | enumerate s | fit s | centre | binned |".into());
    out("|---|---|---|---|---|---|---|".into());
    let frames = seg.frames();
    for n in if quick { vec![10] } else { vec![10, 20] } {
        let exact = Series::fit_frames(&frames, Sizes::cube(n), Scale::Fixed(0.15)).expect("frame fit");
        let rel = |a: &Series| {
            let d = (a.a() - exact.a()).mapv(|v| v * v).sum() + (a.b() - exact.b()).mapv(|v| v * v).sum();
            (d / (exact.a().mapv(|v| v * v).sum() + exact.b().mapv(|v| v * v).sum())).sqrt()
        };
        for (dx, angles) in [(0.05, 50), (0.02, 100), (0.02, 200), (0.01, 200)] {
            let sp = Spacing { dx, dy: dx, angles };
            let t = Instant::now();
            let h = enumerate(&seg, sp, &opts).expect("enumerate");
            let te = secs(t);
            let t = Instant::now();
            let c = Series::fit_histogram(&h, Sizes::cube(n), Scale::Fixed(0.15)).expect("fit");
            let tf = secs(t);
            let b = Series::fit_histogram_binned(&h, Sizes::cube(n), Scale::Fixed(0.15)).expect("fit");
            out(format!("| {n} | {dx} | {angles} | {te:.3} | {tf:.3} | {:.2e} | {:.2e} |", rel(&c), rel(&b)));
        }
    }

    // Main table: B = 8.
    let sp = RECOMMENDED_FIT_SPACING;
    out(String::new());
    out(format!(
        "Square of the 4-module segment (fit from its exact histogram at Δx = Δy = {}, {} angles) against the 8-module reference. \"full\": untruncated square (3(N−1)+1 Hermite terms at √2·L); \"cut\": truncated to N at √2·L (paper); \"proj\": projected onto N terms at `projection_scale` of the 8-module moments (`Series::project`). Times in seconds: enumerate / fit / convolve (plan included) / bin averages of the full square; \"total\" is their sum (the ≤ 2 s budget).",
        sp.dx, sp.angles
    ));
    out(String::new());
    out("| N | L rule | L | fit 4 xy | 8 full xy | 8 full 3-D | 8 cut xy | 8 cut 3-D | 8 proj xy | 8 proj 3-D | enum | fit | conv | eval | total |".into());
    out("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|".into());
    // Best rows within the 2 s budget: (full xy, description), (reduced-to-N xy, description).
    let mut best_full: (f64, String) = (f64::INFINITY, String::new());
    let mut best_cut: (f64, String) = (f64::INFINITY, String::new());
    let ns: Vec<usize> = if quick { vec![10, 30] } else { vec![10, 20, 30, 40, 60] };
    for &n in &ns {
        let t = Instant::now();
        let hf = enumerate(&seg, sp, &opts).expect("enumerate");
        let te = secs(t);
        let m4 = Moments::of_histogram(&hf);
        let sizes = Sizes::cube(n);
        let l_seg = auto_scale(m4.second, sizes);
        let l_for = auto_scale_for(&m4, 2, sizes);
        let m8 = m4.power(2);
        let rules: Vec<(String, f64)> = vec![
            ("paper 0.25".into(), 0.25),
            ("Auto (segment)".into(), l_seg),
            ("0.8 · Auto".into(), 0.8 * l_seg),
            ("1.25 · Auto".into(), 1.25 * l_seg),
            ("AutoFor(2)".into(), l_for),
        ];
        for (name, l) in rules {
            let t = Instant::now();
            let s = Series::fit_histogram(&hf, sizes, Scale::Fixed(l)).expect("fit");
            let tf = secs(t);
            let t = Instant::now();
            let r = Convolver::new().convolve(&s, &s);
            let tc = secs(t);
            let t = Instant::now();
            let b8 = r.bin_averages(&r8.grid);
            let tv = secs(t);
            let fit4 = s.bin_averages(&h4.grid).relative_l1_xy(&h4);
            let cut = r.truncate(sizes).bin_averages(&r8.grid);
            let proj = r.project(sizes, projection_scale(&m8, sizes)).bin_averages(&r8.grid);
            let (fx, cx, px) = (b8.relative_l1_xy(&r8), cut.relative_l1_xy(&r8), proj.relative_l1_xy(&r8));
            let total = te + tf + tc + tv;
            if total <= 2.0 {
                let what = format!("N = {n}, L rule {name} (L = {l:.4}), {total:.2} s");
                if fx < best_full.0 {
                    best_full = (fx, what.clone());
                }
                if cx < best_cut.0 {
                    best_cut = (cx, format!("{what}, plain truncation"));
                }
                if px < best_cut.0 {
                    best_cut = (px, format!("{what}, projection"));
                }
            }
            out(format!(
                "| {n} | {name} | {l:.4} | {fit4:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {te:.2} | {tf:.2} | {tc:.2} | {tv:.2} | {:.2} |",
                b8.relative_l1_xy(&r8),
                b8.relative_l1(&r8),
                cut.relative_l1_xy(&r8),
                cut.relative_l1(&r8),
                proj.relative_l1_xy(&r8),
                proj.relative_l1(&r8),
                te + tf + tc + tv
            ));
        }
    }
    out(String::new());
    out(format!(
        "Best within 2 s end to end (8 modules, xy): untruncated {:.4} ({}); reduced to N×N×N {:.4} ({}).",
        best_full.0, best_full.1, best_cut.0, best_cut.1
    ));
    // Longer chains: powers of the segment.
    out(String::new());
    out("Powers of the 4-module segment (N×N×N fit at `auto_scale_for(segment, 2, N)` from the fine histogram) against Monte Carlo references of B modules (`Chain::repeat` of the paper module; 8: 10^9 samples, 16 and 32: 3·10^8). \"cut\": binary squaring with plain truncation to N after each product (L = `auto_scale_for(segment, B/4, N)` so the final √(B/4)·L covers the result); \"proj\": each square kept whole, then projected onto N terms at `projection_scale` of that level's moments before the next square; \"last full\": the final square left untruncated (3(N−1)+1 terms). Time: enumerate + fit + all products + final evaluation, proj path. |E t|, sqrt(E r²): the result's mean offset from the origin and RMS radius (from `Moments::power`).".into());
    out(String::new());
    out("| B | N | noise xy | noise 3-D | |E t| | sqrt(E r²) | cut xy | proj xy | proj 3-D | last full xy | last full 3-D | time s |".into());
    out("|---|---|---|---|---|---|---|---|---|---|---|---|".into());
    for b in [8usize, 16, 32] {
        let chain = Chain::repeat(module.clone(), b);
        let (rb, nbxy, nb3, _) =
            if b == 8 { (r8.clone(), n8xy, n8, 0.0) } else { reference(&chain, 300_000_000, b as u64) };
        let mult = (b / 4) as u64;
        for n in if quick { vec![30] } else { vec![30, 40, 60] } {
            let sizes = Sizes::cube(n);
            let t = Instant::now();
            let hf = enumerate(&seg, sp, &opts).expect("enumerate");
            let m4 = Moments::of_histogram(&hf);
            let conv = Convolver::new();
            // proj path
            let mut r = Series::fit_histogram(&hf, sizes, Scale::Fixed(auto_scale_for(&m4, 2, sizes))).expect("fit");
            let mut level = 1u64;
            let mut proj = r.clone();
            while level < mult {
                let full = conv.convolve(&proj, &proj);
                level *= 2;
                r = full;
                proj = r.project(sizes, projection_scale(&m4.power(level), sizes));
            }
            let full_b = r.bin_averages(&rb.grid);
            let tt = secs(t);
            let proj_b = proj.bin_averages(&rb.grid);
            // cut path
            let mut c = Series::fit_histogram(&hf, sizes, Scale::Fixed(auto_scale_for(&m4, mult, sizes))).expect("fit");
            let mut lv = 1;
            while lv < mult {
                c = conv.convolve_truncated(&c, &c, Some(sizes));
                lv *= 2;
            }
            let mb = m4.power(mult);
            out(format!(
                "| {b} | {n} | {nbxy:.4} | {nb3:.4} | {:.3} | {:.3} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {tt:.2} |",
                mb.mean.norm(),
                mb.second.sqrt(),
                c.bin_averages(&rb.grid).relative_l1_xy(&rb),
                proj_b.relative_l1_xy(&rb),
                proj_b.relative_l1(&rb),
                full_b.relative_l1_xy(&rb),
                full_b.relative_l1(&rb),
            ));
        }
    }
    std::fs::write(
        concat!(env!("CARGO_MANIFEST_DIR"), "/docs/ACCURACY-hermite.md"),
        format!("# Hermite–Fourier accuracy study\n\n`cargo run --release --example hermite_accuracy` (examples/hermite_accuracy.rs). Machine: 2 cores.\n\n{md}"),
    )
    .expect("write docs/ACCURACY-hermite.md");
}
