//! Tests that kill deliberate bugs the rest of the suite let through (`docs/mutants.md` lists
//! which test kills which mutant). Each compares a fast path with an independent, obviously
//! correct twin: exact enumeration, a hand-written bin-centre convolution, `truss_pose` itself,
//! closed-form bin averages.

mod common;

use common::build::{paper_truss, revolute};
use std::collections::HashMap;
use std::sync::Arc;
use wsdensity::convolution::{self, Kernel, Options, coarsen_axes};
use wsdensity::enumerate::{EnumerateOptions, enumerate};
use wsdensity::grid::{Grid, Spacing, angle_index};
use wsdensity::hermite::{Scale, Truncation};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::truss::{Legs, truss_pose};
use wsdensity::manipulator::{Chain, Module, ModuleKind, linspace};
use wsdensity::sample::{BLOCK, SampleOptions, sample};
use wsdensity::se2::Pose;
use wsdensity::spec::Spec;
use wsdensity::workspace::{Limits, Method, workspace};

fn exact(chain: &Chain, spacing: Spacing) -> Histogram {
    enumerate(chain, spacing, &EnumerateOptions::default()).unwrap()
}

/// Monte Carlo against exact enumeration: the mass is exact and the actual L1 error lies
/// within 30% of the reported expected noise (3-D and xy).
fn assert_sampler_matches(chain: &Chain, spacing: Spacing, samples: u64, seed: u64) {
    let ex = exact(chain, spacing);
    let mc = sample(chain, spacing, &SampleOptions { samples, seed, ..Default::default() }).unwrap();
    assert!((mc.histogram.mass() / ex.mass() - 1.0).abs() < 1e-12);
    let (l1, l1_xy) = (mc.histogram.relative_l1(&ex), mc.histogram.relative_l1_xy(&ex));
    assert!(l1 < 1.3 * mc.noise_l1 && l1 > 0.7 * mc.noise_l1, "3-D L1 {l1} vs expected noise {}", mc.noise_l1);
    assert!(l1_xy < 1.3 * mc.noise_l1_xy && l1_xy > 0.5 * mc.noise_l1_xy, "xy L1 {l1_xy} vs {}", mc.noise_l1_xy);
}

/// Three *different* 256-angle links: every piece table a power of two (the sampler's
/// one-word fast path), one piece per module (256² > 2^15), and composition order matters
/// (the links differ in length and range). 2^24 configurations, exact in well under a second.
#[test]
fn sampler_fast_path_matches_enumeration_of_three_different_links() {
    let chain = Chain::new(vec![
        Arc::new(revolute("a", 0.3, 256, -1.2, 1.0)),
        Arc::new(revolute("b", 0.2, 256, -0.9, 1.4)),
        Arc::new(revolute("c", 0.12, 256, -1.5, 1.5)),
    ]);
    assert_sampler_matches(&chain, Spacing { dx: 0.04, dy: 0.04, angles: 24 }, 4_000_000, 5);
}

/// `[truss(4); 3]`: two power-of-two pieces (4096 and 64 frames) sharing one random word.
#[test]
fn sampler_fast_path_matches_enumeration_of_three_paper_trusses() {
    let chain = Chain::repeat(paper_truss(4), 3);
    assert_sampler_matches(&chain, Spacing { dx: 0.05, dy: 0.05, angles: 36 }, 2_000_000, 9);
}

/// The Monte Carlo result depends on the seed and sample count only: a 1-thread and a
/// 2-thread pool give bit-identical histograms (several generator blocks).
#[test]
fn sampler_is_independent_of_the_thread_count() {
    let chain = Chain::new(vec![Arc::new(paper_truss(3)), Arc::new(revolute("r", 0.1, 7, -0.5, 0.5))]);
    let opts = SampleOptions { samples: 3 * BLOCK + 17, seed: 21, ..Default::default() };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| sample(&chain, Spacing::default(), &opts)).unwrap()
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.histogram.grid, two.histogram.grid);
    assert!(one.histogram.values.iter().zip(&two.histogram.values).all(|(a, b)| a.to_bits() == b.to_bits()));
}

/// `Module::truss` with a different range on every leg, plain and mirrored, state by state
/// against `truss_pose` (state order: left slowest, then right, diagonal fastest).
#[test]
fn per_leg_and_mirrored_trusses_match_truss_pose() {
    let (l, r, d) = (linspace(2, 0.15, 0.2), linspace(3, 0.17, 0.24), linspace(4, 0.2, 0.27));
    for mirrored in [false, true] {
        let m = Module::truss("t", 0.2, &l, &r, &d, mirrored).unwrap();
        assert_eq!(m.kind, ModuleKind::Truss { width: 0.2, mirrored });
        assert_eq!(m.len(), 24);
        for (a, &left) in l.iter().enumerate() {
            for (b, &right) in r.iter().enumerate() {
                for (c, &diagonal) in d.iter().enumerate() {
                    let want = truss_pose("t", 0.2, Legs { left, right, diagonal }, mirrored).unwrap();
                    assert_eq!(
                        m.states[(a * 3 + b) * 4 + c],
                        want,
                        "mirrored {mirrored}, legs {left} {right} {diagonal}"
                    );
                }
            }
        }
    }
}

/// A spec's per-leg ranges and `mirrored = true` reach the module (also the shipped example).
#[test]
fn spec_per_leg_and_mirrored_settings_reach_the_module() {
    let text = "name = \"m\"\n[[module]]\nname = \"t\"\nkind = \"truss\"\nwidth = 0.2\nmirrored = true\n\
                left = { states = 2, min = 0.15, max = 0.2 }\nright = { states = 3, min = 0.17, max = 0.24 }\n\
                diagonal = { states = 4, min = 0.2, max = 0.27 }\n";
    let spec = Spec::parse(text, "m.toml", std::path::Path::new(".")).unwrap();
    let (l, r, d) = (linspace(2, 0.15, 0.2), linspace(3, 0.17, 0.24), linspace(4, 0.2, 0.27));
    assert_eq!(*spec.modules[0], Module::truss("t", 0.2, &l, &r, &d, true).unwrap());
    let want = truss_pose("t", 0.2, Legs { left: l[1], right: r[2], diagonal: d[3] }, true).unwrap();
    assert_eq!(spec.modules[0].states[(3 + 2) * 4 + 3], want);

    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mixed = Spec::from_file(&dir.join("mixed-chain.toml")).unwrap();
    let m = mixed.modules.iter().find(|m| m.name == "vgt-mirrored").unwrap();
    let (l, d) = (linspace(3, 0.16, 0.24), linspace(2, 0.2, 0.26));
    assert_eq!(**m, Module::truss("vgt-mirrored", 0.2, &l, &l, &d, true).unwrap());
}

/// A chain of two *different* segments (two trusses, then two revolute elbows) through the
/// workspace pipeline against exact enumeration: the convolution methods must compose the
/// segments base first. Bounds are a small multiple of the measured errors (printed).
#[test]
fn workspace_of_different_segments_matches_enumeration() {
    let elbow = Arc::new(revolute("elbow", 0.15, 9, -0.6, 0.6));
    let vgt = Arc::new(paper_truss(3));
    let chain = Chain::new(vec![vgt.clone(), vgt, elbow.clone(), elbow]);
    let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
    let ex = workspace(&chain, spacing, Method::Enumerate, &Limits::default()).unwrap().histogram;
    // (method, xy bound, 3-D bound); measured xy 9.20%, 4.45%, 9.83%; 3-D 16.9%, 12.3%, 22.3%.
    let cases = [
        (Method::Discrete { segment: Some(2), refine: 1, refine_theta: None, kernel: Kernel::Bilinear }, 0.11, 0.2),
        (
            Method::Discrete { segment: Some(2), refine: 2, refine_theta: Some(3), kernel: Kernel::MomentCorrected },
            0.055,
            0.15,
        ),
        (
            Method::Hermite {
                segment: Some(2),
                order: 16,
                scale: Scale::Auto,
                truncate: None,
                truncation: Truncation::Project,
                exact_frames: false,
            },
            0.12,
            0.27,
        ),
    ];
    for (method, bound_xy, bound_3d) in cases {
        let ws = workspace(&chain, spacing, method, &Limits::default()).unwrap();
        assert_eq!(ws.convolutions, 1);
        let (e3, exy) = (ws.histogram.relative_l1(&ex), ws.histogram.relative_l1_xy(&ex));
        eprintln!("{}: xy {exy:.5}, 3-D {e3:.5}", method.describe());
        assert!(exy < bound_xy && e3 < bound_3d, "{}: xy {exy}, 3-D {e3}", method.describe());
    }
}

/// The Hermite pipeline (fit → binary power → projection → bin averages) on the paper's
/// 4-module arm (2^24 configurations, exact) held to a measured accuracy bound.
#[test]
fn hermite_pipeline_accuracy_on_the_paper_half_arm() {
    let chain = Chain::repeat(paper_truss(4), 4);
    let spacing = Spacing::default();
    let ex = exact(&chain, spacing);
    // (cut, xy bound, mass tolerance); measured xy 1.68% and 7.17%, mass −0.59% and −1.27%.
    for (truncate, bound, mass_tol) in [(None, 0.02, 0.008), (Some(24), 0.085, 0.016)] {
        let method = Method::Hermite {
            segment: Some(2),
            order: 24,
            scale: Scale::Auto,
            truncate,
            truncation: Truncation::Project,
            exact_frames: false,
        };
        let ws = workspace(&chain, spacing, method, &Limits::default()).unwrap();
        let (e3, exy) = (ws.histogram.relative_l1(&ex), ws.histogram.relative_l1_xy(&ex));
        let mass = ws.histogram.mass() / ex.mass();
        eprintln!("{}: xy {exy:.5}, 3-D {e3:.5}, mass {mass}", method.describe());
        assert!(exy < bound && (mass - 1.0).abs() < mass_tol, "{}: xy {exy}, mass {mass}", method.describe());
    }
}

/// The bin-centre model written out independently of the convolution code: every pair of
/// non-empty bins composed with `Pose::compose`, the product's mass spread by bilinear weights
/// computed here, against the public `convolve` (FFT path) bin by bin.
#[test]
fn public_convolve_matches_an_independent_bin_centre_twin() {
    let spacing = Spacing { dx: 0.05, dy: 0.04, angles: 12 };
    let make = |i0, nx, j0, ny, seed: u64| {
        let mut h = Histogram::zeros(Grid { spacing, i0, nx, j0, ny });
        let mut rng = common::rng::TestRng::new(seed);
        for v in h.values.iter_mut() {
            let s = rng.next_u64();
            // About a third of the bins empty, the rest of varied size.
            *v = if s % 3 == 0 { 0.0 } else { (s >> 40) as f64 / (1u64 << 24) as f64 };
        }
        h
    };
    let (a, b) = (make(-2, 4, 1, 3, 1), make(-1, 3, 2, 4, 2));
    let vol = a.grid.bin_volume();
    let dtheta = spacing.dtheta();
    let mut twin: HashMap<(i64, i64, usize), f64> = HashMap::new();
    for ((ai, aj, k), &va) in a.values.indexed_iter() {
        for ((bi, bj, l), &vb) in b.values.indexed_iter() {
            if va == 0.0 || vb == 0.0 {
                continue;
            }
            let pa = Pose::new(a.grid.x_centre(ai), a.grid.y_centre(aj), k as f64 * dtheta);
            let pb = Pose::new(b.grid.x_centre(bi), b.grid.y_centre(bj), l as f64 * dtheta);
            let p = pa.compose(&pb);
            let m = angle_index(p.theta, spacing.angles);
            let (qx, qy) = (p.x / spacing.dx, p.y / spacing.dy);
            let (fx, fy) = (qx.floor(), qy.floor());
            let (tx, ty) = (qx - fx, qy - fy);
            let mass = va * vol * vb * vol;
            for (di, wx) in [(0, 1.0 - tx), (1, tx)] {
                for (dj, wy) in [(0, 1.0 - ty), (1, ty)] {
                    *twin.entry((fx as i64 + di, fy as i64 + dj, m)).or_default() += mass * wx * wy;
                }
            }
        }
    }
    let c = convolution::convolve(&a, &b, &Options::default()).unwrap();
    let total = a.mass() * b.mass();
    assert!((c.mass() / total - 1.0).abs() < 1e-12);
    let mut seen = 0.0;
    for ((i, j, k), &v) in c.values.indexed_iter() {
        let key = (c.grid.i0 + i as i64, c.grid.j0 + j as i64, k);
        let want = twin.get(&key).copied().unwrap_or(0.0);
        seen += want;
        assert!((v * vol - want).abs() < 1e-12 * total, "bin {key:?}: {} vs twin {want}", v * vol);
    }
    assert!((seen / total - 1.0).abs() < 1e-12, "the twin puts mass outside the output grid");
}

/// Coarsening a θ-dependent density: odd θ ratios sum nested fine angle bins exactly
/// (periodically), even ones reproduce exact bin averages of a density quadratic in θ.
#[test]
fn coarsen_handles_theta_dependent_densities() {
    let g = Grid { spacing: Spacing { dx: 0.05, dy: 0.05, angles: 36 }, i0: -1, nx: 3, j0: 0, ny: 2 };
    let mut h = Histogram::zeros(g);
    for ((i, j, k), v) in h.values.indexed_iter_mut() {
        *v = (1 + i + 2 * j) as f64 * (((k * 7919) % 13) as f64 + 1.0);
    }
    let c = coarsen_axes(&h, 1, 1, 3).unwrap();
    assert_eq!((c.grid.i0, c.grid.nx, c.grid.j0, c.grid.ny, c.grid.spacing.angles), (-1, 3, 0, 2, 12));
    for ((i, j, m), &v) in c.values.indexed_iter() {
        // Coarse angle bin m (centre m·3δ) holds fine bins 3m − 1, 3m, 3m + 1 (mod 36).
        let want: f64 = [35, 0, 1].iter().map(|d| h.values[[i, j, (3 * m + d) % 36]]).sum::<f64>() / 3.0;
        assert!((v - want).abs() < 1e-12 * want, "bin {i} {j} {m}: {v} vs {want}");
    }
    // Even ratio: g(θ) = 1 + 0.3θ + 0.05θ² on the unrolled angle range [−δ/2, 2π − δ/2); fine
    // values are its exact bin averages; coarse bins away from the seam must be exact too.
    let prim = |t: f64| t + 0.15 * t * t + 0.05 * t * t * t / 3.0;
    let avg = |lo: f64, hi: f64| (prim(hi) - prim(lo)) / (hi - lo);
    let fine = g.spacing.dtheta();
    for ((_, _, k), v) in h.values.indexed_iter_mut() {
        let t = k as f64 * fine;
        *v = avg(t - fine / 2.0, t + fine / 2.0);
    }
    let c = coarsen_axes(&h, 1, 1, 2).unwrap();
    let coarse = c.grid.spacing.dtheta();
    for ((i, j, m), &v) in c.values.indexed_iter() {
        if (2..16).contains(&m) {
            let t = m as f64 * coarse;
            let want = avg(t - coarse / 2.0, t + coarse / 2.0);
            assert!((v - want).abs() < 1e-12, "bin {i} {j} {m}: {v} vs {want}");
        }
    }
}

/// Cached references (Monte Carlo histograms of the accuracy study and the design benchmark,
/// IK optima) are named by `common::code_version::key`: it must change with any source file's
/// path or contents and be stable otherwise, or a changed sampler would reuse stale references.
#[test]
fn code_version_keys_change_with_the_sources() {
    use common::code_version::{IK, SAMPLE_COMMAND, SAMPLER, key};
    let a = key(&[("src/x.rs", "fn a() {}"), ("src/y.rs", "")]);
    assert_eq!(a, key(&[("src/x.rs", "fn a() {}"), ("src/y.rs", "")]));
    assert_ne!(a, key(&[("src/x.rs", "fn b() {}"), ("src/y.rs", "")]));
    assert_ne!(a, key(&[("src/z.rs", "fn a() {}"), ("src/y.rs", "")]));
    assert_ne!(a, key(&[("src/x.rs", "fn a() {}")]));
    // Path and contents are separated: moving a character across the boundary changes the key.
    assert_ne!(key(&[("ab", "c")]), key(&[("a", "bc")]));
    let prefix = concat!("v", env!("CARGO_PKG_VERSION"), "-");
    for files in [SAMPLER, SAMPLE_COMMAND, IK] {
        let k = key(files);
        assert!(k.starts_with(prefix) && k.len() == prefix.len() + 16, "{k}");
        assert!(files.iter().all(|(path, text)| path.starts_with("src/") && !text.is_empty()));
    }
    assert!(SAMPLER.iter().any(|(p, text)| *p == "src/sample.rs" && text.contains("pub fn sample(")));
    assert_ne!(key(SAMPLER), key(SAMPLE_COMMAND));
}
