//! Integration tests of `wsdensity ik-plan` and `wsdensity ik` on a small chain.

mod common;

use common::cli::{fails, succeeds as run};
use std::path::{Path, PathBuf};

const SPEC: &str = r#"
name = "small"
[[module]]
name = "vgt"
kind = "truss"
width = 0.2
legs = { states = 2, min = 0.15, max = 0.25 }
[[chain]]
module = "vgt"
count = 5
"#;

const OTHER: &str = r#"
name = "other"
[[module]]
name = "vgt"
kind = "truss"
width = 0.2
legs = { states = 2, min = 0.15, max = 0.25 }
[[chain]]
module = "vgt"
count = 4
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn field<'a>(out: &'a str, key: &str) -> &'a str {
    out.lines().find_map(|l| l.strip_prefix(&format!("{key}: "))).unwrap_or_else(|| panic!("no {key} in {out}"))
}

#[test]
fn plan_then_solve_one_target_and_a_batch() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(dir.path(), "spec.toml", SPEC);
    let spec = spec.to_str().unwrap();
    let plan = dir.path().join("plan");
    let plan = plan.to_str().unwrap();
    run(&["ik-plan", spec, "--out", plan, "--angle-weight", "0.2", "--exact-tail", "2"]);
    // States 0 1 2 3 4 reach a frame exactly: every solver that is exact must find d = 0.
    let exact = run(&["ik", spec, "--plan", plan, "--target", "0.0,0.9,0.0", "--solver", "exact"]);
    let beam = run(&["ik", spec, "--plan", plan, "--target", "0.0,0.9,0.0"]);
    let de: f64 = field(&exact, "distance").parse().unwrap();
    let db: f64 = field(&beam, "distance").parse().unwrap();
    assert!(db >= de - 1e-12 && field(&exact, "states").split(' ').count() == 5);
    // The default completions (192 per head module) are explicit `--completions` values too.
    let all = run(&["ik", spec, "--plan", plan, "--target", "0.0,0.9,0.0", "--completions", "576"]);
    assert_eq!(field(&all, "distance"), field(&beam, "distance"));
    assert!(fails(&["ik", spec, "--plan", plan, "--target", "0,0.5,0", "--completions", "0"]).contains("completions"));
    // --spread: 0 (copies kept) is accepted and never beats the optimum; a negative spread is
    // refused, naming it.
    let none = run(&["ik", spec, "--plan", plan, "--target", "0.0,0.9,0.0", "--spread", "0"]);
    assert!(field(&none, "distance").parse::<f64>().unwrap() >= de - 1e-12);
    assert!(fails(&["ik", spec, "--plan", plan, "--target", "0,0.5,0", "--spread=-1"]).contains("spread"));
    let png = dir.path().join("ik.png");
    run(&["ik", spec, "--plan", plan, "--target", "0.1,0.7,0.3", "--picture", png.to_str().unwrap()]);
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let csv = write(dir.path(), "t.csv", "x,y,theta\n0.0,0.9,0.0\n0.1,0.8,-0.2\n3.0,0.0,0.0\n");
    let out = dir.path().join("sol.csv");
    run(&[
        "ik",
        spec,
        "--plan",
        plan,
        "--targets",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--solver",
        "greedy",
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert!(
        rows[0].starts_with(
            "x,y,theta,reached_x,reached_y,reached_theta,position_error,angle_error,distance,seconds,states"
        )
    );
    assert_eq!(rows.len(), 4);
    assert!(rows[3].ends_with(",true"), "the far target is flagged outside: {}", rows[3]);
    // Path mode reports changes; position-only ignores the theta column (said once).
    let path = run(&["ik", spec, "--plan", plan, "--targets", csv.to_str().unwrap(), "--path", "--position-only"]);
    assert!(path.contains("theta column") && path.contains("changes"), "{path}");
    // Without a plan, one is built and timed.
    assert!(run(&["ik", spec, "--target", "0,0.8,0", "--exact-tail", "2"]).contains("plan built in"));
}

#[test]
fn bad_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(dir.path(), "spec.toml", SPEC);
    let other = write(dir.path(), "other.toml", OTHER);
    let (spec, other) = (spec.to_str().unwrap(), other.to_str().unwrap());
    let plan = dir.path().join("plan");
    let plan = plan.to_str().unwrap();
    run(&["ik-plan", spec, "--out", plan, "--exact-tail", "2"]);
    assert!(fails(&["ik", other, "--plan", plan, "--target", "0,0.5,0"]).contains("different manipulator"));
    let t = |name: &str, text: &str| write(dir.path(), name, text).to_str().unwrap().to_string();
    let nan = t("nan.csv", "x,y,theta\n0,0.5,0\n0,NaN,0\n");
    let e = fails(&["ik", spec, "--plan", plan, "--targets", &nan]);
    assert!(e.contains("row 2") && e.contains("`y`"), "{e}");
    let bad = t("bad.csv", "x,y,theta\n0,abc,0\n");
    assert!(fails(&["ik", spec, "--plan", plan, "--targets", &bad]).contains("not a number: `abc`"));
    let empty = t("empty.csv", "");
    assert!(fails(&["ik", spec, "--plan", plan, "--targets", &empty]).contains("empty"));
    let headerless = t("nohead.csv", "0,0.5,0\n");
    assert!(fails(&["ik", spec, "--plan", plan, "--targets", &headerless]).contains("not a header"));
    let no_theta = t("xy.csv", "x,y\n0,0.5\n");
    assert!(fails(&["ik", spec, "--plan", plan, "--targets", &no_theta]).contains("no `theta` column"));
    run(&["ik", spec, "--plan", plan, "--targets", &no_theta, "--position-only"]);
    assert!(fails(&["ik", spec, "--plan", plan, "--target", "0,inf,0"]).contains("finite"));
    assert!(fails(&["ik", spec, "--plan", plan, "--target", "0,1"]).contains("X,Y,THETA"));
    let e =
        fails(&["ik", spec, "--plan", plan, "--target", "0,0.5,0", "--solver", "exact", "--max-exact-queries", "4"]);
    assert!(e.contains("--solver beam") && e.contains("configurations"), "{e}");
    assert!(fails(&["ik", spec, "--plan", &format!("{plan}-missing"), "--target", "0,0.5,0"]).contains("plan.json"));
}
