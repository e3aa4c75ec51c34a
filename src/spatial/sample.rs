//! Monte Carlo sampling of uniformly random configurations of a spatial chain.
//!
//! As in the planar [`crate::sample`]: the chain is cut into pieces of at most [`PIECE_MAX`]
//! frames, each piece tabulated once; a sample draws one frame of every table uniformly and
//! independently (exactly a uniform configuration) and composes them. Samples come in blocks of
//! [`BLOCK`], block `b` from a xoshiro256++ generator seeded with `seed` and `b`, so results
//! depend on the seed and the sample count only. The expected noise is the planar
//! [`crate::sample::expected_noise_l1`] of the counts, for the full histogram and for the
//! position marginal.

use super::counting::{chain_voxels, check_counting_memory};
use super::histogram::SpatialHistogram;
use super::module::SpatialChain;
use super::orientation::OrientationGrid;
use super::se3::Pose3;
use super::voxel::VoxelBinner;
use super::voxel::VoxelSpacing;
use crate::counter::{Counter, parallel_counts};
use crate::error::{Error, Result};
use crate::progress::{Progress, tick};
use crate::sample::expected_noise_l1;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Largest frame table of one piece (2^15 frames of 96 bytes: 3 MB).
pub const PIECE_MAX: usize = 1 << 15;

/// Samples drawn from one generator.
pub const BLOCK: u64 = 1 << 20;

/// Options of [`sample`].
#[derive(Debug, Clone, Copy)]
pub struct SpatialSampleOptions<'a> {
    /// Number of random configurations.
    pub samples: u64,
    /// Seed of the generator.
    pub seed: u64,
    /// Refuse when the counting arrays would exceed this many bytes.
    pub memory_limit: u64,
    /// Advanced by the number of samples drawn.
    pub progress: Option<&'a Progress>,
}

impl Default for SpatialSampleOptions<'_> {
    fn default() -> Self {
        SpatialSampleOptions {
            samples: 10_000_000,
            seed: 0,
            memory_limit: crate::grid::DEFAULT_MEMORY_LIMIT,
            progress: None,
        }
    }
}

/// A Monte Carlo estimate and its expected error.
#[derive(Debug, Clone)]
pub struct SpatialSampled {
    /// The estimate, scaled to the configuration count (mass = count · configurations / samples).
    pub histogram: SpatialHistogram,
    /// Samples drawn.
    pub samples: u64,
    /// Expected relative L1 error of the full histogram from sampling noise.
    pub noise_l1: f64,
    /// The same for the position marginal.
    pub noise_l1_position: f64,
}

/// Cuts a chain into pieces of at most [`PIECE_MAX`] frames (a larger module is a piece alone).
fn pieces(chain: &SpatialChain) -> Vec<Vec<Pose3>> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < chain.len() {
        let mut end = start + 1;
        let mut size = chain.modules[start].len();
        while end < chain.len() && size.saturating_mul(chain.modules[end].len()) <= PIECE_MAX {
            size *= chain.modules[end].len();
            end += 1;
        }
        out.push(chain.slice(start..end).frames());
        start = end;
    }
    out
}

/// Draws `opts.samples` uniform configurations and bins their end frames; the histogram is
/// cropped to the occupied voxels.
///
/// # Errors
/// [`Error::InvalidValue`] for zero samples, [`Error::TooMuchMemory`] past the memory limit.
pub fn sample(
    chain: &SpatialChain,
    spacing: VoxelSpacing,
    orientation: OrientationGrid,
    opts: &SpatialSampleOptions,
) -> Result<SpatialSampled> {
    if opts.samples == 0 {
        return Err(Error::invalid("sample", "samples", "must be at least 1, got 0"));
    }
    let voxels = chain_voxels(chain, spacing);
    let wide = opts.samples >= u32::MAX as u64;
    check_counting_memory(&voxels, &orientation, wide, opts.memory_limit, "Monte Carlo sampling")?;
    let tables = pieces(chain);
    let binner = VoxelBinner::new(&voxels);
    if let Some(p) = opts.progress {
        p.start(opts.samples);
    }
    let bins = voxels.len() * orientation.len();
    let counts = if wide {
        sample_counts::<u64>(&tables, &binner, &orientation, bins, opts)
    } else {
        sample_counts::<u32>(&tables, &binner, &orientation, bins, opts)
    };
    let noise_l1 = expected_noise_l1(counts.iter(), opts.samples);
    let per_voxel: Vec<u64> = counts.chunks(orientation.len()).map(|c| c.iter().sum()).collect();
    let noise_l1_position = expected_noise_l1(per_voxel.iter(), opts.samples);
    let mut histogram = SpatialHistogram::from_dense(voxels, orientation, &counts, false).cropped();
    let ln_scale = chain.configurations().ln - (opts.samples as f64).ln();
    if ln_scale < 600.0 {
        let f = ln_scale.exp();
        histogram.mass.iter_mut().for_each(|m| *m *= f);
    } else {
        histogram.log_factor = ln_scale;
    }
    Ok(SpatialSampled { histogram, samples: opts.samples, noise_l1, noise_l1_position })
}

fn sample_counts<C: Counter>(
    tables: &[Vec<Pose3>],
    binner: &VoxelBinner,
    orientation: &OrientationGrid,
    bins: usize,
    opts: &SpatialSampleOptions,
) -> Vec<u64> {
    let ncell = orientation.len() as u64;
    parallel_counts::<C, _>(opts.samples.div_ceil(BLOCK), bins, |b, hist| {
        let n = BLOCK.min(opts.samples - b * BLOCK);
        let seed = opts.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        for _ in 0..n {
            let mut f = Pose3::IDENTITY;
            for t in tables {
                // Multiply-shift of 32 random bits: bias below len/2^32 (see the planar sampler).
                let i = ((rng.next_u32() as u64 * t.len() as u64) >> 32) as usize;
                f = f.compose(&t[i]);
            }
            let key = binner.index(f.p[0], f.p[1], f.p[2]) * ncell + orientation.cell(&f.r) as u64;
            hist[key as usize].add(1);
        }
        tick(opts.progress, n);
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::enumerate::enumerate;
    use crate::spatial::module::tests::twisted_truss;

    #[test]
    fn converges_to_enumeration_within_stated_noise() {
        let chain = SpatialChain::repeat(twisted_truss(3, std::f64::consts::FRAC_PI_2), 3);
        let (sp, o) = (VoxelSpacing::cubic(0.1), OrientationGrid::new(0));
        let exact = enumerate(&chain, sp, o, &Default::default()).unwrap();
        let s = sample(&chain, sp, o, &SpatialSampleOptions { samples: 2_000_000, ..Default::default() }).unwrap();
        assert!((s.histogram.total() - exact.total()).abs() < 1e-6 * exact.total());
        let l1 = s.histogram.relative_l1_position(&exact);
        // The stated noise is the expected L1 error: the measured one is near it.
        assert!(l1 < 1.5 * s.noise_l1_position && l1 > 0.5 * s.noise_l1_position, "{l1} vs {}", s.noise_l1_position);
        // Same seed, same result.
        let again = sample(&chain, sp, o, &SpatialSampleOptions { samples: 2_000_000, ..Default::default() }).unwrap();
        assert_eq!(again.histogram.mass, s.histogram.mass);
    }
}
