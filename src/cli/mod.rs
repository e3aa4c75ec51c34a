//! The command line: [`args`] parses and converts arguments once into typed options, each
//! command module calls the library, [`result`] writes what they computed.
//!
//! Dependencies flow one way: `args` and `result` are used by the command modules
//! (`commands`, `series`, `compare`, `paper`); no command module uses another, except that the
//! spec commands of `commands` hand spatial specs (`space = "SE3"`) to `spatial`.

mod args;
mod commands;
mod compare;
mod design;
mod ik;
mod paper;
mod report;
mod result;
mod series;
mod spatial;

pub use args::*;

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let rep = report::Reporter::new(cli.quiet);
    match cli.command {
        Command::Info(a) => commands::info(&rep, &a),
        Command::Enumerate(a) => commands::enumerate(&rep, &a),
        Command::Sample(a) => commands::sample(&rep, &a),
        Command::Workspace(a)
            if a.paper && a.model.is_none() && a.factor_level.is_none() && !spatial::is_spatial(&a.spec)? =>
        {
            paper::reproduce(&rep, &a)
        }
        Command::Workspace(a) => commands::workspace(&rep, &a),
        Command::Compare(a) => compare::compare(&rep, &a),
        Command::Convolve(a) => match (Input::of(&a.a), Input::of(&a.b)) {
            (Input::Series, Input::Series) => series::convolve(&rep, &a),
            (Input::Histogram, Input::Histogram) => commands::convolve(&rep, &a),
            _ => anyhow::bail!(
                "cannot convolve a series file with a histogram: {} and {} must both be series files or both result directories",
                a.a.display(),
                a.b.display()
            ),
        },
        Command::Power(a) => {
            anyhow::ensure!(a.times > 0, "--times must be at least 1, got 0");
            match Input::of(&a.a) {
                Input::Series => series::power(&rep, &a),
                Input::Histogram => commands::power(&rep, &a),
            }
        }
        Command::Fit(a) => series::fit(&rep, &a),
        Command::Evaluate(a) => series::evaluate(&rep, &a),
        Command::Diff(a) => commands::diff(&a),
        Command::IkPlan(a) => ik::ik_plan(&rep, &a),
        Command::Ik(a) => ik::ik(&rep, &a),
        Command::Design(a) => design::design(cli.quiet, &a),
    }
}
