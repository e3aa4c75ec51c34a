//! `ik-plan` and `ik`: inverse kinematics from the command line (library: `wsdensity::ik`,
//! definitions: docs/ik.md).

use super::args::SpecArg;
use super::report::Reporter;
use super::result::load_spec;
use anyhow::{Context, bail};
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wsdensity::ik::{Plan, PlanOptions, Solution, SolveOptions, Solver};
use wsdensity::se2::Pose;
use wsdensity::spec::Spec;

/// Solvers on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SolverArg {
    /// Beam search over the head, exact tail (the default).
    Beam,
    /// The true optimum by meet in the middle.
    Exact,
    /// The 1996a rule, one module a step (the baseline).
    Greedy,
}

impl From<SolverArg> for Solver {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Beam => Solver::Beam,
            SolverArg::Exact => Solver::Exact,
            SolverArg::Greedy => Solver::Greedy,
        }
    }
}

/// Settings that shape a plan.
#[derive(Debug, Args, Clone, Copy)]
pub struct PlanArgs {
    /// Angle weight ℓ of d = sqrt(|Δp|² + (ℓ·Δθ)²), a length per radian. Default: the mean
    /// reach of the chain's modules (mean |translation| of a state), ≈ 0.2 for the paper's trusses.
    #[arg(long, value_name = "L")]
    pub angle_weight: Option<f64>,
    /// Modules solved exactly at the end against a k-d tree of their frames. Default: the
    /// largest tail with at most 2^24 frames.
    #[arg(long, value_name = "M")]
    pub exact_tail: Option<usize>,
    /// Refuse a tail tree or density grid larger than this many MiB.
    #[arg(long, default_value_t = 4096, value_name = "MIB")]
    pub memory_limit: u64,
}

impl PlanArgs {
    fn options(&self, spec: &Spec) -> PlanOptions {
        PlanOptions {
            angle_weight: self.angle_weight,
            spacing: spec.spacing,
            exact_tail: self.exact_tail,
            memory_limit: self.memory_limit.saturating_mul(1 << 20),
            ..PlanOptions::default()
        }
    }
}

/// `ik-plan`.
#[derive(Debug, Args)]
pub struct IkPlanArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// Plan directory to write (plan.json, fields.f32).
    #[arg(long, short, value_name = "PLAN")]
    pub out: PathBuf,
    #[command(flatten)]
    pub plan: PlanArgs,
}

/// `ik`.
#[derive(Debug, Args)]
pub struct IkArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// A plan written by `wsdensity ik-plan` for this spec (else one is built, and timed).
    #[arg(long, value_name = "PLAN")]
    pub plan: Option<PathBuf>,
    /// One target frame `X,Y,THETA` (THETA in radians; `X,Y` with --position-only).
    #[arg(long, value_name = "X,Y,THETA", allow_hyphen_values = true, conflicts_with = "targets")]
    pub target: Option<String>,
    /// A CSV of targets with header `x,y,theta` (theta may be absent with --position-only).
    #[arg(long, value_name = "FILE.csv")]
    pub targets: Option<PathBuf>,
    /// Where to write the solutions CSV (with --targets; default: standard output).
    #[arg(long, short, value_name = "SOLUTIONS.csv")]
    pub out: Option<PathBuf>,
    /// The solver.
    #[arg(long, value_enum, default_value_t = SolverArg::Beam)]
    pub solver: SolverArg,
    /// Beam width W.
    #[arg(long, default_value_t = wsdensity::ik::plan::DEFAULT_BEAM, value_name = "W")]
    pub beam: usize,
    /// Children of the beam's last head level completed exactly by the tail's k-d tree,
    /// cheapest first (their queries are most of beam's time). Default: 192 per head module
    /// (B − M), at most all children: 768 on the paper's 8-module arm, all of them for long
    /// heads, where completing only the cheapest 768 let the error grow with B (docs/ik.md).
    #[arg(long, value_name = "C")]
    pub completions: Option<usize>,
    /// Least distance d between the residual targets of two beam entries, so that the beam
    /// does not fill with near-copies of one partial configuration (docs/ik.md, "Long chains").
    #[arg(long, value_name = "D")]
    pub spread: Option<f64>,
    /// Leave the angle free: d is the position error.
    #[arg(long)]
    pub position_only: bool,
    /// The targets are consecutive points of a motion: among solutions within --tolerance of the
    /// best, prefer the one changing the fewest module states from the previous solution.
    #[arg(long)]
    pub path: bool,
    /// With --path: how much worse than the best (in d) a solution may be.
    #[arg(long, default_value_t = 0.005, value_name = "D")]
    pub tolerance: f64,
    /// Draw the (first) solution over the xy-marginal density into this PNG.
    #[arg(long, value_name = "ik.png")]
    pub picture: Option<PathBuf>,
    /// The exact solver refuses heads with more configurations than this.
    #[arg(long, default_value_t = wsdensity::ik::plan::DEFAULT_MAX_EXACT_QUERIES, value_name = "N")]
    pub max_exact_queries: f64,
    #[command(flatten)]
    pub plan_args: PlanArgs,
}

/// `wsdensity ik-plan`.
pub fn ik_plan(rep: &Reporter, a: &IkPlanArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    let plan = Plan::build(&spec.chain, &a.plan.options(&spec))?;
    plan.save(&a.out)?;
    rep.say(format!(
        "plan for {} ({} modules, ℓ = {}, exact tail {} modules) built in {:.2} s, written to {}",
        spec.name,
        spec.chain.len(),
        plan.angle_weight(),
        plan.exact_tail(),
        plan.build_seconds(),
        a.out.display()
    ));
    Ok(())
}

fn parse_number(text: &str, what: &str) -> anyhow::Result<f64> {
    let v: f64 = text.trim().parse().map_err(|_| anyhow::anyhow!("{what}: not a number: `{}`", text.trim()))?;
    if !v.is_finite() {
        bail!("{what}: must be finite, got {v}");
    }
    Ok(v)
}

/// `--target X,Y,THETA`.
fn parse_target(text: &str, position_only: bool) -> anyhow::Result<Pose> {
    let parts: Vec<&str> = text.split(',').collect();
    match (parts.len(), position_only) {
        (3, _) => {
            let x = parse_number(parts[0], "--target x")?;
            let y = parse_number(parts[1], "--target y")?;
            let t = parse_number(parts[2], "--target theta")?;
            Ok(Pose::new(x, y, if position_only { 0.0 } else { t }))
        }
        (2, true) => Ok(Pose::new(parse_number(parts[0], "--target x")?, parse_number(parts[1], "--target y")?, 0.0)),
        _ => bail!(
            "--target: expected X,Y,THETA{}, got `{text}`",
            if position_only { " or X,Y" } else { " (X,Y only with --position-only)" }
        ),
    }
}

/// Reads a targets CSV: a header naming `x`, `y` and (unless position-only) `theta`.
/// Returns the targets and whether a theta column was present.
pub fn read_targets(path: &Path, position_only: bool) -> anyhow::Result<(Vec<Pose>, bool)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        bail!("{}: empty; expected a header `x,y,theta` and one target a row", path.display());
    };
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_ascii_lowercase()).collect();
    if names.iter().all(|n| n.parse::<f64>().is_ok()) {
        bail!(
            "{}: line 1 is not a header (`{header}`); the first line must name the columns `x,y,theta`",
            path.display()
        );
    }
    let col = |n: &str| names.iter().position(|c| c == n);
    let (Some(ix), Some(iy)) = (col("x"), col("y")) else {
        bail!("{}: the header `{header}` must name the columns `x` and `y` (and `theta`)", path.display());
    };
    let it = col("theta");
    if it.is_none() && !position_only {
        bail!("{}: the header `{header}` has no `theta` column (needed unless --position-only)", path.display());
    }
    let mut out = Vec::new();
    for (n, line) in lines {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != names.len() {
            bail!(
                "{}: row {} (line {}): {} fields, the header has {}",
                path.display(),
                out.len() + 1,
                n + 1,
                cells.len(),
                names.len()
            );
        }
        let get = |i: usize, name: &str| {
            parse_number(
                cells[i],
                &format!("{}: row {} (line {}), column `{name}`", path.display(), out.len() + 1, n + 1),
            )
        };
        let x = get(ix, "x")?;
        let y = get(iy, "y")?;
        let t = match it {
            Some(i) if !position_only => get(i, "theta")?,
            _ => 0.0,
        };
        out.push(Pose::new(x, y, t));
    }
    if out.is_empty() {
        bail!("{}: the header is not followed by any target", path.display());
    }
    Ok((out, it.is_some()))
}

fn states_text(s: &[usize]) -> String {
    s.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" ")
}

fn get_plan(rep: &Reporter, spec: &Spec, a: &IkArgs) -> anyhow::Result<Plan> {
    let opts = a.plan_args.options(spec);
    let plan = match &a.plan {
        Some(dir) => {
            let p = Plan::load(dir, &spec.chain, opts.memory_limit)?;
            if let Some(l) = a.plan_args.angle_weight
                && l != p.angle_weight()
            {
                bail!(
                    "{}: the plan was built with --angle-weight {}, not {l}; rebuild it with `wsdensity ik-plan`",
                    dir.display(),
                    p.angle_weight()
                );
            }
            if let Some(m) = a.plan_args.exact_tail
                && m != p.exact_tail()
            {
                bail!(
                    "{}: the plan was built with --exact-tail {}, not {m}; rebuild it with `wsdensity ik-plan`",
                    dir.display(),
                    p.exact_tail()
                );
            }
            rep.say(format!("plan {} loaded in {:.1} ms", dir.display(), 1e3 * p.build_seconds()));
            p
        }
        None => {
            let p = Plan::build(&spec.chain, &opts)?;
            rep.say(format!(
                "plan built in {:.2} s (ℓ = {}, exact tail {} modules; save it with `wsdensity ik-plan --out PLAN`)",
                p.build_seconds(),
                p.angle_weight(),
                p.exact_tail()
            ));
            p
        }
    };
    Ok(plan)
}

/// `wsdensity ik`.
pub fn ik(rep: &Reporter, a: &IkArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    if !(a.tolerance.is_finite() && a.tolerance >= 0.0) {
        bail!("--tolerance: must be finite and ≥ 0, got {}", a.tolerance);
    }
    let targets: Vec<Pose> = match (&a.target, &a.targets) {
        (Some(t), None) => vec![parse_target(t, a.position_only)?],
        (None, Some(f)) => {
            let (t, had_theta) = read_targets(f, a.position_only)?;
            if had_theta && a.position_only {
                rep.say(format!("note: --position-only: the theta column of {} is ignored", f.display()));
            }
            t
        }
        _ => bail!("give one target with --target X,Y,THETA or a CSV of them with --targets FILE.csv"),
    };
    let plan = get_plan(rep, &spec, a)?;
    let opts = SolveOptions {
        solver: a.solver.into(),
        beam: a.beam,
        completions: a.completions,
        spread: a.spread,
        position_only: a.position_only,
        max_exact_queries: a.max_exact_queries,
    };
    // (solution, seconds, changes)
    let start = Instant::now();
    let solved: Vec<(Solution, f64, Option<usize>)> = if a.path {
        let sols = plan.solve_path(&targets, &opts, a.tolerance)?;
        let each = start.elapsed().as_secs_f64() / targets.len() as f64;
        sols.into_iter().map(|(s, c)| (s, each, Some(c))).collect()
    } else {
        use rayon::prelude::*;
        let results = rep.with_progress("solving", |p| {
            p.start(targets.len() as u64);
            targets
                .par_iter()
                .map(|t| {
                    let t0 = Instant::now();
                    let r = plan.solve(t, &opts);
                    p.add(1);
                    r.map(|s| (s, t0.elapsed().as_secs_f64(), None))
                })
                .collect::<Vec<_>>()
        });
        results.into_iter().collect::<Result<Vec<_>, _>>()?
    };
    let total = start.elapsed().as_secs_f64();
    let outside = solved.iter().filter(|s| s.0.outside).count();
    if a.targets.is_none() {
        let (s, secs, _) = &solved[0];
        rep.say(format!("solver: {}", Solver::from(a.solver).name()));
        println!("states: {}", states_text(&s.states));
        println!("reached: {:.9},{:.9},{:.9}", s.reached.x, s.reached.y, s.reached.theta);
        println!("position_error: {:.3e}", s.position_error);
        println!("angle_error: {:.3e}", s.angle_error);
        println!("distance: {:.3e}", s.distance);
        println!("seconds: {secs:.6}");
        if s.outside {
            println!(
                "outside: the target lies outside the chain's exact position bounds; this is the nearest reachable frame found"
            );
        }
    } else {
        let mut csv = String::from(
            "x,y,theta,reached_x,reached_y,reached_theta,position_error,angle_error,distance,seconds,states,outside",
        );
        if a.path {
            csv.push_str(",changes");
        }
        csv.push('\n');
        for (t, (s, secs, ch)) in targets.iter().zip(&solved) {
            csv.push_str(&format!(
                "{},{},{},{:.12},{:.12},{:.12},{:.6e},{:.6e},{:.6e},{:.6e},{},{}",
                t.x,
                t.y,
                if a.position_only { String::new() } else { t.theta.to_string() },
                s.reached.x,
                s.reached.y,
                s.reached.theta,
                s.position_error,
                s.angle_error,
                s.distance,
                secs,
                states_text(&s.states),
                s.outside
            ));
            if let Some(c) = ch {
                csv.push_str(&format!(",{c}"));
            }
            csv.push('\n');
        }
        match &a.out {
            Some(p) => {
                wsdensity::output::write_file(p, csv.as_bytes())?;
                rep.say(format!(
                    "{} solutions written to {} in {total:.3} s ({:.3} ms a target)",
                    solved.len(),
                    p.display(),
                    1e3 * total / solved.len() as f64
                ));
            }
            None => {
                let mut out = std::io::stdout().lock();
                out.write_all(csv.as_bytes()).context("standard output")?;
            }
        }
        let d: Vec<f64> = solved.iter().map(|s| s.0.distance).collect();
        let mut sorted = d.clone();
        sorted.sort_by(f64::total_cmp);
        rep.say(format!(
            "median d {:.3e}, max d {:.3e}{}",
            sorted[sorted.len() / 2],
            sorted[sorted.len() - 1],
            if outside > 0 {
                format!(", {outside} targets outside the chain's exact bounds (flagged)")
            } else {
                String::new()
            }
        ));
        if a.path {
            let changes: usize = solved.iter().filter_map(|s| s.2).sum();
            rep.say(format!("path: {changes} module state changes over {} steps", solved.len().saturating_sub(1)));
        }
    }
    if let Some(pic) = &a.picture {
        picture(&plan, &spec, &solved[0].0, &targets[0], pic)?;
        rep.say(format!("picture written to {}", pic.display()));
    }
    Ok(())
}

fn picture(plan: &Plan, spec: &Spec, s: &Solution, target: &Pose, path: &Path) -> anyhow::Result<()> {
    let title =
        format!("{}: {} solution, d = {:.2e}", spec.name, if s.outside { "outside target" } else { "IK" }, s.distance);
    wsdensity::output::write_file_picture(path, wsdensity::ik::picture::draw(plan, &s.states, target, &title))?;
    Ok(())
}
