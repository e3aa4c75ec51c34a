//! The measured design cases of `docs/BENCHMARKS-design.md`, run through the `wsdensity`
//! binary exactly as a user would (slow: minutes; ignored by default):
//!
//! ```text
//! cargo test --release --test design_benchmark -- --ignored --nocapture
//! ```
//!
//! Environment: `WSD_DESIGN_SAMPLES` (Monte Carlo target samples, default 1e9),
//! `WSD_DESIGN_TIME` (search time limit per case in seconds, default 60),
//! `WSD_DESIGN_OUT` (where to write the table, default `docs/BENCHMARKS-design.md`).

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

fn planted(p: &Planted, work: &Path, time: f64, md: &mut String) -> bool {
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
    let ok = errs.iter().all(|e| *e <= p.tol) && xy <= 0.005;
    let _ = writeln!(
        md,
        "| {} | {} | {} | {} | {} | {:.3}% → {:.3}% | {:.3}% | {} | {:.1} | {:.1} | {} |",
        p.label,
        p.vary.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(" "),
        p.truth.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(", "),
        best.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
        errs.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
        100.0 * d["start"]["objective"].as_f64().unwrap(),
        100.0 * d["best"]["objective"].as_f64().unwrap(),
        100.0 * xy,
        d["evaluation_count"],
        d["search_seconds"].as_f64().unwrap(),
        wall,
        first.map(|(i, s)| format!("#{i} at {s:.1} s")).unwrap_or_else(|| "never".into()),
    );
    ok
}

#[test]
#[ignore = "minutes: writes docs/BENCHMARKS-design.md"]
fn design_benchmark() {
    let samples: u64 =
        std::env::var("WSD_DESIGN_SAMPLES").ok().and_then(|s| s.parse::<f64>().ok()).unwrap_or(1e9) as u64;
    let time: f64 = std::env::var("WSD_DESIGN_TIME").ok().and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let out_md = std::env::var("WSD_DESIGN_OUT").unwrap_or_else(|_| "docs/BENCHMARKS-design.md".into());
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Design for a prescribed density: measured cases\n\n\
         Written by `cargo test --release --test design_benchmark -- --ignored --nocapture`\n\
         (`tests/design_benchmark.rs`; env `WSD_DESIGN_SAMPLES` = {samples}, `WSD_DESIGN_TIME` = {time} s).\n\
         Every case runs the `wsdensity` binary as a user would. Machine: 2 cores, **shared with\n\
         seven other engineers' builds** (load average at the start: {}), so times are inflated;\n\
         rerun the command on an idle machine for real figures.\n",
        load.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    );
    // 1. Planted recovery against Monte Carlo targets of the paper's arm.
    let _ = writeln!(
        md,
        "## 1. Planted recovery (paper's 8-module arm, Monte Carlo target)\n\n\
         Target: `wsdensity sample SPEC -n {samples} --seed 7` of the true design. Search: the\n\
         design command with `--evaluations 1000 --time-limit {time}`, each evaluation by discrete\n\
         convolution on the spec's grid (4-module segments, R = 1, moment-corrected kernel); the\n\
         best design is re-evaluated at the default `workspace` settings and compared with the\n\
         target. \"objective\" is the relative L1 distance of the unit-mass 3-D densities (start →\n\
         best, final settings), \"xy L1\" the same for the xy-marginals (criterion ≤ 0.5%);\n\
         \"within 0.002\" is the first evaluation with every parameter within 0.002 of the truth.\n\n\
         | case | varied | truth | found | abs. error | objective (3-D) | xy L1 | evaluations | search s | wall s | within 0.002 |\n\
         |---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut all_ok = true;
    for (label, mirrored, width_free) in
        [("legs", false, false), ("legs and width", false, true), ("mirrored legs", true, false)]
    {
        let truth_spec = paper_spec(w, &format!("truth-{}", mirrored as u8), 0.2, 0.15, 0.25, mirrored);
        let target = w.join(format!("target-{}", mirrored as u8));
        if !target.join("density.npy").exists() {
            let (_, secs) = run(bin()
                .arg("sample")
                .arg(&truth_spec)
                .args(["-n", &samples.to_string(), "--seed", "7", "--out"])
                .arg(&target));
            println!("target {} in {secs:.1} s", target.display());
        }
        let start_width = if width_free { 0.18 } else { 0.2 };
        let spec = paper_spec(w, &format!("start-{label}").replace(' ', "-"), start_width, 0.17, 0.23, mirrored);
        let mut vary = vec!["vgt.legs.min=0.10..0.30".to_string(), "vgt.legs.max=0.10..0.30".to_string()];
        let mut truth = vec![0.15, 0.25];
        if width_free {
            vary.push("vgt.width=0.10..0.30".into());
            truth.push(0.2);
        }
        all_ok &= planted(&Planted { label, spec, target, vary, truth, tol: 0.002 }, w, time, &mut md);
    }

    // 2. Region.
    let _ = writeln!(
        md,
        "\n## 2. Region: raise the density where the paper's arm is thin\n\n\
         Box x ∈ [0.8, 1.2], y ∈ [0.4, 0.8], all θ; `--objective region --aggregate min\n\
         --require-reach`, legs' min, max and the width free (0.10..0.30), from the paper's design.\n\
         \"confirmed\" is the minimum density over the box's bins read from an independent\n\
         `wsdensity workspace design.toml` run (default settings), divided by the same of the\n\
         paper's spec.\n"
    );
    let region = "0.8..1.2,0.4..0.8";
    let paper = paper_spec(w, "paper", 0.2, 0.15, 0.25, false);
    let rout = w.join("design-region");
    let (stdout, wall) = run(bin()
        .arg("design")
        .arg(&paper)
        .args(["--objective", "region", "--region", region, "--require-reach"])
        .args([
            "--vary",
            "vgt.legs.min=0.10..0.30",
            "--vary",
            "vgt.legs.max=0.10..0.30",
            "--vary",
            "vgt.width=0.10..0.30",
        ])
        .args(["--evaluations", "1000", "--time-limit", &time.to_string(), "--out"])
        .arg(&rout));
    println!("{stdout}");
    let d = json(&rout.join("design.json"));
    let min_over_box = |dir: &Path| -> f64 {
        let (h, _) = wsdensity::output::read_histogram(dir).unwrap();
        let g = h.grid;
        let mut m = f64::INFINITY;
        for i in 0..g.nx {
            for j in 0..g.ny {
                let (x, y) = (g.x_centre(i), g.y_centre(j));
                if (0.8 - 1e-9..=1.2 + 1e-9).contains(&x) && (0.4 - 1e-9..=0.8 + 1e-9).contains(&y) {
                    for k in 0..g.n_theta() {
                        m = m.min(h.values[[i, j, k]] * h.log_factor.exp());
                    }
                }
            }
        }
        m
    };
    let indep = |spec: &Path, name: &str| -> f64 {
        let o = w.join(name);
        run(bin().arg("workspace").arg(spec).arg("--out").arg(&o));
        min_over_box(&o)
    };
    let before = indep(&paper, "ws-paper");
    let after = indep(&rout.join("design.toml"), "ws-design");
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
    std::fs::copy(rout.join("design.png"), Path::new(&out_md).with_file_name("design-region.png")).unwrap();
    assert!((after / before - s1 / s0).abs() < 1e-6 * (s1 / s0), "independent run confirms the factor");

    // 3. Mixed chain.
    let _ = writeln!(
        md,
        "\n## 3. Mixed chain: a revolute length and a prismatic extension\n\n\
         `examples/mixed-chain.toml` (two trusses, two mirrored trusses, revolute elbow, prismatic\n\
         slide, table tool). Target: its exact enumeration (`wsdensity enumerate`). Start: elbow\n\
         length 0.25 and slide extension [1] 0.07 instead of 0.15 and 0.1; bounds 0.05..0.30 and\n\
         0.02..0.14. Search by exact enumeration (the chain is small).\n\n\
         | case | varied | truth | found | abs. error | objective (3-D) | xy L1 | evaluations | search s | wall s | within 0.002 |\n\
         |---|---|---|---|---|---|---|---|---|---|---|"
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
    all_ok &= planted(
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
    let _ = writeln!(
        md,
        "\n![design.png of the region case: objective per evaluation, the region, the paper's design and the result](design-region.png)\n\n\
         All criteria met: {}.",
        if all_ok { "yes" } else { "no (see the rows above)" }
    );
    std::fs::write(&out_md, &md).unwrap();
    println!("{md}");
}
