//! Generative robustness test (issue 8): thousands of random and mutated specs, state tables,
//! series files and result directories go through parsing, `info`-level queries and a small
//! enumerate / sample / evaluate path. Asserted: no panic, every case finishes quickly (no
//! hang), and errors from reading a file name that file.
//!
//! The default run makes `10^4` cases and takes a few seconds. Before a release run more:
//! `WSDENSITY_GENERATIVE_CASES=1000000 cargo test --release --test generative`
//! (any count; `WSDENSITY_GENERATIVE_SEED` picks another seed).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::time::{Duration, Instant};
use wsdensity::enumerate::{EnumerateOptions, enumerate};
use wsdensity::grid::Grid;
use wsdensity::hermite::{Series, Sizes, read_series_file, write_series};
use wsdensity::output::read_histogram;
use wsdensity::sample::{SampleOptions, sample};
use wsdensity::spec::Spec;

/// xorshift64*: a seeded generator, so every failure is reproducible from the case number.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

const NUMBERS: &[&str] = &[
    "0",
    "-0.0",
    "1",
    "-1",
    "2",
    "3",
    "0.05",
    "1e-300",
    "5e-324",
    "1e300",
    "-1e300",
    "1e19",
    "1e18",
    "1.8e308",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "1000000",
    "1000001",
    "16777217",
    "0.5",
    "1e-9",
    "\"x\"",
    "[]",
    "{}",
    "true",
];

const BASES: &[&str] = &[
    "name = \"r\"\n[[module]]\nname = \"e\"\nkind = \"revolute\"\nlength = 0.15\nangles = [-0.3, 0.0, 0.3]\n[[chain]]\nmodule = \"e\"\ncount = 3\n",
    "name = \"p\"\n[grid]\ndx = 0.05\ndy = 0.05\nangles = 8\n[[module]]\nname = \"s\"\nkind = \"prismatic\"\nextensions = { states = 3, min = 0.05, max = 0.1 }\n",
    "name = \"t\"\n[grid]\nangles = 12\n[[module]]\nname = \"v\"\nkind = \"truss\"\nwidth = 0.2\nlegs = { states = 2, min = 0.15, max = 0.25 }\n[[chain]]\nmodule = \"v\"\ncount = 4\n",
    "name = \"tab\"\n[[module]]\nname = \"c\"\nkind = \"table\"\nstates = [[0.0, 0.1, 0.0], [0.05, 0.1, 0.2]]\n[[module]]\nname = \"d\"\nkind = \"revolute\"\nlength = 0.1\nangles = { states = 4, min = -1.0, max = 1.0 }\n",
    "name = \"m\"\n[[module]]\nname = \"v\"\nkind = \"truss\"\nwidth = 0.2\nleft = { states = 2, min = 0.15, max = 0.25 }\nright = { states = 2, min = 0.15, max = 0.25 }\ndiagonal = { states = 3, min = 0.2, max = 0.3 }\nmirrored = true\n[[module]]\nname = \"f\"\nkind = \"table\"\nfile = \"states.csv\"\n",
];

const EXTRA_LINES: &[&str] = &[
    "colour = 1",
    "[grid]",
    "[[module]]",
    "[[chain]]\nmodule = \"nope\"",
    "[[chain]]\nmodule = \"e\"\ncount = 1000000",
    "kind = \"spiral\"",
    "file = \"missing.csv\"",
    "states = [[1, 2]]",
    "dx = 1e-300",
    "angles = 0",
    "=",
    "\u{feff}",
];

/// One mutation of a text: replace a number, drop, duplicate or add a line, or truncate.
fn mutate(rng: &mut Rng, text: &str) -> String {
    match rng.below(6) {
        0 | 1 => {
            // Replace the k-th number-like token.
            let starts: Vec<usize> = text
                .char_indices()
                .filter(|&(i, c)| {
                    (c.is_ascii_digit() || c == '-')
                        && !text[..i].ends_with(|p: char| p.is_ascii_alphanumeric() || p == '.' || p == '-')
                })
                .map(|(i, _)| i)
                .collect();
            if starts.is_empty() {
                return text.to_string();
            }
            let s = *rng.pick(&starts);
            let end = s + text[s..]
                .find(|c: char| !(c.is_ascii_alphanumeric() || "+-.".contains(c)))
                .unwrap_or(text.len() - s);
            format!("{}{}{}", &text[..s], rng.pick(NUMBERS), &text[end..])
        }
        2 => {
            let mut lines: Vec<&str> = text.lines().collect();
            if !lines.is_empty() {
                let i = rng.below(lines.len());
                lines.remove(i);
            }
            lines.join("\n")
        }
        3 => {
            let mut lines: Vec<String> = text.lines().map(String::from).collect();
            let i = rng.below(lines.len() + 1);
            lines.insert(i, rng.pick(EXTRA_LINES).to_string());
            lines.join("\n")
        }
        4 => {
            let mut cut = rng.below(text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text[..cut].to_string()
        }
        _ => {
            let mut lines: Vec<&str> = text.lines().collect();
            if !lines.is_empty() {
                let i = rng.below(lines.len());
                lines.insert(i, lines[i]);
            }
            lines.join("\n")
        }
    }
}

fn mutated(rng: &mut Rng, base: &str) -> String {
    let mut t = base.to_string();
    for _ in 0..1 + rng.below(3) {
        t = mutate(rng, &t);
    }
    t
}

/// A small computation on a parsed spec, as `info`, `enumerate` and `sample` do it.
fn exercise_spec(spec: &Spec) {
    let count = spec.chain.configurations();
    let _ = count.to_string();
    let _ = spec.chain.moments();
    let _ = wsdensity::segment::default_segment_length(&spec.chain);
    let Ok(grid) = spec.chain.grid(spec.spacing) else { return };
    if grid.len() > 200_000 {
        return;
    }
    let limit = 64 << 20;
    if count.as_f64() <= 5000.0 {
        let opts = EnumerateOptions { max_configurations: 5000.0, memory_limit: limit, progress: None };
        if let Ok(h) = enumerate(&spec.chain, spec.spacing, &opts) {
            assert!(h.mass().is_finite() && h.mass() > 0.0, "{}: mass {}", spec.source, h.mass());
        }
    }
    let opts = SampleOptions { samples: 500, seed: 7, memory_limit: limit, progress: None };
    if let Ok(s) = sample(&spec.chain, spec.spacing, &opts) {
        assert!(s.histogram.mass().is_finite(), "{}", spec.source);
    }
}

fn check_names(err: &wsdensity::Error, name: &str, what: &str) {
    let msg = err.to_string();
    assert!(msg.contains(name), "{what}: error does not name {name}: {msg}");
}

fn run_spec_case(rng: &mut Rng, dir: &Path, case: usize) {
    let base = rng_base(rng);
    let text = mutated(rng, base);
    let name = format!("gen-{case}.toml");
    match Spec::parse(&text, &name, dir) {
        Ok(spec) => exercise_spec(&spec),
        Err(e) => check_names(&e, &name, &format!("spec case {case}:\n{text}")),
    }
}

fn rng_base(rng: &mut Rng) -> &'static str {
    BASES[rng.below(BASES.len())]
}

fn run_csv_case(rng: &mut Rng, dir: &Path, case: usize) {
    let base = "x,y,theta\n0.0,0.1,0.0\n0.05,0.1,0.2\n# comment\n\n0.1,0.0,-0.3\n";
    let text = mutated(rng, base);
    let p = dir.join(format!("gen-{case}.csv"));
    std::fs::write(&p, &text).unwrap();
    if let Err(e) = wsdensity::spec::read_states_csv(&p) {
        check_names(&e, &format!("gen-{case}.csv"), &format!("csv case {case}:\n{text}"));
    }
    let _ = std::fs::remove_file(&p);
}

fn run_series_case(rng: &mut Rng, dir: &Path, case: usize, series_text: &str) {
    let text = mutated(rng, series_text);
    let p = dir.join(format!("gen-{case}.json"));
    std::fs::write(&p, &text).unwrap();
    match read_series_file(&p) {
        Ok(f) => {
            let s = f.series;
            if s.sizes().len() <= 4096 {
                let _ = s.mass();
                let spacing = wsdensity::grid::Spacing { dx: 0.1, dy: 0.1, angles: 6 };
                if let Ok(g) = Grid::new(spacing, -5, 11, -5, 11) {
                    let h = s.bin_averages(&g);
                    assert!(h.values.iter().all(|v| v.is_finite()), "series case {case}: non-finite bin averages");
                }
            }
        }
        Err(e) => check_names(&e, &format!("gen-{case}.json"), &format!("series case {case}:\n{text}")),
    }
    let _ = std::fs::remove_file(&p);
}

fn run_result_case(rng: &mut Rng, dir: &Path, case: usize, json: &str, npy: &[u8]) {
    let d = dir.join(format!("gen-{case}"));
    std::fs::create_dir_all(&d).unwrap();
    let json_text = if rng.below(2) == 0 { mutated(rng, json) } else { json.to_string() };
    std::fs::write(d.join("density.json"), &json_text).unwrap();
    let mut bytes = npy.to_vec();
    match rng.below(4) {
        0 => bytes.truncate(rng.below(bytes.len() + 1)),
        1 => {
            let i = rng.below(bytes.len());
            bytes[i] = rng.next() as u8;
        }
        2 => bytes.extend((0..rng.below(64)).map(|_| rng.next() as u8)),
        _ => {}
    }
    std::fs::write(d.join("density.npy"), &bytes).unwrap();
    match read_histogram(&d) {
        Ok((h, _)) => {
            let _ = h.relative_l1(&h);
        }
        Err(e) => check_names(&e, &format!("gen-{case}"), &format!("result case {case}:\n{json_text}")),
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn random_and_mutated_inputs_never_panic_or_hang() {
    let cases: usize = std::env::var("WSDENSITY_GENERATIVE_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(10_000);
    let seed: u64 = std::env::var("WSDENSITY_GENERATIVE_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(0x8);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("states.csv"), "0.0,0.1,0.0\n0.02,0.1,0.1\n").unwrap();
    // A valid series file and result directory to mutate.
    let mut s = Series::zeros(Sizes::new(3, 3, 2), 0.2);
    s.a_mut()[[0, 0, 0]] = 1.0;
    s.a_mut()[[1, 0, 1]] = 0.1;
    let sp = dir.path().join("base.json");
    write_series(&sp, &s, &serde_json::json!({"spec": "gen"})).unwrap();
    let series_text = std::fs::read_to_string(&sp).unwrap();
    let base_spec = Spec::parse(BASES[2], "base.toml", dir.path()).unwrap();
    let h = enumerate(&base_spec.chain, base_spec.spacing, &EnumerateOptions::default()).unwrap();
    let rd = dir.path().join("base-result");
    std::fs::create_dir_all(&rd).unwrap();
    let meta = wsdensity::output::Metadata {
        grid: h.grid.into(),
        configurations: Some("16".into()),
        log10_configurations: 16f64.log10(),
        method: "enumerate".into(),
        settings: serde_json::json!({}),
        samples: None,
        noise_l1: None,
        noise_l1_xy: None,
        error_estimate: None,
        mass: h.value_mass(),
        log_factor: 0.0,
        seconds: 0.0,
        spec: "t".into(),
        tool_version: "test".into(),
    };
    let mut files = wsdensity::output::AtomicFiles::new();
    wsdensity::output::write_density(&mut files, &rd, &h).unwrap();
    wsdensity::output::write_metadata(&mut files, &rd, &meta).unwrap();
    files.commit().unwrap();
    let json = std::fs::read_to_string(rd.join("density.json")).unwrap();
    let npy = std::fs::read(rd.join("density.npy")).unwrap();
    assert!(read_histogram(&rd).is_ok());

    let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let start = Instant::now();
    let mut slowest = Duration::ZERO;
    for case in 0..cases {
        let t = Instant::now();
        let kind = case % 4;
        if std::env::var_os("WSDENSITY_GENERATIVE_TRACE").is_some() {
            eprintln!("case {case}");
        }
        let outcome = catch_unwind(AssertUnwindSafe(|| match kind {
            0 => run_spec_case(&mut rng, dir.path(), case),
            1 => run_csv_case(&mut rng, dir.path(), case),
            2 => run_series_case(&mut rng, dir.path(), case, &series_text),
            _ => run_result_case(&mut rng, dir.path(), case, &json, &npy),
        }));
        assert!(outcome.is_ok(), "case {case} (kind {kind}, seed {seed}) panicked");
        let e = t.elapsed();
        slowest = slowest.max(e);
        // A generous per-case bound: a hang or runaway computation fails here, not CI time.
        assert!(e < Duration::from_secs(20), "case {case} (kind {kind}) took {e:?}");
    }
    eprintln!("{cases} generated cases in {:?} (slowest {slowest:?})", start.elapsed());
}
