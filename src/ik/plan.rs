//! A solver plan: everything that depends only on the chain and the settings, computed once —
//! the tail fields `ρ_m` ([`super::density`]), the k-d tree of the exact tail's frames
//! ([`super::tree`]) and the suffix hulls ([`super::reach`]) — so that a query takes
//! milliseconds ([docs/ik.md](../../docs/ik.md)).

use super::density::{TailField, TailOptions, for_each_tail};
use super::distance::{Errors, default_angle_weight, end_frame, errors};
use super::reach::Reach;
use super::tree::FrameTree;
use crate::error::{Error, Result};
use crate::grid::Spacing;
use crate::manipulator::Chain;
use crate::se2::{Frame, Pose};
use std::sync::OnceLock;
use std::time::Instant;

/// The default bound on the exact tail's frames (`--exact-tail` picks the largest tail within it).
pub const DEFAULT_MAX_TAIL_FRAMES: u64 = 1 << 24;

/// The default beam width and completions, chosen by measurement on the paper's 8-module arm
/// (40 unif targets solved exactly, 300 reach targets; CPU time a query on the loaded 2-core
/// machine, so only the ratios count): completing every child, W = 16, 24, 32 gave a median gap
/// to the optimum of 1.15e-4, 0.94e-4, 0.82e-4 (reach median d 8.3e-5, 7.4e-5, 6.5e-5); the
/// completions' tree queries are ~70% of the time (perf), so fewer completions from a wider
/// beam: W = 48 with C = 768 gave 0.82e-4 (reach 7.8e-5) at 0.63× the CPU time of W = 32 with
/// all 2048, and W = 48 with C = 1024 0.80e-4 at 0.87×. The Fig. 1 arm's head (2 modules,
/// 64 children) is searched whole by any W ≥ 8 and C ≥ 64.
pub const DEFAULT_BEAM: usize = 48;

/// The default number of last-level children the beam completes by a tail query, per module
/// of the head: `C = DEFAULT_COMPLETIONS_PER_HEAD_MODULE · (B − M)`, at most all the children
/// ([`default_completions`]). On the paper's 8-module arm (head 4) that is the 768 measured at
/// [`DEFAULT_BEAM`]; after a longer head the last level's cost order predicts the reachable `d`
/// less well and the cheapest 768 children miss good heads, so the error grew with `B` (median
/// gap to re-solving the last 6 modules 2.1e-5, 4.2e-5, 9.1e-5 at B = 16, 32, 64 paper modules
/// with C = 768), while completing more children after a long head costs little (the bound of
/// the best so far keeps the extra queries short). Measurements: docs/ik.md, "Long chains".
pub const DEFAULT_COMPLETIONS_PER_HEAD_MODULE: usize = 192;

/// The default completions for a head of `head` modules: [`DEFAULT_COMPLETIONS_PER_HEAD_MODULE`]
/// per head module (the beam caps it at the children it has).
pub fn default_completions(head: usize) -> usize {
    DEFAULT_COMPLETIONS_PER_HEAD_MODULE.saturating_mul(head.max(1))
}

/// The default least distance between the residual targets of two beam entries, as a fraction
/// of the chain's mean module reach ([`default_angle_weight`]): `10⁻⁶`, so the beam keeps one
/// of the entries whose residuals coincide up to round-off. Such entries are the same frame
/// reached in another order: module states that commute (the paper truss's 16 pure
/// translations, `q_left = q_right`, commute with each other), so `P·a·b = P·b·a`, and every
/// such copy has the same completions. Without the rule, after a long head the beam was mostly
/// copies: on 64 paper modules its last level held a median of 6 distinct residuals among its
/// 48 entries (16 modules: 47), and the error grew with `B`; any spread from `10⁻⁹` to `10⁻²`
/// (absolute, on these modules of reach 0.2) gave the same figures (docs/ik.md, "Long chains").
pub const DEFAULT_SPREAD_PER_REACH: f64 = 1e-6;

/// The default limit on the head configurations the exact solver visits.
pub const DEFAULT_MAX_EXACT_QUERIES: f64 = 4_294_967_296.0;

/// Which solver answers a query.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solver {
    /// The true optimum by meet in the middle ([`super::exact`]).
    Exact,
    /// The 1996a rule, one module a step ([`super::greedy`]).
    Greedy,
    /// Beam search over the head, the exact tail at the end ([`super::beam`]).
    Beam,
}

impl Solver {
    /// The solver's name on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Solver::Exact => "exact",
            Solver::Greedy => "greedy",
            Solver::Beam => "beam",
        }
    }
}

/// Settings of [`Plan::build`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// The angle weight `ℓ` (length per radian); `None`: [`default_angle_weight`].
    pub angle_weight: Option<f64>,
    /// Bin spacing of the tail densities.
    pub spacing: Spacing,
    /// Modules in the exact tail; `None`: the largest tail with at most `max_tail_frames` frames.
    pub exact_tail: Option<usize>,
    /// Bound on the exact tail's frames for the default `exact_tail`.
    pub max_tail_frames: u64,
    /// Tails with at most this many configurations are enumerated exactly, longer ones convolved.
    pub enumerate_limit: f64,
    /// Memory limit in bytes for the tree and for any grid-sized step.
    pub memory_limit: u64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            angle_weight: None,
            spacing: Spacing::default(),
            exact_tail: None,
            max_tail_frames: DEFAULT_MAX_TAIL_FRAMES,
            enumerate_limit: crate::workspace::AUTO_ENUMERATE_LIMIT,
            memory_limit: crate::grid::DEFAULT_MEMORY_LIMIT,
        }
    }
}

/// Settings of one query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// The solver.
    pub solver: Solver,
    /// Beam width `W`.
    pub beam: usize,
    /// Children of the beam's last head level completed by an exact tail query, cheapest first;
    /// `None`: [`default_completions`] of the plan's head.
    pub completions: Option<usize>,
    /// Least distance `d` between the residual targets of two beam entries; `None`:
    /// [`DEFAULT_SPREAD_PER_REACH`] of the chain's mean module reach ([`Plan::spread`]).
    pub spread: Option<f64>,
    /// Leave θ free (`d` = position error).
    pub position_only: bool,
    /// The exact solver refuses chains whose head has more configurations than this.
    pub max_exact_queries: f64,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            solver: Solver::Beam,
            beam: DEFAULT_BEAM,
            completions: None,
            spread: None,
            position_only: false,
            max_exact_queries: DEFAULT_MAX_EXACT_QUERIES,
        }
    }
}

/// A solved query.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// One state index per module, base first (the state order of `docs/conventions.md#the-planar-truss-module`).
    pub states: Vec<usize>,
    /// The end frame of `states` (angle in `[−π, π)`).
    pub reached: Pose,
    /// `|p_reached − p_target|`.
    pub position_error: f64,
    /// `|Δθ|` (0 for position-only queries).
    pub angle_error: f64,
    /// `d = sqrt(position_error² + (ℓ·angle_error)²)`.
    pub distance: f64,
    /// True when the target's position lies outside the chain's exact position hull (the
    /// solution is then the nearest reachable frame the solver found).
    pub outside: bool,
}

/// A built plan (see the module docs).
pub struct Plan {
    pub(crate) chain: Chain,
    pub(crate) fingerprint: u64,
    pub(crate) angle_weight: f64,
    pub(crate) spacing: Spacing,
    pub(crate) exact_tail: usize,
    pub(crate) enumerate_limit: f64,
    pub(crate) memory_limit: u64,
    /// `fields[m − 1]` for `m = 1 … B` (`m = B`: the whole chain, for pictures).
    pub(crate) fields: Vec<TailField>,
    pub(crate) tree: FrameTree,
    pub(crate) tree_xy: OnceLock<Result<FrameTree, String>>,
    pub(crate) reach: Reach,
    /// The chain's mean module reach ([`default_angle_weight`]), the length the default spread
    /// is a fraction of.
    pub(crate) module_reach: f64,
    pub(crate) build_seconds: f64,
}

impl std::fmt::Debug for Plan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Plan")
            .field("modules", &self.chain.len())
            .field("fingerprint", &format!("{:016x}", self.fingerprint))
            .field("angle_weight", &self.angle_weight)
            .field("exact_tail", &self.exact_tail)
            .field("tree", &self.tree)
            .finish()
    }
}

/// A stable 64-bit fingerprint of a chain: FNV-1a over the module count and every state's
/// transform bits. Written by hand because `std`'s hasher is not guaranteed stable across Rust
/// releases and a plan file must outlive the compiler it was made with.
pub fn fingerprint(chain: &Chain) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |v: u64| {
        for b in v.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    eat(chain.len() as u64);
    for m in &chain.modules {
        eat(m.len() as u64);
        for s in &m.states {
            eat(s.x.to_bits());
            eat(s.y.to_bits());
            eat(s.theta.to_bits());
        }
    }
    h
}

/// The largest `M ≤ B` whose last `M` modules have at most `max_frames` configurations (at least 1).
pub fn default_exact_tail(chain: &Chain, max_frames: u64) -> usize {
    let b = chain.len();
    let mut m = 1;
    while m < b && chain.slice(b - m - 1..b).configurations().as_f64() <= max_frames as f64 {
        m += 1;
    }
    m.min(b)
}

impl Plan {
    /// Builds the plan of `chain`: tail densities, the exact tail's k-d tree, the suffix hulls.
    ///
    /// # Errors
    /// An empty chain, a bad angle weight or tail length, memory limits (tree, densities).
    pub fn build(chain: &Chain, options: &PlanOptions) -> Result<Plan> {
        let start = Instant::now();
        if chain.is_empty() {
            return Err(Error::invalid("IK plan", "chain", "must hold at least one module"));
        }
        options.spacing.validate("IK plan")?;
        let b = chain.len();
        let angle_weight = options.angle_weight.unwrap_or_else(|| default_angle_weight(chain));
        if !(angle_weight.is_finite() && angle_weight >= 0.0) {
            return Err(Error::invalid(
                "IK plan",
                "angle-weight",
                format!("must be finite and ≥ 0, got {angle_weight}"),
            ));
        }
        let exact_tail = match options.exact_tail {
            None => default_exact_tail(chain, options.max_tail_frames),
            Some(m) if m == 0 || m > b => {
                return Err(Error::invalid(
                    "IK plan",
                    "exact-tail",
                    format!("must be 1 … {b} (the module count), got {m}"),
                ));
            }
            Some(m) => m,
        };
        let tree = FrameTree::build(&chain.slice(b - exact_tail..b), angle_weight, options.memory_limit)?;
        let topts = TailOptions {
            spacing: options.spacing,
            enumerate_limit: options.enumerate_limit,
            memory_limit: options.memory_limit,
        };
        let mut fields = Vec::with_capacity(b);
        for_each_tail(chain, &topts, |m, h, method| {
            fields.push(TailField::new(h, m, method, angle_weight));
            Ok(())
        })?;
        Ok(Plan {
            chain: chain.clone(),
            fingerprint: fingerprint(chain),
            angle_weight,
            spacing: options.spacing,
            exact_tail,
            enumerate_limit: options.enumerate_limit,
            memory_limit: options.memory_limit,
            fields,
            tree,
            tree_xy: OnceLock::new(),
            module_reach: default_angle_weight(chain),
            reach: Reach::new(chain),
            build_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The angle weight `ℓ`.
    pub fn angle_weight(&self) -> f64 {
        self.angle_weight
    }

    /// Modules in the exact tail (`--exact-tail M`).
    pub fn exact_tail(&self) -> usize {
        self.exact_tail
    }

    /// Modules in the head (`B − M`), the levels the beam searches.
    pub fn head(&self) -> usize {
        self.chain.len() - self.exact_tail
    }

    /// The completions a beam query with `opts` uses on this plan (`opts.completions`, else
    /// [`default_completions`] of the head).
    pub fn completions(&self, opts: &SolveOptions) -> usize {
        opts.completions.unwrap_or_else(|| default_completions(self.head()))
    }

    /// The spread a beam query with `opts` uses on this plan (`opts.spread`, else
    /// [`DEFAULT_SPREAD_PER_REACH`] of the chain's mean module reach).
    pub fn spread(&self, opts: &SolveOptions) -> f64 {
        opts.spread.unwrap_or(DEFAULT_SPREAD_PER_REACH * self.module_reach)
    }

    /// The chain's fingerprint ([`fingerprint`]).
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// Seconds [`Plan::build`] (or [`Plan::load`]) took.
    pub fn build_seconds(&self) -> f64 {
        self.build_seconds
    }

    /// The tail field of the last `m` modules, `1 ≤ m ≤ B`.
    pub fn field(&self, m: usize) -> &TailField {
        &self.fields[m - 1]
    }

    /// The exact tail's tree for the metric in force (positions only: built on first use).
    pub(crate) fn tail_tree(&self, position_only: bool) -> Result<&FrameTree> {
        if !position_only || self.angle_weight == 0.0 {
            return Ok(&self.tree);
        }
        let b = self.chain.len();
        self.tree_xy
            .get_or_init(|| {
                FrameTree::build(&self.chain.slice(b - self.exact_tail..b), 0.0, self.memory_limit)
                    .map_err(|e| e.to_string())
            })
            .as_ref()
            .map_err(|e| Error::invalid("IK plan", "position-only tree", e.clone()))
    }

    /// The frame of each state of module `k`.
    pub(crate) fn module_frames(&self, k: usize) -> Vec<Frame> {
        self.chain.modules[k].states.iter().map(Frame::from_pose).collect()
    }

    /// The errors of `states` for `target`.
    pub fn evaluate(&self, states: &[usize], target: &Pose, position_only: bool) -> (Pose, Errors) {
        let g = end_frame(&self.chain, states);
        (g, errors(&g, target, self.angle_weight, position_only || self.angle_weight == 0.0))
    }

    fn solution(&self, states: Vec<usize>, target: &Pose, position_only: bool) -> Solution {
        let (reached, e) = self.evaluate(&states, target, position_only);
        let outside = self.reach.distance(0, target.x, target.y) > 1e-12;
        Solution { states, reached, position_error: e.position, angle_error: e.angle, distance: e.distance, outside }
    }

    /// Solves one target.
    ///
    /// # Errors
    /// A non-finite target; [`Error::ExactTooLarge`] for an exact query over too many head
    /// configurations; a beam width or completion count of 0.
    pub fn solve(&self, target: &Pose, opts: &SolveOptions) -> Result<Solution> {
        for (name, v) in [("x", target.x), ("y", target.y), ("theta", target.theta)] {
            if !(v.is_finite() || name == "theta" && opts.position_only) {
                return Err(Error::invalid("IK target", name, format!("must be finite, got {v}")));
            }
        }
        let t = if opts.position_only && !target.theta.is_finite() { Pose { theta: 0.0, ..*target } } else { *target };
        let po = opts.position_only || self.angle_weight == 0.0;
        let states = match opts.solver {
            Solver::Exact => super::exact::solve(self, &t, po, opts.max_exact_queries)?,
            Solver::Greedy => super::greedy::solve(self, &t, po),
            Solver::Beam => {
                if opts.beam == 0 {
                    return Err(Error::invalid("IK", "beam", "must be at least 1, got 0"));
                }
                let completions = self.completions(opts);
                if completions == 0 {
                    return Err(Error::invalid("IK", "completions", "must be at least 1, got 0"));
                }
                let spread = self.spread(opts);
                if !(spread.is_finite() && spread >= 0.0) {
                    return Err(Error::invalid("IK", "spread", format!("must be finite and ≥ 0, got {spread}")));
                }
                super::beam::solve(self, &t, po, &super::beam::Settings { width: opts.beam, completions, spread })?
            }
        };
        Ok(self.solution(states, &t, opts.position_only))
    }

    /// Solves many targets in parallel (one result per target, in order).
    pub fn solve_batch(&self, targets: &[Pose], opts: &SolveOptions) -> Vec<Result<Solution>> {
        use rayon::prelude::*;
        targets.par_iter().map(|t| self.solve(t, opts)).collect()
    }

    /// Solves consecutive targets of a motion: among solutions within `tolerance` of the best
    /// found, the one that changes the fewest module states from the previous solution
    /// (candidates: the best, the previous configuration itself, and the previous head with
    /// the exact tail re-solved). Returns each solution with its number of changed modules.
    ///
    /// # Errors
    /// As [`Plan::solve`].
    pub fn solve_path(&self, targets: &[Pose], opts: &SolveOptions, tolerance: f64) -> Result<Vec<(Solution, usize)>> {
        let mut out: Vec<(Solution, usize)> = Vec::with_capacity(targets.len());
        let po = opts.position_only || self.angle_weight == 0.0;
        let b = self.chain.len();
        let h = b - self.exact_tail;
        for t in targets {
            let best = self.solve(t, opts)?;
            let Some((prev, _)) = out.last() else {
                out.push((best, 0));
                continue;
            };
            let mut candidates = vec![best.states.clone(), prev.states.clone()];
            // The previous head, tail re-solved exactly.
            let head = end_frame(&self.chain.slice(0..h), &prev.states[..h]);
            let tree = self.tail_tree(po)?;
            let r = head.inverse().compose(t);
            let hit = tree.nearest(&r);
            let mut s = prev.states[..h].to_vec();
            s.extend(tree.states(hit.index));
            candidates.push(s);
            let limit = best.distance + tolerance;
            let changes = |s: &[usize]| s.iter().zip(&prev.states).filter(|(a, b)| a != b).count();
            let chosen = candidates
                .into_iter()
                .map(|s| self.solution(s, t, opts.position_only))
                .filter(|c| c.distance <= limit)
                .min_by(|a, b| changes(&a.states).cmp(&changes(&b.states)).then(a.distance.total_cmp(&b.distance)))
                .unwrap_or(best);
            let n = changes(&chosen.states);
            out.push((chosen, n));
        }
        Ok(out)
    }
}
