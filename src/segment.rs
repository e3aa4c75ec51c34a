//! Partitioning a chain into kinematically independent segments (paper §3, step 1).
//!
//! The workspace of a chain is the convolution of its segments' workspaces, base first. Runs
//! of identical consecutive segments are grouped, so a run of B copies costs `O(log B)`
//! convolutions by repeated squaring.

use crate::manipulator::Chain;
use std::sync::Arc;

/// Segments are at most this many configurations by default (2^24: enumerated in ~50 ms).
pub const DEFAULT_SEGMENT_CONFIGURATIONS: f64 = 16_777_216.0;

/// A run of `count` identical consecutive segments.
#[derive(Debug, Clone)]
pub struct Run {
    /// The segment.
    pub segment: Chain,
    /// How many times it repeats.
    pub count: usize,
}

/// The default segment length: the largest `S ≤ len/2` (at least 1) whose first segment has
/// at most [`DEFAULT_SEGMENT_CONFIGURATIONS`] configurations, so that at least two segments are
/// convolved.
///
/// Linear in the chain length: the prefix count only grows, so the scan stops at the first
/// prefix past the limit.
pub fn default_segment_length(chain: &Chain) -> usize {
    default_segment_length_of(chain.modules.iter().map(|m| m.len()), chain.len())
}

/// [`default_segment_length`] of any chain given its modules' state counts (base first) and its
/// length: the spatial chains ([`crate::spatial::convolution`]) use the same rule.
pub fn default_segment_length_of(sizes: impl Iterator<Item = usize>, len: usize) -> usize {
    let mut best = 1;
    let mut count = 1.0f64;
    for (s, n) in sizes.take((len / 2).max(1)).enumerate() {
        count *= n as f64;
        if count > DEFAULT_SEGMENT_CONFIGURATIONS {
            break;
        }
        best = s + 1;
    }
    best
}

fn same_modules(a: &Chain, b: &Chain) -> bool {
    a.len() == b.len() && a.modules.iter().zip(&b.modules).all(|(x, y)| Arc::ptr_eq(x, y) || x == y)
}

/// Cuts `chain` into consecutive segments of `length` modules (the last may be shorter) and
/// groups identical neighbours into runs, base first.
///
/// # Panics
/// When `length` is zero.
pub fn segment_runs(chain: &Chain, length: usize) -> Vec<Run> {
    assert!(length > 0, "expected a positive segment length, got 0");
    let mut runs: Vec<Run> = Vec::new();
    let mut start = 0;
    while start < chain.len() {
        let seg = chain.slice(start..(start + length).min(chain.len()));
        match runs.last_mut() {
            Some(r) if same_modules(&r.segment, &seg) => r.count += 1,
            _ => runs.push(Run { segment: seg, count: 1 }),
        }
        start += length;
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::{Module, linspace};

    #[test]
    fn paper_chain_is_two_halves() {
        let l = linspace(4, 0.15, 0.25);
        let chain = Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), 8);
        assert_eq!(default_segment_length(&chain), 4);
        let runs = segment_runs(&chain, 4);
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].count, 2);
        let runs = segment_runs(&chain, 3);
        assert_eq!(runs.iter().map(|r| (r.segment.len(), r.count)).collect::<Vec<_>>(), vec![(3, 2), (2, 1)]);
    }

    #[test]
    fn mixed_chain_runs() {
        let a = Arc::new(Module::prismatic("a", &[0.1, 0.2]).unwrap());
        let b = Arc::new(Module::prismatic("b", &[0.3]).unwrap());
        let chain = Chain::new(vec![a.clone(), a.clone(), a.clone(), a, b]);
        let runs = segment_runs(&chain, 2);
        assert_eq!(runs.iter().map(|r| r.count).collect::<Vec<_>>(), vec![2, 1]);
        assert_eq!(runs[1].segment.modules[0].name, "b");
    }
}
