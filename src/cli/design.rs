//! `wsdensity design`: module parameters for a prescribed density (library: `wsdensity::design`).

use anyhow::{Context, bail};
use clap::Args;
use std::path::{Path, PathBuf};
use wsdensity::design::{self, Aggregate, Objective, Options, Problem, Region, RegionBox, Vary};

/// What the design aims for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ObjectiveArg {
    /// Match a target density (--target DIR): minimise the relative L1 distance on the target's
    /// grid, of the unit-mass densities (the shape) unless --absolute.
    Match,
    /// Maximise the minimum (or --aggregate mean) density over --region boxes / --frames.
    Region,
}

/// How region densities are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AggregateArg {
    /// The worst-covered bin.
    Min,
    /// The mean over the region's bins.
    Mean,
}

/// `wsdensity design` arguments.
#[derive(Debug, Args)]
pub struct DesignArgs {
    /// Manipulator spec (TOML). Default: the paper's Section 4 manipulator (built in).
    pub spec: Option<PathBuf>,
    /// A parameter and its bounds, MODULE.FIELD=LO..HI (repeatable): vgt.width, vgt.legs.min,
    /// vgt.left.max, elbow.length, elbow.angles.max, slide.extensions[1], vgt.legs.states
    /// (integers). The spec's value is the start.
    #[arg(long = "vary", value_name = "PATH=LO..HI", required = true)]
    pub vary: Vec<String>,
    /// The objective.
    #[arg(long, value_enum, default_value = "match")]
    pub objective: ObjectiveArg,
    /// match: the target result directory (density.npy + density.json).
    #[arg(long, value_name = "DIR")]
    pub target: Option<PathBuf>,
    /// match: compare the densities themselves, not their unit-mass shapes.
    #[arg(long)]
    pub absolute: bool,
    /// region: a box X0..X1,Y0..Y1[,T0..T1] (repeatable; all angles without T0..T1).
    #[arg(long = "region", value_name = "BOX", allow_hyphen_values = true)]
    pub regions: Vec<String>,
    /// region: a CSV file of frames x,y,theta (one a line) that must be covered.
    #[arg(long, value_name = "FILE")]
    pub frames: Option<PathBuf>,
    /// region: maximise the minimum or the mean density over the region.
    #[arg(long, value_enum, default_value = "min")]
    pub aggregate: AggregateArg,
    /// region: designs that leave part of the region unreached are infeasible.
    #[arg(long)]
    pub require_reach: bool,
    /// Most density evaluations of the search.
    #[arg(long, default_value_t = 300, value_name = "N")]
    pub evaluations: usize,
    /// Stop searching after S seconds (the final re-evaluation comes after).
    #[arg(long, value_name = "S")]
    pub time_limit: Option<f64>,
    /// Seed of the optimiser.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Initial CMA-ES step, as a fraction of each parameter's range.
    #[arg(long, default_value_t = 0.25)]
    pub sigma: f64,
    /// Evaluate the points of a CMA-ES generation concurrently (the same points and result as
    /// the default, one after another; each evaluation is parallel on its own, and on a shared
    /// 2-core machine this measured no faster).
    #[arg(long)]
    pub parallel: bool,
    /// Output directory (default: design-<spec name>).
    #[arg(long, short, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

fn objective(a: &DesignArgs) -> anyhow::Result<Objective> {
    match a.objective {
        ObjectiveArg::Match => {
            if !a.regions.is_empty() || a.frames.is_some() || a.require_reach {
                bail!("--region, --frames and --require-reach belong to --objective region, not match");
            }
            let Some(dir) = &a.target else {
                bail!("--objective match needs --target DIR (a result directory with density.npy and density.json)")
            };
            Ok(Objective::match_dir(dir, a.absolute)
                .with_context(|| format!("cannot use the target {}", dir.display()))?)
        }
        ObjectiveArg::Region => {
            if a.target.is_some() || a.absolute {
                bail!("--target and --absolute belong to --objective match, not region");
            }
            if a.regions.is_empty() && a.frames.is_none() {
                bail!("--objective region needs --region X0..X1,Y0..Y1[,T0..T1] or --frames FILE.csv");
            }
            let mut region = Region {
                boxes: a.regions.iter().map(|r| RegionBox::parse(r)).collect::<Result<_, _>>()?,
                frames: vec![],
            };
            if let Some(f) = &a.frames {
                region.add_frames_csv(f)?;
            }
            let aggregate = match a.aggregate {
                AggregateArg::Min => Aggregate::Min,
                AggregateArg::Mean => Aggregate::Mean,
            };
            Ok(Objective::Region { region, aggregate, require_reach: a.require_reach })
        }
    }
}

fn percent_or_density(o: &Objective, v: f64) -> String {
    if o.maximises() { format!("{v:.6e}") } else { format!("{:.4}%", 100.0 * v) }
}

/// Runs `wsdensity design`.
pub fn design(quiet: bool, a: &DesignArgs) -> anyhow::Result<()> {
    let say = |s: String| {
        if !quiet {
            println!("{s}");
        }
    };
    let vary = a.vary.iter().map(|v| Vary::parse(v)).collect::<Result<Vec<_>, _>>()?;
    let problem = match &a.spec {
        Some(p) => Problem::from_file(p, &vary)?,
        None => Problem::new(wsdensity::spec::PAPER_SECTION_4, "<built-in paper-section-4>", Path::new("."), &vary)?,
    };
    let objective = objective(a)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(format!("design-{}", problem.start.name)));
    wsdensity::output::prepare_dir(&out).with_context(|| format!("cannot use output directory {}", out.display()))?;
    say(format!(
        "design of {} ({}): {} parameter(s), objective {}, up to {} evaluations{}; search by {}",
        problem.start.name,
        problem.source,
        problem.parameters.len(),
        objective.name(),
        a.evaluations,
        a.time_limit.map(|t| format!(" or {t} s")).unwrap_or_default(),
        design::evaluation_method(&problem.start.chain).describe()
    ));
    let opts = Options {
        evaluations: a.evaluations,
        time_limit: a.time_limit,
        seed: a.seed,
        sigma: a.sigma,
        parallel: a.parallel,
        ..Options::default()
    };
    let d = design::design(&problem, &objective, &opts)?;
    say(format!(
        "{} evaluations ({} infeasible, {} repeats answered from the cache) in {:.1} s, {} CMA-ES run(s); {}",
        d.evaluations.len(),
        d.infeasible(),
        d.repeats,
        d.search_seconds,
        d.runs,
        d.termination
    ));
    say(format!("final re-evaluation by {}", d.best.workspace.method.describe()));
    for (i, p) in d.parameters.iter().enumerate() {
        say(format!(
            "  {:<24} start {:<10} best {:<10.6} bounds {}..{}",
            p.path, p.start, d.best.values[i], p.lo, p.hi
        ));
    }
    say(format!(
        "objective ({}): start {} → best {}{}",
        if objective.maximises() { "maximised" } else { "minimised" },
        percent_or_density(&objective, d.start.score.value),
        percent_or_density(&objective, d.best.score.value),
        if objective.maximises() && d.start.score.value > 0.0 {
            format!(" (×{:.3})", d.best.score.value / d.start.score.value)
        } else {
            String::new()
        }
    ));
    if let Some(xy) = d.best.score.xy_l1 {
        say(format!("xy-marginal relative L1 of the best: {:.4}%", 100.0 * xy));
    }
    design::write(&out, &d, &objective, &problem.source)?;
    say(format!(
        "wrote {}/{{design.toml, design.json, density.npy, density.json, design.png, xy.png, theta.png}}",
        out.display()
    ));
    Ok(())
}
