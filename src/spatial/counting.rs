//! The grids and counting arrays an exact count (enumeration or Monte Carlo) works on: the
//! voxel grid of a chain and the memory check of its counting arrays.

use super::module::SpatialChain;
use super::orientation::OrientationGrid;
use super::voxel::{VoxelGrid, VoxelSpacing};
use crate::error::Result;

/// The voxel grid holding every end position of `chain` (from
/// [`SpatialChain::position_bounds`], one voxel of padding a side).
pub fn chain_voxels(chain: &SpatialChain, spacing: VoxelSpacing) -> VoxelGrid {
    VoxelGrid::covering(spacing, &chain.position_bounds(), 1)
}

/// Bytes of the counting arrays a binning run over `voxels × cells` needs with `threads`
/// workers (u32 or u64 counters per worker, plus the summed u64 array).
pub fn counting_bytes(voxels: &VoxelGrid, orientation: &OrientationGrid, threads: u64, wide: bool) -> u64 {
    let bins = voxels.len() as u64 * orientation.len() as u64;
    bins.saturating_mul(threads.saturating_mul(if wide { 8 } else { 4 }) + 8)
}

/// Refuses with [`crate::Error::TooMuchMemory`] when counting on `voxels × cells` would exceed
/// `limit`.
///
/// # Errors
/// [`crate::Error::TooMuchMemory`] naming the shape.
pub fn check_counting_memory(
    voxels: &VoxelGrid,
    orientation: &OrientationGrid,
    wide: bool,
    limit: u64,
    what: &str,
) -> Result<()> {
    let threads = rayon::current_num_threads() as u64;
    let per_voxel = counting_bytes(&VoxelGrid { nx: 1, ny: 1, nz: 1, ..*voxels }, orientation, threads, wide);
    voxels.check_memory(per_voxel, 1, limit, &format!("{what} with {} orientation cells", orientation.len()))
}
