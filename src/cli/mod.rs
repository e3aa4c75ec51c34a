//! Argument definitions and the dispatch to each subcommand.

mod commands;
mod report;

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Workspace densities of discretely actuated manipulators on SE(2).
///
/// Every SPEC argument is optional: without it the paper's Section 4 manipulator (8 truss
/// modules, 4^24 ≈ 2.8e14 configurations) is used. Spec format: see examples/*.toml.
#[derive(Debug, Parser)]
#[command(name = "wsdensity", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// Print nothing but errors.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Describe a manipulator: states per module, configuration count, grid extent, memory.
    Info(InfoArgs),
    /// Exact workspace histogram by brute-force enumeration of every configuration.
    Enumerate(EnumerateArgs),
    /// Monte Carlo workspace histogram from uniformly random configurations.
    Sample(SampleArgs),
}

/// Options shared by the commands that read a spec.
#[derive(Debug, Args)]
pub struct SpecArg {
    /// Manipulator spec (TOML). Default: the paper's Section 4 manipulator (built in).
    pub spec: Option<PathBuf>,
}

/// Limits shared by the computing commands.
#[derive(Debug, Args, Clone, Copy)]
pub struct Limits {
    /// Refuse any grid-sized array set larger than this many MiB.
    #[arg(long, default_value_t = 4096, value_name = "MIB")]
    pub memory_limit: u64,
}

/// `info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    #[command(flatten)]
    pub spec: SpecArg,
}

/// `enumerate`.
#[derive(Debug, Args)]
pub struct EnumerateArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// Output directory (created if missing): density.npy, density.json, xy.png, theta.png.
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// Refuse chains with more configurations than this (default 2^34 ≈ 1.7e10, ~30 s).
    #[arg(long, default_value_t = wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS, value_name = "N")]
    pub max_configurations: f64,
    #[command(flatten)]
    pub limits: Limits,
}

/// `sample`.
#[derive(Debug, Args)]
pub struct SampleArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// Output directory (created if missing): density.npy, density.json, xy.png, theta.png.
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of random configurations.
    #[arg(long, short = 'n', default_value_t = 100_000_000, value_name = "N")]
    pub samples: u64,
    /// Seed of the random generator (results depend on seed and sample count only).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub limits: Limits,
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let rep = report::Reporter::new(cli.quiet);
    match cli.command {
        Command::Info(a) => commands::info(&rep, &a),
        Command::Enumerate(a) => commands::enumerate(&rep, &a),
        Command::Sample(a) => commands::sample(&rep, &a),
    }
}
