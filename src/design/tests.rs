//! Design tests: planted recovery against an exactly enumerated target, infeasible points,
//! region objectives, result files.

use super::*;
use crate::enumerate::{EnumerateOptions, enumerate};
use crate::spec::Spec;
use std::path::Path;

/// A 3-module truss chain (27^3 = 19683 configurations: exact enumeration in milliseconds).
fn small(min: f64, max: f64) -> String {
    format!(
        "name = \"small\"\n[grid]\ndx = 0.05\ndy = 0.05\nangles = 36\n[[module]]\nname = \"vgt\"\nkind = \"truss\"\n\
         width = 0.2\nlegs = {{ states = 3, min = {min}, max = {max} }}\n[[chain]]\nmodule = \"vgt\"\ncount = 3\n"
    )
}

fn exact_target(min: f64, max: f64) -> Objective {
    let spec = Spec::parse(&small(min, max), "target.toml", Path::new(".")).unwrap();
    let h = enumerate(&spec.chain, spec.spacing, &EnumerateOptions::default()).unwrap();
    Objective::match_histogram(h, false, "exact target").unwrap()
}

fn vary(list: &[&str]) -> Vec<Vary> {
    list.iter().map(|s| Vary::parse(s).unwrap()).collect()
}

#[test]
fn planted_recovery_of_leg_range() {
    let objective = exact_target(0.15, 0.25);
    let problem = Problem::new(
        &small(0.17, 0.23),
        "start.toml",
        Path::new("."),
        &vary(&["vgt.legs.min=0.10..0.30", "vgt.legs.max=0.10..0.30"]),
    )
    .unwrap();
    let d = design(&problem, &objective, &Options { evaluations: 300, ..Options::default() }).unwrap();
    assert!(d.start.score.value > 0.3, "the start is far from the target: {}", d.start.score.value);
    assert!(d.best.score.value < 0.02, "recovered to {} ({:?})", d.best.score.value, d.best.values);
    assert!((d.best.values[0] - 0.15).abs() < 0.004 && (d.best.values[1] - 0.25).abs() < 0.004, "{:?}", d.best.values);
    assert!(d.evaluations.len() <= 300);
    assert_eq!(d.evaluations[0].values, vec![0.17, 0.23]);
    // The best is the best of the recorded evaluations (the search method is exact here).
    let recorded = d.evaluations.iter().filter_map(|e| e.score.map(|s| s.value)).fold(f64::INFINITY, f64::min);
    assert_eq!(recorded, d.best.search_score.value);
    // Seeded: the same run again.
    let again = design(&problem, &objective, &Options { evaluations: 300, ..Options::default() }).unwrap();
    assert_eq!(again.best.values, d.best.values);
}

#[test]
fn infeasible_points_are_points_not_errors_nor_answers() {
    // Legs down to 0.01 cannot close a truss of width 0.2; min > max is no range either.
    let objective = exact_target(0.15, 0.25);
    let problem = Problem::new(
        &small(0.17, 0.23),
        "start.toml",
        Path::new("."),
        &vary(&["vgt.legs.min=0.01..0.30", "vgt.legs.max=0.01..0.30"]),
    )
    .unwrap();
    let d = design(&problem, &objective, &Options { evaluations: 120, sigma: 0.6, ..Options::default() }).unwrap();
    let reasons: Vec<&String> = d.evaluations.iter().filter_map(|e| e.infeasible.as_ref()).collect();
    assert!(!reasons.is_empty(), "a wide search meets infeasible points");
    assert!(reasons.iter().any(|r| r.contains("infeasible truss") || r.contains("min")), "{reasons:?}");
    assert_eq!(d.infeasible(), reasons.len());
    // The answer is feasible and better than the start.
    assert!(problem.spec_at(&d.best.values).is_ok());
    assert!(d.best.search_score.value <= d.start.search_score.value);
    // An infeasible start is an error naming the reason.
    let bad = Problem::new(&small(0.17, 0.23), "s.toml", Path::new("."), &vary(&["vgt.width=0.1..2.0"])).unwrap();
    let text = toml::to_string(&bad.table_at(&[1.5])).unwrap();
    let e = Spec::parse(&text, "s.toml", Path::new(".")).unwrap_err().to_string();
    assert!(e.contains("infeasible"), "{e}");
}

#[test]
fn table_module_files_resolve_against_the_spec_directory() {
    // Candidates are parsed with base directory "." (the process's), so the problem must have
    // made the table module's `file` absolute against the spec's own directory.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tool-here.csv"), "x,y,theta\n0.0,0.05,0.0\n0.01,0.05,0.2\n").unwrap();
    let text = small(0.15, 0.25)
        + "[[module]]\nname = \"tool\"\nkind = \"table\"\nfile = \"tool-here.csv\"\n[[chain]]\nmodule = \"tool\"\n";
    let problem = Problem::new(&text, "t.toml", dir.path(), &vary(&["vgt.width=0.15..0.3"])).unwrap();
    let spec = problem.spec_at(&problem.start_values()).unwrap();
    assert_eq!(spec.chain.len(), 4);
    assert_eq!(spec.chain.modules[3].len(), 2);
    assert!((spec.chain.modules[3].states[1].theta - 0.2).abs() < 1e-15);
}

#[test]
fn problem_errors() {
    let s = small(0.15, 0.25);
    let p = |v: &[&str]| Problem::new(&s, "s.toml", Path::new("."), &vary(v)).unwrap_err().to_string();
    assert!(p(&[]).contains("no parameters"));
    assert!(p(&["vgt.width=0.1..0.3", "vgt.width=0.1..0.4"]).contains("twice"));
    assert!(p(&["arm.width=0.1..0.3"]).contains("names no module"));
    // A field is named as the listing spells it: another spelling of the same entry (which
    // the walk through the table would find) is refused, so reports name it one way.
    let arm = s.clone()
        + "[[module]]\nname = \"arm\"\nkind = \"revolute\"\nlength = 0.1\nangles = [0.1, 0.5]\n\
                           [[chain]]\nmodule = \"arm\"\n";
    let e = Problem::new(&arm, "s.toml", Path::new("."), &vary(&["arm.angles[ 00]=0.0..0.2"])).unwrap_err().to_string();
    assert!(e.contains("cannot be varied") && e.contains("angles[0], angles[1]"), "{e}");
    let ok = Problem::new(&arm, "s.toml", Path::new("."), &vary(&["arm.angles[0]=0.0..0.2"])).unwrap();
    assert_eq!(ok.start_values(), vec![0.1]);
    let problem = Problem::new(&s, "s.toml", Path::new("."), &vary(&["vgt.width=0.15..0.3"])).unwrap();
    let objective = exact_target(0.15, 0.25);
    let e = design(&problem, &objective, &Options { evaluations: 0, ..Options::default() }).unwrap_err();
    assert!(e.to_string().contains("evaluations"));
    // A target on another angle count.
    let other = Spec::parse(&s.replace("angles = 36", "angles = 40"), "o.toml", Path::new(".")).unwrap();
    let h = enumerate(&other.chain, other.spacing, &EnumerateOptions::default()).unwrap();
    let o = Objective::match_histogram(h, false, "other").unwrap();
    let e = design(&problem, &o, &Options::default()).unwrap_err().to_string();
    assert!(e.contains("40 angle bins") && e.contains("36"), "{e}");
}

#[test]
fn region_design_raises_the_minimum_and_writes_a_runnable_result() {
    // Where the start design is thin: far to the right of the 3-module arm.
    let region = Region { boxes: vec![RegionBox::parse("0.15..0.25,0.35..0.45").unwrap()], frames: vec![] };
    let problem = Problem::new(
        &small(0.15, 0.25),
        "s.toml",
        Path::new("."),
        &vary(&["vgt.legs.min=0.10..0.30", "vgt.legs.max=0.10..0.30", "vgt.legs.states=2..4"]),
    )
    .unwrap();
    // The start leaves most of the box's (x, y, θ) bins unreached: with --require-reach it is
    // an infeasible start, an error naming why.
    let strict = Objective::Region { region: region.clone(), aggregate: Aggregate::Min, require_reach: true };
    let e = design(&problem, &strict, &Options { evaluations: 5, ..Options::default() }).unwrap_err().to_string();
    assert!(e.contains("start design is infeasible") && e.contains("unreached"), "{e}");
    let objective = Objective::Region { region, aggregate: Aggregate::Mean, require_reach: false };
    let d = design(&problem, &objective, &Options { evaluations: 150, ..Options::default() }).unwrap();
    assert!(d.start.score.value > 0.0);
    assert!(d.best.score.value > 1.5 * d.start.score.value, "{} vs {}", d.best.score.value, d.start.score.value);
    assert!(d.best.values[2].fract() == 0.0);
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), &d, &objective, "s.toml").unwrap();
    for f in ["design.toml", "design.json", "density.npy", "density.json"] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    // The pictures exist only with the `plots` feature (without it, e.g. for cargo-mutants'
    // `--no-default-features` builds, none is written).
    for f in ["design.png", "xy.png"] {
        assert_eq!(dir.path().join(f).exists(), cfg!(feature = "plots"), "{f}");
    }
    // design.toml is a spec: the same chain, the same density.
    let again = Spec::from_file(&dir.path().join("design.toml")).unwrap();
    let h =
        crate::workspace::workspace(&again.chain, again.spacing, choose(&again.chain), &Default::default()).unwrap();
    let (written, _) = crate::output::read_histogram(dir.path()).unwrap();
    assert!(h.histogram.relative_l1(&written) < 1e-12);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("design.json")).unwrap()).unwrap();
    assert_eq!(j["evaluations"].as_array().unwrap().len(), d.evaluations.len());
    assert_eq!(j["parameters"][2]["integer"], true);
    // Each side's figures, at the final settings and by the search's method.
    assert_eq!(j["spec"], "s.toml");
    for (name, e) in [("start", &d.start), ("best", &d.best)] {
        let side = &j[name];
        assert_eq!(side["values"], serde_json::json!(e.values), "{name}");
        assert_eq!(side["objective"], e.score.value, "{name}");
        assert_eq!(side["unreached"], serde_json::json!(e.score.unreached), "{name}");
        assert_eq!(side["search_objective"], e.search_score.value, "{name}");
        let search = serde_json::json!({
            "objective": e.search_score.value, "xy_l1": null, "unreached": e.search_score.unreached
        });
        assert_eq!(side["search"], search, "{name}");
    }
    assert_eq!(j["search_method"]["method"], d.search_method.name());
    let o = &j["objective"];
    assert_eq!(
        (&o["kind"], &o["direction"], &o["require_reach"]),
        (&"region".into(), &"maximise".into(), &false.into())
    );
    assert_eq!(o["region"]["boxes"][0]["x"], serde_json::json!([0.15, 0.25]));
    assert!(o["figure"].as_str().unwrap().starts_with("mean density"), "{o}");
}

#[test]
fn search_method_is_exact_for_small_chains_and_short_segments_for_long_ones() {
    let small = Spec::parse(&small(0.15, 0.25), "s.toml", Path::new(".")).unwrap();
    assert_eq!(evaluation_method(&small.chain), crate::workspace::Method::Enumerate);
    let paper = Spec::parse(crate::spec::PAPER_SECTION_4, "paper", Path::new(".")).unwrap();
    // 64^3 = 2^18 frames a segment: 3 modules, where `workspace` would take 4.
    match evaluation_method(&paper.chain) {
        crate::workspace::Method::Discrete { segment: Some(3), refine: 1, refine_theta: Some(1), .. } => {}
        m => panic!("{m:?}"),
    }
    assert_eq!(crate::segment::default_segment_length(&paper.chain), 4);
}

#[test]
fn parallel_generations_give_the_serial_run() {
    let objective = exact_target(0.15, 0.25);
    let problem = Problem::new(
        &small(0.17, 0.23),
        "start.toml",
        Path::new("."),
        &vary(&["vgt.legs.min=0.10..0.30", "vgt.legs.max=0.10..0.30", "vgt.legs.states=2..4"]),
    )
    .unwrap();
    let run =
        |parallel| design(&problem, &objective, &Options { evaluations: 120, parallel, ..Options::default() }).unwrap();
    let (s, p) = (run(false), run(true));
    let strip =
        |d: &Design| d.evaluations.iter().map(|e| (e.index, e.run, e.values.clone(), e.score)).collect::<Vec<_>>();
    assert_eq!(strip(&s), strip(&p));
    assert_eq!((s.best.values.clone(), s.repeats, s.runs), (p.best.values.clone(), p.repeats, p.runs));
    assert!(s.evaluations.len() <= 120);
}

fn score(cost: f64) -> Score {
    Score { value: cost, xy_l1: None, unreached: None, cost }
}

fn pending(values: &[f64], cost: Option<f64>) -> Pending {
    Pending {
        run: 0,
        values: values.to_vec(),
        score: cost.map(score),
        infeasible: cost.is_none().then(|| "infeasible".to_string()),
        seconds: 0.0,
    }
}

fn empty_state(best: &[f64], cost: f64) -> SearchState {
    SearchState {
        evaluations: Vec::new(),
        pending: Vec::new(),
        cache: HashMap::new(),
        calls: 0,
        best: (best.to_vec(), score(cost)),
    }
}

/// The 3-module arm starting at legs 0.17..0.23 (`s.toml`), varying `list`.
fn arm_problem(list: &[&str]) -> Problem {
    Problem::new(&small(0.17, 0.23), "s.toml", Path::new("."), &vary(list)).unwrap()
}

type Evaluate = fn(&[f64]) -> (Option<Score>, Option<String>);

fn never_feasible(_: &[f64]) -> (Option<Score>, Option<String>) {
    (None, Some("never feasible".to_string()))
}

const NEVER_FEASIBLE: Evaluate = never_feasible;

/// The search of `problem` from `u_start` with every point infeasible and `calls` points asked
/// for so far.
fn infeasible_search<'a>(
    problem: &'a Problem,
    opts: &'a Options<'a>,
    u_start: Vec<f64>,
    calls: usize,
) -> DesignSearch<'a, Evaluate> {
    DesignSearch {
        problem,
        opts,
        t0: Instant::now(),
        u_start,
        evaluate_at: &NEVER_FEASIBLE,
        state: Mutex::new(SearchState { calls, ..empty_state(&problem.start_values(), 0.0) }),
    }
}

#[test]
fn a_generation_is_numbered_by_value_once_a_point_and_ties_keep_the_earlier_best() {
    // Finished in thread order, one point twice (two threads raced past the cache).
    let mut s = empty_state(&[0.5], 1.5);
    s.pending =
        vec![pending(&[0.3], Some(2.0)), pending(&[0.1], Some(1.0)), pending(&[0.2], None), pending(&[0.1], Some(1.0))];
    s.flush();
    let values: Vec<_> = s.evaluations.iter().map(|e| (e.index, e.values[0])).collect();
    assert_eq!(values, [(0, 0.1), (1, 0.2), (2, 0.3)]);
    assert_eq!(s.evaluations[1].infeasible.as_deref(), Some("infeasible"));
    assert_eq!((s.best.0.as_slice(), s.best.1.cost), ([0.1].as_slice(), 1.0));
    // A later generation that only ties the best leaves it alone.
    s.pending = vec![pending(&[0.4], Some(1.0)), pending(&[0.05], Some(1.0))];
    s.flush();
    assert_eq!(s.evaluations.iter().map(|e| e.index).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
    assert_eq!(s.evaluations[3].values, [0.05]);
    assert_eq!(s.best.0, [0.1]);
}

#[test]
fn infeasible_points_cost_more_the_farther_they_are_from_the_start() {
    // Above every feasible cost, and rising with the distance from the start in the unit box,
    // so that CMA-ES is led back towards the (feasible) start.
    let problem = arm_problem(&["vgt.width=0.1..0.3", "vgt.legs.max=0.2..0.3"]);
    let opts = Options::default();
    let search = infeasible_search(&problem, &opts, vec![0.5, 0.5], 0);
    assert_eq!(search.cost(&[0.5, 0.5], 0), INFEASIBLE_COST);
    // (0.3, 0.4) from the start: distance 0.5.
    let far = search.cost(&[0.8, 0.9], 0);
    assert!((far / INFEASIBLE_COST - 1.5).abs() < 1e-12, "{far:e}");
    let s = search.state.into_inner().unwrap();
    assert_eq!((s.calls, s.pending.len()), (2, 2));
    assert!(s.pending.iter().all(|p| p.infeasible.as_deref() == Some("never feasible")));
}

#[test]
fn time_limits_and_repeats_end_the_search() {
    let objective = exact_target(0.15, 0.25);
    let problem = arm_problem(&["vgt.legs.min=0.10..0.30"]);
    let run = |o: Options| design(&problem, &objective, &o).unwrap();
    // A limit already spent: the start only. A generous one: the evaluation budget decides.
    let spent = run(Options { evaluations: 40, time_limit: Some(1e-9), ..Options::default() });
    assert_eq!(spent.evaluations.len(), 1);
    assert!(spent.termination.starts_with("budget spent"), "{}", spent.termination);
    let generous = run(Options { evaluations: 40, time_limit: Some(1e9), ..Options::default() });
    assert!(generous.evaluations.len() > 30 && generous.evaluations.len() <= 40, "{}", generous.evaluations.len());
    // Continuous values never repeat.
    assert_eq!(generous.repeats, 0);
    // An integer parameter with three values: each is evaluated once, every other point asked
    // for is a repeat answered from the cache.
    let integer = arm_problem(&["vgt.legs.states=2..4"]);
    let d = design(&integer, &objective, &Options { evaluations: 10, ..Options::default() }).unwrap();
    assert_eq!(d.evaluations.len(), 3);
    assert!(d.repeats > 10, "{}", d.repeats);
    // Bad limits are refused by name.
    for t in [0.0, -1.0, f64::INFINITY, f64::NAN] {
        let e = design(&problem, &objective, &Options { time_limit: Some(t), ..Options::default() }).unwrap_err();
        assert!(e.to_string().contains("time-limit"), "{t}: {e}");
    }
    for s in [0.0, -0.1, f64::INFINITY, f64::NAN] {
        let e = design(&problem, &objective, &Options { sigma: s, ..Options::default() }).unwrap_err();
        assert!(e.to_string().contains("sigma"), "{s}: {e}");
    }
}

#[test]
fn a_search_that_only_repeats_itself_ends_after_20_points_an_evaluation() {
    // 10 evaluations allow 20·10 + 100 = 300 points asked for, cached repeats included; a
    // generation of 4 is allowed while it fits.
    let problem = arm_problem(&["vgt.legs.states=2..4"]);
    let opts = Options { evaluations: 10, ..Options::default() };
    let search = |calls| infeasible_search(&problem, &opts, vec![0.5], calls);
    assert!(search(296).proceed(4));
    assert!(!search(297).proceed(4));
    assert!(search(0).proceed(10) && !search(0).proceed(11), "the evaluation budget");
}
