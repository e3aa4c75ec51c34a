//! A k-d tree of every end frame of a (sub)chain, for exact nearest-frame queries under the
//! distance `d` ([docs/ik.md](../../docs/ik.md), "Why meet in the middle is exact").
//!
//! Frames are points `(x, y, ℓθ)` in a `kiddo` tree (θ wrapped to `[−π, π)`), so Euclidean
//! distance there is `d` except for the wrap in θ. The design enters every frame a second and a
//! third time at `θ ± 2π`; we store each frame once and instead query the query's image at
//! `θ ∓ 2π` whenever that image could be nearer than the best frame found so far. The minimum is
//! the same (for θ values in one turn the copy `θ_g ± 2π` is near `θ_q` exactly when `θ_g` is near
//! the image `θ_q ∓ 2π`), at a third of the memory — 2^24 frames stay at ~0.5 GB instead of 1.5.
//!
//! A tree is written to a file with kiddo's `rkyv` archive ([`FrameTree::write`]) and opened again
//! without rebuilding ([`FrameTree::open`]): the file is memory-mapped and queried in place (kiddo
//! queries an archived tree exactly as a built one), so opening a 2^24-frame tree takes
//! milliseconds; pages are read from disk as queries touch them.

use crate::error::{Error, Result};
use crate::manipulator::Chain;
use crate::se2::{Frame, Pose, wrap_angle};
use kiddo::kd_tree::ArchivedKdTree;
use kiddo::leaf_strategy::VecOfArenas;
use kiddo::{Eytzinger, ImmutableKdTree, SquaredEuclidean};
use std::f64::consts::PI;
use std::io::Write as _;
use std::num::NonZero;
use std::path::Path;

/// The archived form of [`ImmutableKdTree<f64, 3>`] (the same type parameters).
type ArchivedTree = ArchivedKdTree<f64, u32, Eytzinger, VecOfArenas<f64, u32, 3, 32>, 3, 32>;

/// Where a tree's nodes live: built in memory, or a memory-mapped archive validated on opening.
enum Store {
    Built(ImmutableKdTree<f64, 3>),
    Mapped(memmap2::Mmap),
}

/// Runs `$body` with `$t` bound to the tree, whichever store holds it (kiddo's query builder
/// has the same methods on both).
macro_rules! with_tree {
    ($store:expr, |$t:ident| $body:expr) => {
        match $store {
            Store::Built($t) => $body,
            Store::Mapped(m) => {
                // SAFETY: the bytes were validated by `rkyv::access` in `FrameTree::open` and a
                // read-only map does not change (plans are replaced by rename, never rewritten in place).
                let $t = unsafe { rkyv::access_unchecked::<ArchivedTree>(m) };
                $body
            }
        }
    };
}

/// Bytes a tree needs per frame (point, item index and the tree's own layout), for the
/// memory check before building.
pub const BYTES_PER_FRAME: u64 = 48;

/// The largest tree: item indices are `u32`.
pub const MAX_FRAMES: u64 = u32::MAX as u64;

/// A nearest frame: its configuration index (mixed radix over the sub-chain's modules, the last
/// module fastest) and its squared distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Configuration index in state order.
    pub index: u64,
    /// `d²` to the query.
    pub distance2: f64,
}

/// A k-d tree over every end frame of a chain.
pub struct FrameTree {
    store: Store,
    radix: Vec<usize>,
    angle_weight: f64,
    len: u64,
}

impl std::fmt::Debug for FrameTree {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "FrameTree {{ frames: {}, modules: {:?}, angle_weight: {}, mapped: {} }}",
            self.len,
            self.radix,
            self.angle_weight,
            matches!(self.store, Store::Mapped(_))
        )
    }
}

/// Memory a tree of `frames` frames needs, in bytes.
pub fn tree_bytes(frames: u64) -> u64 {
    frames.saturating_mul(BYTES_PER_FRAME)
}

impl FrameTree {
    /// The tree of every end frame of `chain` with angle weight `ℓ` (`ℓ = 0`: positions only).
    ///
    /// # Errors
    /// [`Error::TooMuchMemory`] when the tree would exceed `memory_limit` bytes or `2^32` frames;
    /// [`Error::InvalidValue`] for an empty chain or a negative or non-finite `ℓ`.
    ///
    /// # Panics
    /// Never: the frame count is checked before it is used.
    pub fn build(chain: &Chain, angle_weight: f64, memory_limit: u64) -> Result<FrameTree> {
        if !(angle_weight.is_finite() && angle_weight >= 0.0) {
            return Err(Error::invalid("IK", "angle_weight", format!("must be finite and ≥ 0, got {angle_weight}")));
        }
        if chain.is_empty() {
            return Err(Error::invalid("IK tail tree", "modules", "the tail must hold at least one module"));
        }
        let count = chain.configurations();
        let frames = count.exact.filter(|&n| n <= MAX_FRAMES as u128).map(|n| n as u64);
        let needed = frames.map(tree_bytes).unwrap_or(u64::MAX);
        if frames.is_none() || needed > memory_limit {
            return Err(Error::TooMuchMemory {
                what: format!("a k-d tree of the {count} end frames of {} modules", chain.len()),
                needed_mib: count.as_f64() * BYTES_PER_FRAME as f64 / 1048576.0,
                limit_mib: memory_limit as f64 / 1048576.0,
                hint: "; use a shorter exact tail (--exact-tail) or raise --memory-limit".into(),
            });
        }
        let n = frames.expect("checked");
        // Prefix sharing: the frames of all but the last module once, then one composition each.
        let last = chain.modules.last().expect("non-empty");
        let head = chain.slice(0..chain.len() - 1).frames();
        let states: Vec<Frame> = last.states.iter().map(Frame::from_pose).collect();
        let mut points = Vec::with_capacity(n as usize);
        for p in &head {
            for s in &states {
                let f = p.compose(s);
                points.push([f.x, f.y, angle_weight * f.theta]);
            }
        }
        drop(head);
        let tree = ImmutableKdTree::new_from_slice(&points)
            .map_err(|e| Error::invalid("IK tail tree", "frames", format!("the k-d tree could not be built: {e:?}")))?;
        Ok(FrameTree {
            store: Store::Built(tree),
            radix: chain.modules.iter().map(|m| m.len()).collect(),
            angle_weight,
            len: n,
        })
    }

    /// Writes the tree to `path` as kiddo's `rkyv` archive (through a temporary name, so the file
    /// is only ever read complete) and returns its size in bytes.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file; [`Error::InvalidValue`] when the archive cannot be written.
    pub fn write(&self, path: &Path) -> Result<u64> {
        let tmp = path.with_extension("tmp");
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
        match &self.store {
            Store::Built(t) => {
                rkyv::api::high::to_bytes_in::<_, rkyv::rancor::Error>(t, rkyv::ser::writer::IoWriter::new(&mut out))
                    .map_err(|e| {
                    Error::invalid("IK tail tree", path.display().to_string(), format!("cannot archive: {e}"))
                })?;
            }
            Store::Mapped(m) => out.write_all(m).map_err(|e| Error::io(&tmp, e))?,
        }
        let file = out.into_inner().map_err(|e| Error::io(&tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&tmp, e))?;
        let bytes = file.metadata().map_err(|e| Error::io(&tmp, e))?.len();
        drop(file);
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
        Ok(bytes)
    }

    /// Opens a tree written by [`FrameTree::write`] for the end frames of `chain` with angle
    /// weight `ℓ`, without rebuilding it: the file is memory-mapped, its archive validated, its
    /// size checked against the chain, and a few frames of the chain looked up (each must be in
    /// the tree at distance 0), so a tree of another chain or weight is refused.
    ///
    /// # Errors
    /// [`Error::Io`] for a missing file; [`Error::Parse`] naming the file for a malformed or
    /// truncated archive or one that does not hold `chain`'s frames.
    pub fn open(path: &Path, chain: &Chain, angle_weight: f64) -> Result<FrameTree> {
        let bad = |m: String| Error::Parse { path: path.into(), message: m };
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        // SAFETY: a read-only private map; plan files are written under a temporary name and
        // renamed into place, so a map never sees its file change (see `with_tree!`).
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| Error::io(path, e))?;
        let archived = rkyv::access::<ArchivedTree, rkyv::rancor::Error>(&map)
            .map_err(|e| bad(format!("not a valid k-d tree archive ({e})")))?;
        let want = chain.configurations().exact.unwrap_or(u128::MAX);
        if archived.size() as u128 != want {
            return Err(bad(format!(
                "the tree holds {} frames, the exact tail ({} modules) has {want}",
                archived.size(),
                chain.len()
            )));
        }
        let tree = FrameTree {
            store: Store::Mapped(map),
            radix: chain.modules.iter().map(|m| m.len()).collect(),
            angle_weight,
            len: want as u64,
        };
        // Spot checks: configurations spread over the index range must be in the tree exactly.
        let n = tree.len;
        for i in 0..17u64 {
            let index = ((n - 1) as u128 * i as u128 / 16) as u64;
            let states = tree.states(index);
            let g = super::distance::end_frame(chain, &states);
            let hit = tree.nearest(&g);
            if hit.distance2 > 1e-18 {
                return Err(bad(format!(
                    "configuration {index} of the exact tail is not in the tree (nearest at d = {:.3e}): \
                     it was built for other frames or another angle weight",
                    hit.distance2.sqrt()
                )));
            }
        }
        Ok(tree)
    }

    /// True when the tree is a memory-mapped file ([`FrameTree::open`]).
    pub fn is_mapped(&self) -> bool {
        matches!(self.store, Store::Mapped(_))
    }

    /// Number of frames.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Never true (a tree holds at least one frame).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The angle weight the tree was built with.
    pub fn angle_weight(&self) -> f64 {
        self.angle_weight
    }

    /// The states (one per module, base first) of configuration `index`.
    pub fn states(&self, index: u64) -> Vec<usize> {
        let mut out = vec![0; self.radix.len()];
        let mut rest = index;
        for (o, &k) in out.iter_mut().zip(&self.radix).rev() {
            *o = (rest % k as u64) as usize;
            rest /= k as u64;
        }
        out
    }

    /// The nearest frame to `query` under `d` (θ wrap exact) with `d² < bound2`, if any.
    pub fn nearest_within(&self, query: &Pose, bound2: f64) -> Option<Nearest> {
        let theta = wrap_angle(query.theta);
        let l = self.angle_weight;
        let mut best: Option<Nearest> = None;
        let mut bound = bound2;
        let probe = |t: f64, best: &mut Option<Nearest>, bound: &mut f64| {
            let p = [query.x, query.y, l * t];
            if bound.is_finite() {
                let r = with_tree!(&self.store, |t| t
                    .query(&p)
                    .nearest_n::<SquaredEuclidean<f64>>(NonZero::<usize>::MIN)
                    .within(*bound)
                    .execute());
                if let Some(hit) = r.first()
                    && hit.distance < *bound
                {
                    *bound = hit.distance;
                    *best = Some(Nearest { index: hit.item as u64, distance2: hit.distance });
                }
            } else {
                let hit = with_tree!(&self.store, |t| t.query(&p).nearest_one::<SquaredEuclidean<f64>>().execute());
                *bound = hit.distance;
                *best = Some(Nearest { index: hit.item as u64, distance2: hit.distance });
            }
        };
        probe(theta, &mut best, &mut bound);
        if l > 0.0 {
            let gap = l * (PI - theta.abs());
            if gap * gap < bound {
                let image = if theta >= 0.0 { theta - 2.0 * PI } else { theta + 2.0 * PI };
                probe(image, &mut best, &mut bound);
            }
        }
        best
    }

    /// The nearest frame to `query` under `d`.
    ///
    /// # Panics
    /// Never: a tree holds at least one frame, so an unbounded query always finds one.
    pub fn nearest(&self, query: &Pose) -> Nearest {
        self.nearest_within(query, f64::INFINITY).expect("a tree holds at least one frame")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::distance::errors;
    use crate::manipulator::{Module, linspace};
    use rand::{RngExt, SeedableRng};

    #[test]
    fn nearest_matches_a_scan_including_the_wrap() {
        let r = Module::revolute("r", 0.3, &linspace(7, -3.0, 3.0)).unwrap();
        let chain = Chain::repeat(r, 3);
        let frames = chain.frames();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        for l in [0.0, 0.2, 1.0] {
            let tree = FrameTree::build(&chain, l, 1 << 30).unwrap();
            // A frame of the chain: at distance 0, so not within a bound of 0.
            let f = frames[100].pose();
            assert!(tree.nearest_within(&f, 0.0).is_none());
            assert!(tree.nearest_within(&f, 1e-20).is_some_and(|h| h.distance2 < 1e-24));
            for _ in 0..300 {
                let q = Pose::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-PI..PI));
                let scan =
                    frames.iter().map(|f| errors(&f.pose(), &q, l, l == 0.0).distance).fold(f64::INFINITY, f64::min);
                let hit = tree.nearest(&q);
                assert!((hit.distance2.sqrt() - scan).abs() < 1e-12, "ℓ = {l}: {} vs {scan}", hit.distance2.sqrt());
                let states = tree.states(hit.index);
                let g = crate::ik::distance::end_frame(&chain, &states);
                assert!((errors(&g, &q, l, l == 0.0).distance - scan).abs() < 1e-12);
                assert!(tree.nearest_within(&q, scan * scan * 0.999).is_none());
                // The bound is strict: the nearest frame itself is not within its own distance.
                assert!(tree.nearest_within(&q, hit.distance2).is_none(), "ℓ = {l}");
                assert_eq!(tree.nearest_within(&q, hit.distance2 * 1.001 + 1e-300), Some(hit));
            }
        }
    }

    #[test]
    fn written_trees_open_mapped_and_answer_alike() {
        let r = Module::revolute("r", 0.3, &linspace(7, -3.0, 3.0)).unwrap();
        let chain = Chain::repeat(r.clone(), 3);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.rkyv");
        let built = FrameTree::build(&chain, 0.2, 1 << 30).unwrap();
        let bytes = built.write(&path).unwrap();
        assert_eq!(bytes, std::fs::metadata(&path).unwrap().len());
        let opened = FrameTree::open(&path, &chain, 0.2).unwrap();
        assert!(opened.is_mapped() && !built.is_mapped() && opened.len() == built.len());
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(9);
        for _ in 0..500 {
            let q = Pose::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-PI..PI));
            assert_eq!(opened.nearest(&q), built.nearest(&q));
            let b = rng.random_range(0.0..0.05);
            assert_eq!(opened.nearest_within(&q, b), built.nearest_within(&q, b));
        }
        // A mapped tree writes the same bytes again.
        let again = dir.path().join("u.rkyv");
        opened.write(&again).unwrap();
        assert_eq!(std::fs::read(&again).unwrap(), std::fs::read(&path).unwrap());
        // Another chain, another weight, a truncated or foreign file: refused, naming the file.
        let other = Chain::repeat(Module::revolute("r", 0.31, &linspace(7, -3.0, 3.0)).unwrap(), 3);
        let e = FrameTree::open(&path, &other, 0.2).unwrap_err().to_string();
        assert!(e.contains("t.rkyv") && e.contains("not in the tree"), "{e}");
        assert!(FrameTree::open(&path, &chain, 0.3).is_err());
        let e = FrameTree::open(&path, &Chain::repeat(r, 2), 0.2).unwrap_err().to_string();
        assert!(e.contains("holds 343 frames"), "{e}");
        let full = std::fs::read(&path).unwrap();
        std::fs::write(&path, &full[..full.len() / 2]).unwrap();
        assert!(FrameTree::open(&path, &chain, 0.2).unwrap_err().to_string().contains("t.rkyv"));
        std::fs::write(&path, b"not a tree at all").unwrap();
        assert!(FrameTree::open(&path, &chain, 0.2).is_err());
    }

    #[test]
    fn refuses_past_the_memory_limit() {
        let p = Module::prismatic("p", &[0.1, 0.2]).unwrap();
        let e = FrameTree::build(&Chain::repeat(p, 20), 0.1, 1 << 20).unwrap_err();
        assert!(e.to_string().contains("k-d tree") && e.to_string().contains("--exact-tail"), "{e}");
        // The limit is inclusive, and the refusal quotes both sides in MiB.
        let chain = Chain::repeat(Module::revolute("r", 0.3, &linspace(7, -3.0, 3.0)).unwrap(), 3);
        let need = tree_bytes(343);
        assert_eq!(need, 343 * BYTES_PER_FRAME);
        let tree = FrameTree::build(&chain, 0.2, need).unwrap();
        assert_eq!((tree.len(), tree.is_empty(), tree.angle_weight()), (343, false, 0.2));
        match FrameTree::build(&chain, 0.2, need - 1).unwrap_err() {
            Error::TooMuchMemory { needed_mib, limit_mib, .. } => {
                assert_eq!(needed_mib, need as f64 / 1048576.0);
                assert_eq!(limit_mib, (need - 1) as f64 / 1048576.0);
            }
            e => panic!("{e}"),
        }
        let debug = format!("{tree:?}");
        assert!(
            debug.contains("frames: 343") && debug.contains("[7, 7, 7]") && debug.contains("mapped: false"),
            "{debug}"
        );
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            let e = FrameTree::build(&chain, bad, need).unwrap_err().to_string();
            assert!(e.contains("angle_weight"), "{bad}: {e}");
        }
    }

    #[test]
    fn opening_spot_checks_reach_the_last_configuration() {
        // The first module has 20 states, so its last state shows only in the top 1/20 of the
        // index range (the base module varies slowest): a chain that differs there alone is
        // caught only by a check at the very end of the range.
        let r = |last: f64| {
            let mut angles = linspace(20, -1.0, 1.0);
            angles[19] = last;
            Module::revolute("r", 0.3, &angles).unwrap()
        };
        let small = Module::revolute("s", 0.2, &linspace(3, -0.5, 0.5)).unwrap();
        let chain = |last| {
            Chain::new(vec![
                std::sync::Arc::new(r(last)),
                std::sync::Arc::new(small.clone()),
                std::sync::Arc::new(small.clone()),
            ])
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.rkyv");
        FrameTree::build(&chain(1.0), 0.2, 1 << 30).unwrap().write(&path).unwrap();
        let opened = FrameTree::open(&path, &chain(1.0), 0.2).unwrap();
        assert!(format!("{opened:?}").contains("mapped: true"));
        let e = FrameTree::open(&path, &chain(1.01), 0.2).unwrap_err().to_string();
        assert!(e.contains("configuration 179") && e.contains("not in the tree"), "{e}");
    }
}
