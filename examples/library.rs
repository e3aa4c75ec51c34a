//! The library's pipeline in a few lines: the paper's manipulator (8 truss modules, 4^24
//! configurations) from its exact 4-module half, by discrete convolution and by Hermite–Fourier
//! series, compared with Monte Carlo; the result written like `wsdensity workspace` writes it.
//!
//! `cargo run --release --example library [OUT_DIR]`

use wsdensity::convolution::{self, Kernel};
use wsdensity::enumerate::{EnumerateOptions, enumerate};
use wsdensity::hermite::{Scale, Sizes, convolve, fit_segment};
use wsdensity::sample::{SampleOptions, sample};
use wsdensity::{output, spec::Spec};

fn main() -> wsdensity::Result<()> {
    let spec = Spec::paper(); // or Spec::from_file("examples/paper-section-4.toml")
    let (chain, spacing) = (&spec.chain, spec.spacing);
    let half = chain.slice(0..4); // 64^4 = 16,777,216 configurations: exact enumeration
    let segment = enumerate(&half, spacing, &EnumerateOptions::default())?;

    // Discrete convolution: the chain is the segment twice (base side first).
    let opts = convolution::Options { kernel: Kernel::MomentCorrected, ..Default::default() };
    let discrete = convolution::power(&segment, 2, &opts)?;

    // Hermite–Fourier: fit the segment (on a fine grid), square it in closed form, bin averages.
    let fit = fit_segment(&half, Sizes::cube(30), Scale::AutoFor { factors: 2 }, false, &EnumerateOptions::default())?;
    let series = convolve(&fit, &fit).bin_averages(&chain.grid(spacing)?);

    // Monte Carlo reference, with its own expected noise.
    let mc = sample(chain, spacing, &SampleOptions { samples: 20_000_000, seed: 1, ..Default::default() })?;
    println!(
        "configurations {:.4e}; Monte Carlo noise {:.2}% (xy)",
        chain.configurations().as_f64(),
        100.0 * mc.noise_l1_xy
    );
    for (name, h) in [("discrete", &discrete), ("hermite N = 30", &series)] {
        println!("{name}: mass {:.4e}, rel. L1 xy {:.2}%", h.mass(), 100.0 * h.relative_l1_xy(&mc.histogram));
    }

    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "out/library".into()));
    output::prepare_dir(&dir)?;
    let mut files = output::AtomicFiles::new();
    output::write_density(&mut files, &dir, &discrete)?;
    output::write_pictures(&mut files, &dir, &discrete, "paper manipulator, discrete convolution")?;
    files.commit()?;
    println!("wrote {}/{{density.npy, xy.png, theta.png}}", dir.display());
    Ok(())
}
