//! The measured design cases of `docs/BENCHMARKS-design.md`, run through the `wsdensity`
//! binary exactly as a user would (slow: minutes; ignored by default):
//!
//! ```text
//! cargo test --release --test design_benchmark -- --ignored --nocapture
//! ```
//!
//! Environment: `WSD_DESIGN_SAMPLES` (Monte Carlo target samples, default 1e9),
//! `WSD_DESIGN_TIME` (search time limit per case in seconds, default 50: the final
//! re-evaluation at the default settings comes after the search, and the issue's 60 s is for
//! the whole command),
//! `WSD_DESIGN_OUT` (where to write the table, default `docs/BENCHMARKS-design.md`; its
//! pictures go beside it, and the summary between the `design-benchmark` markers of
//! `README.md` is rewritten when the table is the default one),
//! `WSD_BENCH_NOTE` (a sentence about the machine's state added to the table's header),
//! `WSD_DESIGN_CACHE` (where the Monte Carlo targets are kept between runs, default
//! `target/design-benchmark-cache`: a 10^9-sample target takes minutes and is the same every
//! run, so it is generated once, timed on its own, and reused; its name holds the code version of
//! `tests/common/code_version.rs`, so a changed sampler or `sample` command makes new targets).

#[path = "common/code_version.rs"]
mod code_version;

use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wsdensity"))
}

fn run(cmd: &mut Command) -> (String, f64) {
    let t = Instant::now();
    let out = cmd.output().expect("runs wsdensity");
    let secs = t.elapsed().as_secs_f64();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{cmd:?} failed:\n{text}\n{}", String::from_utf8_lossy(&out.stderr));
    (text, secs)
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn paper_spec(dir: &Path, name: &str, width: f64, min: f64, max: f64, mirrored: bool) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "name = \"{name}\"\n[grid]\ndx = 0.05\ndy = 0.05\nangles = 50\n[[module]]\nname = \"vgt\"\nkind = \"truss\"\n\
             width = {width}\nlegs = {{ states = 4, min = {min}, max = {max} }}\nmirrored = {mirrored}\n\
             [[chain]]\nmodule = \"vgt\"\ncount = 8\n"
        ),
    )
    .unwrap();
    p
}

/// Seconds at which every parameter was first within `tol` of the truth (a feasible
/// evaluation), and that evaluation's index.
fn first_within(design: &Value, truth: &[f64], tol: f64) -> Option<(usize, f64)> {
    design["evaluations"].as_array().unwrap().iter().find_map(|e| {
        let v: Vec<f64> = e["values"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        (e["score"].is_object() && v.iter().zip(truth).all(|(a, b)| (a - b).abs() <= tol))
            .then(|| (e["index"].as_u64().unwrap() as usize, e["seconds"].as_f64().unwrap()))
    })
}

struct Planted<'a> {
    label: &'a str,
    spec: PathBuf,
    target: PathBuf,
    vary: Vec<String>,
    truth: Vec<f64>,
    tol: f64,
}

struct CaseResult {
    ok: bool,
    summary: String,
    /// The search's and the final re-evaluation's methods.
    methods: String,
}

fn planted(p: &Planted, work: &Path, time: f64, md: &mut String) -> CaseResult {
    let out = work.join(format!("design-{}", p.label.replace(' ', "-")));
    let mut cmd = bin();
    cmd.arg("design").arg(&p.spec).arg("--target").arg(&p.target);
    for v in &p.vary {
        cmd.arg("--vary").arg(v);
    }
    cmd.args(["--evaluations", "1000", "--time-limit", &time.to_string(), "--out"]).arg(&out);
    let (stdout, wall) = run(&mut cmd);
    println!("{stdout}");
    let d = json(&out.join("design.json"));
    let best: Vec<f64> = d["best"]["values"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let errs: Vec<f64> = best.iter().zip(&p.truth).map(|(a, b)| (a - b).abs()).collect();
    let xy = d["best"]["xy_l1"].as_f64().unwrap();
    let first = first_within(&d, &p.truth, p.tol);
    let search = d["search_seconds"].as_f64().unwrap();
    let ok = errs.iter().all(|e| *e <= p.tol) && xy <= 0.005 && wall <= 60.0;
    let _ = writeln!(
        md,
        "| {} | {} | {} | {} | {} | {:.3}% → {:.3}% | {:.3}% | {} | {:.1} | {:.1} | {} | {} |",
        p.label,
        p.vary.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(" "),
        p.truth.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(", "),
        best.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
        errs.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
        100.0 * d["start"]["objective"].as_f64().unwrap(),
        100.0 * d["best"]["objective"].as_f64().unwrap(),
        100.0 * xy,
        d["evaluation_count"],
        search,
        wall,
        first.map(|(i, s)| format!("#{i} at {s:.1} s")).unwrap_or_else(|| "never".into()),
        if ok { "yes" } else { "**no**" },
    );
    let summary = format!(
        "{}: found {} (truth {}), xy L1 {:.2}%, {:.0} s wall{}",
        p.label,
        best.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
        p.truth.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(", "),
        100.0 * xy,
        wall,
        if ok { "" } else { " (criteria missed)" }
    );
    let methods = format!(
        "{}: search by {}; final re-evaluation by {}.",
        p.label,
        d["search_method"]["describe"].as_str().unwrap_or("?"),
        d["final_method"]["describe"].as_str().unwrap_or("?")
    );
    CaseResult { ok, summary, methods }
}

#[test]
#[ignore = "minutes: writes docs/BENCHMARKS-design.md"]
fn design_benchmark() {
    let samples: u64 =
        std::env::var("WSD_DESIGN_SAMPLES").ok().and_then(|s| s.parse::<f64>().ok()).unwrap_or(1e9) as u64;
    let time: f64 = std::env::var("WSD_DESIGN_TIME").ok().and_then(|s| s.parse().ok()).unwrap_or(50.0);
    let default_md = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs").join("BENCHMARKS-design.md");
    let out_md = std::env::var("WSD_DESIGN_OUT").map(PathBuf::from).unwrap_or_else(|_| default_md.clone());
    let pictures = out_md.parent().unwrap_or(Path::new(".")).to_path_buf();
    let started = Instant::now();
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Design for a prescribed density: measured cases\n\n\
         Written by `cargo test --release --test design_benchmark -- --ignored --nocapture`\n\
         (`tests/design_benchmark.rs`; env `WSD_DESIGN_SAMPLES` = {samples}, `WSD_DESIGN_TIME` = {time} s).\n\
         Every case runs the `wsdensity` binary as a user would; seeds: Monte Carlo targets 7,\n\
         optimiser 1 (the default). Machine: {} cores; load average at the start: {} (at the end:\n\
         see the last line; it counts every runnable process, whatever its priority).{}\n",
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        load.split_whitespace().take(3).collect::<Vec<_>>().join(" "),
        std::env::var("WSD_BENCH_NOTE").map(|n| format!(" {n}")).unwrap_or_default()
    );
    // 1. Planted recovery against Monte Carlo targets of the paper's arm.
    let _ = writeln!(
        md,
        "## 1. Planted recovery (paper's 8-module arm, Monte Carlo target)\n\n\
         Target: `wsdensity sample SPEC -n {samples} --seed 7` of the true design. Search: the\n\
         design command with `--evaluations 1000 --time-limit {time}`, each evaluation by the\n\
         search method `design` chooses (printed below the table, from `design.json`); the\n\
         best design is re-evaluated at the default `workspace` settings and compared with the\n\
         target. \"objective\" is the relative L1 distance of the unit-mass 3-D densities (start →\n\
         best, final settings), \"xy L1\" the same for the xy-marginals (criterion ≤ 0.5%);\n\
         \"within 0.002\" is the first evaluation with every parameter within 0.002 of the truth;\n\
         \"met\" is every parameter within 0.002, xy L1 ≤ 0.5% and the whole command (search and\n\
         final re-evaluation) within 60 s wall-clock.\n\n\
         | case | varied | truth | found | abs. error | objective (3-D) | xy L1 | evaluations | search s | wall s | within 0.002 | met |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut all_ok = true;
    let cache = std::env::var("WSD_DESIGN_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|_| Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join("design-benchmark-cache"));
    std::fs::create_dir_all(&cache).unwrap();
    let mut targets: Vec<(bool, f64, Option<f64>)> = Vec::new();
    let mut summary: Vec<String> = Vec::new();
    let mut methods: Vec<String> = Vec::new();
    for (label, mirrored, width_free) in
        [("legs", false, false), ("legs and width", false, true), ("mirrored legs", true, false)]
    {
        let truth_spec = paper_spec(w, &format!("truth-{}", mirrored as u8), 0.2, 0.15, 0.25, mirrored);
        // Keyed by the code version too: a changed sampler or `sample` command makes new targets.
        let version = code_version::key(code_version::SAMPLE_COMMAND);
        let target = cache.join(format!("target-mirrored{}-n{samples}-seed7-{version}", mirrored as u8));
        if !target.join("density.json").exists() {
            let (_, secs) = run(bin()
                .arg("sample")
                .arg(&truth_spec)
                .args(["-n", &samples.to_string(), "--seed", "7", "--out"])
                .arg(&target));
            println!("target {} in {secs:.1} s", target.display());
        }
        let meta = json(&target.join("density.json"));
        if !targets.iter().any(|(m, _, _)| *m == mirrored) {
            targets.push((mirrored, meta["seconds"].as_f64().unwrap_or(f64::NAN), meta["noise_l1_xy"].as_f64()));
        }
        let start_width = if width_free { 0.18 } else { 0.2 };
        let spec = paper_spec(w, &format!("start-{label}").replace(' ', "-"), start_width, 0.17, 0.23, mirrored);
        let mut vary = vec!["vgt.legs.min=0.10..0.30".to_string(), "vgt.legs.max=0.10..0.30".to_string()];
        let mut truth = vec![0.15, 0.25];
        if width_free {
            vary.push("vgt.width=0.10..0.30".into());
            truth.push(0.2);
        }
        let r = planted(&Planted { label, spec, target, vary, truth, tol: 0.002 }, w, time, &mut md);
        all_ok &= r.ok;
        summary.push(r.summary);
        methods.push(r.methods);
        if label == "legs" {
            std::fs::copy(w.join("design-legs").join("design.png"), pictures.join("design-planted.png")).unwrap();
        }
    }
    let _ = writeln!(md);
    for m in &methods {
        let _ = writeln!(md, "- {m}");
    }
    for (mirrored, secs, noise) in &targets {
        let _ = writeln!(
            md,
            "\nTarget {} (generated once, kept in `WSD_DESIGN_CACHE`, not part of the search times): \
             {samples} samples in {secs:.1} s, expected own noise {} in the xy-marginal.",
            if *mirrored { "mirrored" } else { "plain" },
            noise.map(|n| format!("{:.3}%", 100.0 * n)).unwrap_or_else(|| "?".into()),
        );
    }

    // 2. Region.
    let paper = paper_spec(w, "paper", 0.2, 0.15, 0.25, false);
    let ws_paper = w.join("ws-paper");
    run(bin().arg("workspace").arg(&paper).arg("--out").arg(&ws_paper));
    let in_box = |x: f64, y: f64| (0.8 - 1e-9..=1.2 + 1e-9).contains(&x) && (0.4 - 1e-9..=0.8 + 1e-9).contains(&y);
    // The angle bins at which the paper's design reaches every (x, y) bin of the box (the
    // objective's rule: a bin is reached when its value exceeds 1e-9 of the largest).
    let (hp, _) = wsdensity::output::read_histogram(&ws_paper).unwrap();
    let n_theta = hp.grid.n_theta();
    let vmax = hp.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let reached: Vec<bool> = (0..n_theta)
        .map(|k| {
            (0..hp.grid.nx).all(|i| {
                (0..hp.grid.ny)
                    .all(|j| !in_box(hp.grid.x_centre(i), hp.grid.y_centre(j)) || hp.values[[i, j, k]] > 1e-9 * vmax)
            })
        })
        .collect();
    // The longest circular run of such angles.
    let (mut run_start, mut run_len) = (0usize, 0usize);
    for k0 in 0..n_theta {
        let len = (0..n_theta).take_while(|d| reached[(k0 + d) % n_theta]).count();
        if len > run_len {
            (run_start, run_len) = (k0, len);
        }
    }
    let dth = std::f64::consts::TAU / n_theta as f64;
    let (region, theta_note, ks): (String, String, Vec<usize>) = if run_len == n_theta {
        ("0.8..1.2,0.4..0.8".into(), "all θ".into(), (0..n_theta).collect())
    } else {
        assert!(run_len > 0, "the paper's design reaches the whole box at no angle");
        let (t0, t1) = ((run_start as f64 - 0.4) * dth, ((run_start + run_len - 1) as f64 + 0.4) * dth);
        (
            format!("0.8..1.2,0.4..0.8,{t0:.6}..{t1:.6}"),
            format!(
                "θ ∈ [{:.3}, {:.3}] rad ({run_len} of {n_theta} angle bins: the longest run of angles at which \
                 the paper's design reaches every (x, y) bin of the box; at the other angles part of the box \
                 is unreached, density 0, which no factor raises)",
                t0, t1
            ),
            (run_start..run_start + run_len).map(|k| k % n_theta).collect(),
        )
    };
    let _ = writeln!(
        md,
        "\n## 2. Region: raise the density where the paper's arm is thin\n\n\
         Box x ∈ [0.8, 1.2], y ∈ [0.4, 0.8], {theta_note}: `--region {region} --objective region\n\
         --aggregate min --require-reach`, legs' min, max and the width free (0.10..0.30), from the\n\
         paper's design, `--evaluations 1000 --time-limit {time}`. \"confirmed\" is the minimum density over the box's bins read\n\
         from independent `wsdensity workspace` runs (default settings) of the paper's spec and of\n\
         the written `design.toml`.\n"
    );
    let rout = w.join("design-region");
    let region_cmd = |reach: bool| {
        let mut c = bin();
        c.arg("design").arg(&paper).args(["--objective", "region", "--region", &region]);
        if reach {
            c.arg("--require-reach");
        }
        c.args([
            "--vary",
            "vgt.legs.min=0.10..0.30",
            "--vary",
            "vgt.legs.max=0.10..0.30",
            "--vary",
            "vgt.width=0.10..0.30",
        ])
        .args(["--evaluations", "1000", "--time-limit", &time.to_string(), "--out"])
        .arg(&rout);
        c
    };
    let t = Instant::now();
    let first = region_cmd(true).output().unwrap();
    let (stdout, wall) = if first.status.success() {
        (String::from_utf8_lossy(&first.stdout).into_owned(), t.elapsed().as_secs_f64())
    } else {
        let e = String::from_utf8_lossy(&first.stderr).into_owned();
        assert!(e.contains("start design is infeasible"), "{e}");
        let _ = writeln!(
            md,
            "With `--require-reach` the start is infeasible by the search method ({}): run without it.\n",
            e.trim()
        );
        run(&mut region_cmd(false))
    };
    println!("{stdout}");
    let d = json(&rout.join("design.json"));
    let min_over_box = |dir: &Path| -> f64 {
        let (h, _) = wsdensity::output::read_histogram(dir).unwrap();
        let g = h.grid;
        let mut m = f64::INFINITY;
        for i in 0..g.nx {
            for j in 0..g.ny {
                if in_box(g.x_centre(i), g.y_centre(j)) {
                    for &k in &ks {
                        m = m.min(h.values[[i, j, k]].max(0.0) * h.log_factor.exp());
                    }
                }
            }
        }
        m
    };
    let before = min_over_box(&ws_paper);
    let ws_design = w.join("ws-design");
    run(bin().arg("workspace").arg(rout.join("design.toml")).arg("--out").arg(&ws_design));
    let after = min_over_box(&ws_design);
    let s0 = d["start"]["objective"].as_f64().unwrap();
    let s1 = d["best"]["objective"].as_f64().unwrap();
    let vals: Vec<String> =
        d["best"]["values"].as_array().unwrap().iter().map(|v| format!("{:.4}", v.as_f64().unwrap())).collect();
    let _ = writeln!(
        md,
        "| found legs.min, legs.max, width | min density start → best (design) | factor | confirmed: min density paper → design.toml | factor | evaluations | infeasible | search s | wall s |\n\
         |---|---|---|---|---|---|---|---|---|\n\
         | {} | {s0:.4e} → {s1:.4e} | ×{:.2} | {before:.4e} → {after:.4e} | ×{:.2} | {} | {} | {:.1} | {wall:.1} |",
        vals.join(", "),
        s1 / s0,
        after / before,
        d["evaluation_count"],
        d["infeasible"],
        d["search_seconds"].as_f64().unwrap(),
    );
    let _ = writeln!(
        md,
        "\n- search by {}; final re-evaluation by {}; densities in frames per length²·radian.",
        d["search_method"]["describe"].as_str().unwrap_or("?"),
        d["final_method"]["describe"].as_str().unwrap_or("?")
    );
    std::fs::copy(rout.join("design.png"), pictures.join("design-region.png")).unwrap();
    let agree = (after - s1).abs() <= 1e-9 * s1 && (before - s0).abs() <= 1e-9 * s0;
    all_ok &= agree && s1 > s0;
    summary.push(format!(
        "region x ∈ [0.8, 1.2], y ∈ [0.4, 0.8], {}: minimum density ×{:.2}, confirmed by `wsdensity workspace design.toml`: ×{:.2}",
        if run_len == n_theta { "all θ".to_string() } else { format!("{run_len} of {n_theta} angle bins") },
        s1 / s0,
        after / before
    ));
    let _ = writeln!(
        md,
        "\nThe independent runs {} the design's figures (each to 1e-9).\n",
        if agree { "confirm" } else { "**do not confirm**" }
    );

    // 3. Mixed chain.
    let _ = writeln!(
        md,
        "\n## 3. Mixed chain: a revolute length and a prismatic extension\n\n\
         `examples/mixed-chain.toml` (two trusses, two mirrored trusses, revolute elbow, prismatic\n\
         slide, table tool). Target: its exact enumeration (`wsdensity enumerate`). Start: elbow\n\
         length 0.25 and slide extension [1] 0.07 instead of 0.15 and 0.1; bounds 0.05..0.30 and\n\
         0.02..0.14. Search by exact enumeration (the chain is small).\n\n\
         | case | varied | truth | found | abs. error | objective (3-D) | xy L1 | evaluations | search s | wall s | within 0.002 | met |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mixed_target = w.join("target-mixed");
    run(bin().arg("enumerate").arg(examples.join("mixed-chain.toml")).arg("--out").arg(&mixed_target));
    let text = std::fs::read_to_string(examples.join("mixed-chain.toml")).unwrap();
    let start = text
        .replace("length = 0.15", "length = 0.25")
        .replace("extensions = [0.05, 0.1, 0.15]", "extensions = [0.05, 0.07, 0.15]");
    assert_ne!(start, text);
    std::fs::write(w.join("mixed-start.toml"), start).unwrap();
    std::fs::copy(examples.join("tool-states.csv"), w.join("tool-states.csv")).unwrap();
    let r = planted(
        &Planted {
            label: "mixed chain",
            spec: w.join("mixed-start.toml"),
            target: mixed_target,
            vary: vec!["elbow.length=0.05..0.30".into(), "slide.extensions[1]=0.02..0.14".into()],
            truth: vec![0.15, 0.1],
            tol: 0.002,
        },
        w,
        time,
        &mut md,
    );
    all_ok &= r.ok;
    summary.push(r.summary);
    let _ = writeln!(md, "\n- {}", r.methods);
    let end_load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let _ = writeln!(
        md,
        "\n![design.png of the planted case (legs): objective per evaluation, target, start and result](design-planted.png)\n\n\
         ![design.png of the region case: objective per evaluation, the region, the paper's design and the result](design-region.png)\n\n\
         All criteria met: {}. Whole benchmark: {:.0} s; load average at the end: {}.",
        if all_ok { "yes" } else { "no (see the rows above)" },
        started.elapsed().as_secs_f64(),
        end_load.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    );
    std::fs::write(&out_md, &md).unwrap();
    println!("{md}");
    if out_md == default_md {
        readme_summary(&summary, all_ok);
    }
}

/// Rewrites the generated lines between the `design-benchmark` markers of README.md.
fn readme_summary(lines: &[String], all_ok: bool) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let (open, close) =
        ("<!-- design-benchmark: generated by tests/design_benchmark.rs -->", "<!-- /design-benchmark -->");
    let (Some(a), Some(b)) = (text.find(open), text.find(close)) else {
        println!("README.md has no design-benchmark markers; not updated");
        return;
    };
    let mut block = format!(
        "{open}\nMeasured by the benchmark ([docs/BENCHMARKS-design.md](docs/BENCHMARKS-design.md); all criteria met: {}):\n\n",
        if all_ok { "yes" } else { "no" }
    );
    for l in lines {
        let _ = writeln!(block, "- {l}");
    }
    block.push_str("\n![design.png: objective history, target, start and result](docs/design-planted.png)\n");
    let new = format!("{}{block}{}", &text[..a], &text[b..]);
    std::fs::write(&path, new).unwrap();
}
