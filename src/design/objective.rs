//! What a design aims for: a target density to match, or a region to cover densely.
//!
//! * [`Objective::Match`] — minimise the relative L1 distance `Σ|ρ − τ| / Σ|τ|` between the
//!   design's density `ρ` and the target `τ`, bin by bin in 3-D on the target's grid. By default
//!   both are first scaled to unit mass (the *shape* is matched: a design's total count is fixed
//!   by its state counts, not by where its frames go); with `absolute` the densities themselves
//!   are compared. Mass the design puts outside the target's grid counts in full (the target is
//!   zero there). The xy-marginal distance is recorded too.
//! * [`Objective::Region`] — maximise the minimum ([`Aggregate::Min`]) or mean
//!   ([`Aggregate::Mean`]) density over the bins of a region: boxes `X0..X1,Y0..Y1[,T0..T1]`
//!   (every bin whose centre lies in the box; all angles when `T0..T1` is left out) and/or
//!   listed frames (the bin holding each). A higher density means finer control (the paper's
//!   accuracy) there. With `require_reach` a design that leaves a region bin unreached
//!   (density at most `1e-9` of the design's largest bin) is infeasible. Without it, the
//!   minimum is zero for every such design, and a `1e-6`-weighted mean breaks the tie so that the
//!   optimiser still sees which way the region gets covered.

use crate::error::{Error, Result};
use crate::grid::{Spacing, angle_index, bin_index};
use crate::histogram::Histogram;
use crate::se2::{Pose, wrap_angle};
use std::f64::consts::PI;
use std::path::Path;

/// How the region's bin densities are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregate {
    /// The smallest density over the region (the worst-covered bin).
    Min,
    /// The mean density over the region.
    Mean,
}

/// A box of SE(2): x and y intervals and an optional angle interval (radians).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RegionBox {
    /// `x0..x1`.
    pub x: (f64, f64),
    /// `y0..y1`.
    pub y: (f64, f64),
    /// `θ0..θ1`; `None` means every angle.
    pub theta: Option<(f64, f64)>,
}

impl RegionBox {
    /// Parses `X0..X1,Y0..Y1[,T0..T1]`.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming the text: wrong number of intervals, a bound that is not a
    /// finite number, reversed or empty intervals, an angle interval longer than a full turn.
    pub fn parse(text: &str) -> Result<RegionBox> {
        let ctx = format!("--region {text}");
        let parts: Vec<&str> = text.split(',').collect();
        if !(2..=3).contains(&parts.len()) {
            return Err(Error::invalid(&ctx, "region", "must be X0..X1,Y0..Y1 or X0..X1,Y0..Y1,T0..T1"));
        }
        let interval = |s: &str, axis: &str| -> Result<(f64, f64)> {
            let (a, b) =
                s.split_once("..").ok_or_else(|| Error::invalid(&ctx, axis, format!("\"{s}\" must be LO..HI")))?;
            let num = |t: &str| -> Result<f64> {
                match t.trim().parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(Error::invalid(&ctx, axis, format!("bound \"{}\" is not a finite number", t.trim()))),
                }
            };
            let (lo, hi) = (num(a)?, num(b)?);
            if lo >= hi {
                return Err(Error::invalid(&ctx, axis, format!("interval {lo}..{hi} is reversed or empty")));
            }
            Ok((lo, hi))
        };
        let b = RegionBox {
            x: interval(parts[0], "x")?,
            y: interval(parts[1], "y")?,
            theta: parts.get(2).map(|t| interval(t, "theta")).transpose()?,
        };
        if let Some((t0, t1)) = b.theta {
            if t1 - t0 > 2.0 * PI + 1e-12 {
                return Err(Error::invalid(&ctx, "theta", format!("interval {t0}..{t1} is longer than a full turn")));
            }
        }
        Ok(b)
    }
}

/// A region of SE(2): boxes and listed frames.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Region {
    /// Boxes.
    pub boxes: Vec<RegionBox>,
    /// Frames (each stands for the bin holding it).
    pub frames: Vec<Pose>,
}

/// A bin by global indices `(i, j, k)`: centre `(i·Δx, j·Δy, k·Δθ)`.
pub type Bin = (i64, i64, usize);

/// The most bins a region may hold.
pub const MAX_REGION_BINS: usize = 10_000_000;

impl Region {
    /// Reads frames `x,y,theta` from a CSV file ([`crate::spec::read_states_csv`]'s format)
    /// and adds them.
    ///
    /// # Errors
    /// The file's errors (path and line).
    pub fn add_frames_csv(&mut self, path: &Path) -> Result<()> {
        self.frames.extend(crate::spec::read_states_csv(path)?);
        Ok(())
    }

    /// The distinct bins of the region on grids of `spacing`, sorted.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] when the region is empty, a box holds no bin centre, or the
    /// region holds more than [`MAX_REGION_BINS`] bins.
    pub fn bins(&self, spacing: Spacing) -> Result<Vec<Bin>> {
        if self.boxes.is_empty() && self.frames.is_empty() {
            return Err(Error::invalid("region objective", "region", "is empty: give --region boxes or --frames"));
        }
        let mut out: Vec<Bin> = Vec::new();
        let n = spacing.angles;
        for b in &self.boxes {
            let range = |(lo, hi): (f64, f64), d: f64| ((lo / d - 1e-9).ceil() as i64, (hi / d + 1e-9).floor() as i64);
            let (i0, i1) = range(b.x, spacing.dx);
            let (j0, j1) = range(b.y, spacing.dy);
            let ks: Vec<usize> = (0..n)
                .filter(|&k| match b.theta {
                    None => true,
                    Some((t0, t1)) => {
                        let c = wrap_angle(k as f64 * spacing.dtheta());
                        // The centre, or a turn of it, inside [t0, t1] (any finite t0: the
                        // first turn of c at or above t0, then whether it is at most t1).
                        let turns = ((t0 - 1e-12 - c) / (2.0 * PI)).ceil();
                        c + turns * 2.0 * PI <= t1 + 1e-12
                    }
                })
                .collect();
            let count = ((i1 - i0 + 1).max(0) as u128) * ((j1 - j0 + 1).max(0) as u128) * ks.len() as u128;
            if count == 0 {
                return Err(Error::invalid(
                    "region objective",
                    "region",
                    format!(
                        "box x {:?}, y {:?}, θ {:?} holds no bin centre of the grid (dx = {}, dy = {}, {} angles)",
                        b.x, b.y, b.theta, spacing.dx, spacing.dy, n
                    ),
                ));
            }
            if count + out.len() as u128 > MAX_REGION_BINS as u128 {
                return Err(Error::invalid(
                    "region objective",
                    "region",
                    format!("holds more than {MAX_REGION_BINS} bins"),
                ));
            }
            for i in i0..=i1 {
                for j in j0..=j1 {
                    out.extend(ks.iter().map(|&k| (i, j, k)));
                }
            }
        }
        for f in &self.frames {
            out.push((bin_index(f.x, spacing.dx), bin_index(f.y, spacing.dy), angle_index(f.theta, n)));
        }
        out.sort_unstable();
        out.dedup();
        Ok(out)
    }
}

/// What to optimise.
#[derive(Debug, Clone)]
pub enum Objective {
    /// Match a target density (minimise the relative L1 distance).
    Match {
        /// The target.
        target: Histogram,
        /// Compare densities themselves instead of unit-mass shapes.
        absolute: bool,
        /// Where the target came from (for reports).
        source: String,
    },
    /// Maximise the density over a region.
    Region {
        /// The region.
        region: Region,
        /// Min or mean.
        aggregate: Aggregate,
        /// Designs that leave part of the region unreached are infeasible.
        require_reach: bool,
    },
}

/// One evaluation of an objective on a density.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Score {
    /// The objective's figure: the relative L1 distance (match) or the aggregate density
    /// (region).
    pub value: f64,
    /// Match: the relative L1 distance of the xy-marginals (same scaling as `value`).
    pub xy_l1: Option<f64>,
    /// Region: the region's bins left unreached.
    pub unreached: Option<usize>,
    /// The figure the optimiser minimises (`value`, or minus the aggregate with its tie-break).
    pub cost: f64,
}

impl Objective {
    /// A match objective with the target read from a result directory (`density.npy` +
    /// `density.json`, [`crate::output::read_histogram`]).
    ///
    /// # Errors
    /// The reader's errors (corrupt files, NaN values, bad grids); a target with no positive
    /// mass.
    pub fn match_dir(dir: &Path, absolute: bool) -> Result<Objective> {
        let (target, _) = crate::output::read_histogram(dir)?;
        Objective::match_histogram(target, absolute, dir.display().to_string())
    }

    /// A match objective with a target in memory.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] when the target has no positive mass or a non-finite value.
    pub fn match_histogram(target: Histogram, absolute: bool, source: impl Into<String>) -> Result<Objective> {
        let source = source.into();
        if let Some(v) = target.values.iter().find(|v| !v.is_finite()) {
            return Err(Error::invalid(&source, "density", format!("holds a non-finite value {v}")));
        }
        let m = target.value_mass();
        if m.is_nan() || m <= 0.0 || !target.log_factor.is_finite() {
            return Err(Error::invalid(&source, "density", format!("must have a positive total mass, got {m}")));
        }
        Ok(Objective::Match { target, absolute, source })
    }

    /// True when a higher figure is better (region objectives).
    pub fn maximises(&self) -> bool {
        matches!(self, Objective::Region { .. })
    }

    /// Short name: `match` or `region`.
    pub fn name(&self) -> &'static str {
        match self {
            Objective::Match { .. } => "match",
            Objective::Region { .. } => "region",
        }
    }

    /// Checks the objective against the spec's grid spacing and prepares it.
    ///
    /// # Errors
    /// A target on a different grid spacing or angle count (naming both); an empty region.
    pub(crate) fn prepare(&self, spacing: Spacing, spec_source: &str) -> Result<Prepared> {
        match self {
            Objective::Match { target, source, .. } => {
                let t = target.grid.spacing;
                let ctx = format!("target {source}");
                if t.angles != spacing.angles {
                    return Err(Error::invalid(
                        ctx,
                        "angles",
                        format!(
                            "the target has {} angle bins, the spec {spec_source} has {}; compute the target on the spec's grid",
                            t.angles, spacing.angles
                        ),
                    ));
                }
                for (name, a, b) in [("dx", t.dx, spacing.dx), ("dy", t.dy, spacing.dy)] {
                    if (a - b).abs() > 1e-12 * b.abs() {
                        return Err(Error::invalid(
                            &ctx,
                            name,
                            format!(
                                "the target has {name} = {a}, the spec {spec_source} has {b}; set the spec's [grid] to match"
                            ),
                        ));
                    }
                }
                Ok(Prepared::Match)
            }
            Objective::Region { region, .. } => Ok(Prepared::Region(region.bins(spacing)?)),
        }
    }

    /// Scores the density `h` (on the spec's spacing) with the prepared objective.
    pub(crate) fn score(&self, prepared: &Prepared, h: &Histogram) -> Score {
        match (self, prepared) {
            (Objective::Match { target, absolute, .. }, _) => {
                let mut d = h.clone();
                // Both on the target's spacing bit for bit (equal to 1e-12 after `prepare`).
                d.grid.spacing = target.grid.spacing;
                if !absolute {
                    d.log_factor += target.log_mass() - d.log_mass();
                }
                let value = d.relative_l1(target);
                let xy = d.relative_l1_xy(target);
                Score { value, xy_l1: Some(xy), unreached: None, cost: value }
            }
            (Objective::Region { aggregate, .. }, Prepared::Region(bins)) => {
                let g = h.grid;
                let vmax = h.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let f = h.log_factor.exp();
                let mut min = f64::INFINITY;
                let mut sum = 0.0;
                let mut unreached = 0;
                for &(i, j, k) in bins {
                    let (a, b) = (i - g.i0, j - g.j0);
                    let v = if a >= 0 && b >= 0 && (a as usize) < g.nx && (b as usize) < g.ny {
                        h.values[[a as usize, b as usize, k]]
                    } else {
                        0.0
                    };
                    if v.is_nan() || v <= 1e-9 * vmax {
                        unreached += 1;
                    }
                    let d = v.max(0.0) * f;
                    min = min.min(d);
                    sum += d;
                }
                let mean = sum / bins.len() as f64;
                let value = match aggregate {
                    Aggregate::Min => min,
                    Aggregate::Mean => mean,
                };
                let cost = match aggregate {
                    Aggregate::Min => -(min + 1e-6 * mean),
                    Aggregate::Mean => -mean,
                };
                Score { value, xy_l1: None, unreached: Some(unreached), cost }
            }
            (Objective::Region { .. }, Prepared::Match) => unreachable!("prepared for this objective"),
        }
    }

    /// Whether a score makes its design infeasible (an unreached region with `require_reach`).
    pub(crate) fn infeasible_reason(&self, s: &Score) -> Option<String> {
        match self {
            Objective::Region { require_reach: true, .. } if s.unreached.unwrap_or(0) > 0 => {
                Some(format!("{} region bins unreached (--require-reach)", s.unreached.unwrap_or(0)))
            }
            _ => None,
        }
    }

    /// The objective as JSON for `design.json`.
    pub fn describe(&self) -> serde_json::Value {
        match self {
            Objective::Match { absolute, source, target } => serde_json::json!({
                "kind": "match", "target": source, "absolute": absolute,
                "figure": if *absolute { "relative L1 of the densities (3-D)" } else { "relative L1 of the unit-mass densities (3-D)" },
                "target_grid": crate::output::GridJson::from(target.grid),
                "direction": "minimise",
            }),
            Objective::Region { region, aggregate, require_reach } => serde_json::json!({
                "kind": "region", "region": region, "aggregate": aggregate, "require_reach": require_reach,
                "figure": format!("{} density over the region (frames per length²·radian)", match aggregate { Aggregate::Min => "minimum", Aggregate::Mean => "mean" }),
                "direction": "maximise",
            }),
        }
    }
}

/// An objective made ready for one grid spacing.
#[derive(Debug, Clone)]
pub(crate) enum Prepared {
    Match,
    Region(Vec<Bin>),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    #[test]
    fn boxes_parse_and_bin() {
        let b = RegionBox::parse("0.8..1.2, 0.4..0.8").unwrap();
        assert_eq!(b.theta, None);
        let s = Spacing { dx: 0.1, dy: 0.1, angles: 4 };
        let r = Region { boxes: vec![b], frames: vec![] };
        let bins = r.bins(s).unwrap();
        assert_eq!(bins.len(), 5 * 5 * 4);
        assert_eq!(bins[0], (8, 4, 0));
        let t = RegionBox::parse("0..0.1,0..0.1,-0.1..1.6").unwrap();
        let r = Region { boxes: vec![t], frames: vec![Pose::new(0.0, 0.0, 0.0), Pose::new(0.52, 0.0, 3.1)] };
        // Angle centres 0, π/2 in [-0.1, 1.6]; 2×2 positions; plus the frame at (5, 0, 2).
        let bins = r.bins(s).unwrap();
        assert_eq!(bins.len(), 2 * 2 * 2 + 1);
        assert!(bins.contains(&(5, 0, 2)));
        for (text, needle) in [
            ("0..1", "must be X0..X1"),
            ("1..0,0..1", "reversed"),
            ("0..1,0..z", "not a finite number"),
            ("0..1,0..1,-4..4", "full turn"),
            ("0..1,0..1,0..6.3", "full turn"),
            ("-inf..1,0..1", "not a finite number"),
            ("0..1,0..NaN", "not a finite number"),
        ] {
            let e = RegionBox::parse(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
        // Up to a full turn (with 1e-12 of slack) is allowed.
        for t in ["0..6".to_string(), format!("{}..{}", -PI, PI), format!("0..{}", 2.0 * PI + 1e-12)] {
            assert!(RegionBox::parse(&format!("0..1,0..1,{t}")).is_ok(), "{t}");
        }
        let tiny = Region { boxes: vec![RegionBox::parse("0.01..0.02,0..1").unwrap()], frames: vec![] };
        assert!(tiny.bins(s).unwrap_err().to_string().contains("no bin centre"));
        assert!(Region::default().bins(s).unwrap_err().to_string().contains("empty"));
    }

    #[test]
    fn box_bins_are_the_bin_centres_inside_the_box() {
        // The slow twin: every bin of a window around the boxes, kept when its centre
        // (i·Δx, j·Δy, k·Δθ) lies in the closed box, the angle up to any whole number of turns.
        let s = Spacing { dx: 0.1, dy: 0.05, angles: 8 };
        let q = PI / 4.0;
        let boxes = [
            "0..0.1,0..0.05".to_string(),                // ends on centres: 2 × 2 positions, every angle
            "0.25..0.35,-0.2..-0.1".to_string(),         // one column, three rows
            "-0.31..0.29,0.01..0.04".to_string(),        // six columns, no row
            format!("0..0.1,0..0.1,{}..{}", q, 3.0 * q), // ends on the centres k = 1 and 3
            format!("0..0.1,0..0.1,{}..{}", 3.0 * q, 5.0 * q), // across ±π: k = 3, 4, 5
            format!("0..0.1,0..0.1,{}..{}", -5.0 * q, -3.0 * q), // the same turned once
            "0..0.1,0..0.1,10..11".to_string(),          // ≡ −2.57..−1.57: k = 5, 6 (−3π/4, −π/2)
            "0..0.1,0..0.1,-13..-12.6".to_string(),      // ≡ −0.43..−0.03: no centre
            format!("0..0.1,0..0.1,{}..{}", -PI, PI),    // a full turn
        ];
        let twin = |b: &RegionBox| -> Vec<Bin> {
            let inside = |v: f64, (lo, hi): (f64, f64)| v >= lo - 1e-12 && v <= hi + 1e-12;
            let mut out = Vec::new();
            for i in -20..=20i64 {
                for j in -20..=20i64 {
                    for k in 0..s.angles {
                        let c = k as f64 * s.dtheta();
                        let angle_in = b.theta.is_none_or(|t| (-4..=4).any(|n| inside(c + n as f64 * 2.0 * PI, t)));
                        if inside(i as f64 * s.dx, b.x) && inside(j as f64 * s.dy, b.y) && angle_in {
                            out.push((i, j, k));
                        }
                    }
                }
            }
            out
        };
        let mut sizes = Vec::new();
        for text in &boxes {
            let b = RegionBox::parse(text).unwrap();
            let want = twin(&b);
            let got = Region { boxes: vec![b], frames: vec![] }.bins(s);
            if want.is_empty() {
                assert!(got.unwrap_err().to_string().contains("no bin centre"), "{text}");
            } else {
                assert_eq!(got.unwrap(), want, "{text}");
            }
            sizes.push(want.len());
        }
        // 2 × 3 positions for the angle boxes.
        assert_eq!(sizes, [32, 24, 0, 18, 18, 18, 12, 0, 48]);
    }

    #[test]
    fn frames_are_read_from_csv_and_bad_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.csv");
        std::fs::write(&path, "x,y,theta\n0.5,0.25,0.1\n-0.1,0.3,-3.0\n").unwrap();
        let mut r = Region { boxes: vec![], frames: vec![Pose::new(0.0, 0.0, 0.0)] };
        r.add_frames_csv(&path).unwrap();
        assert_eq!(r.frames, [Pose::new(0.0, 0.0, 0.0), Pose::new(0.5, 0.25, 0.1), Pose::new(-0.1, 0.3, -3.0)]);
        std::fs::write(&path, "x,y,theta\n0.5,zero,0.1\n").unwrap();
        let e = r.add_frames_csv(&path).unwrap_err().to_string();
        assert!(e.contains("frames.csv"), "{e}");
    }

    #[test]
    fn region_scores_min_mean_and_reach() {
        let s = Spacing { dx: 0.1, dy: 0.1, angles: 2 };
        let g = Grid { spacing: s, i0: 0, nx: 2, j0: 0, ny: 1 };
        let mut h = Histogram::zeros(g);
        h.values[[0, 0, 0]] = 4.0;
        h.values[[0, 0, 1]] = 2.0;
        h.values[[1, 0, 0]] = 6.0;
        let region = Region { boxes: vec![RegionBox { x: (0.0, 0.1), y: (-0.01, 0.01), theta: None }], frames: vec![] };
        let o = Objective::Region { region: region.clone(), aggregate: Aggregate::Min, require_reach: true };
        let p = o.prepare(s, "t").unwrap();
        let sc = o.score(&p, &h);
        assert_eq!((sc.value, sc.unreached), (0.0, Some(1)));
        assert!(o.infeasible_reason(&sc).is_some());
        let o = Objective::Region { region, aggregate: Aggregate::Mean, require_reach: false };
        let sc = o.score(&p, &h);
        assert_eq!(sc.value, 3.0);
        assert_eq!(sc.cost, -3.0);
        assert!(o.infeasible_reason(&sc).is_none());
    }

    #[test]
    fn region_scores_worked_by_hand() {
        // Densities 2·values on a 2 × 1 grid of 2 angles; the box reaches one column past it.
        let s = Spacing { dx: 0.1, dy: 0.1, angles: 2 };
        let g = Grid { spacing: s, i0: 0, nx: 2, j0: 0, ny: 1 };
        let mut h = Histogram::zeros(g);
        for (bin, v) in [([0, 0, 0], 4.0), ([0, 0, 1], 2.0), ([1, 0, 0], 6.0), ([1, 0, 1], 6e-9)] {
            h.values[bin] = v;
        }
        h.log_factor = 2f64.ln();
        let wide = Region { boxes: vec![RegionBox::parse("0..0.2,-0.01..0.01").unwrap()], frames: vec![] };
        let objective = |region: &Region, aggregate, require_reach| Objective::Region {
            region: region.clone(),
            aggregate,
            require_reach,
        };
        let min = objective(&wide, Aggregate::Min, true);
        let p = min.prepare(s, "t").unwrap();
        let sc = min.score(&p, &h);
        // 8, 4, 12, 1.2e-8 and two bins off the grid; 6e-9 is not above 1e-9 of the largest
        // value, so three bins are unreached.
        let mean = (8.0 + 4.0 + 12.0 + 1.2e-8) / 6.0;
        assert_eq!((sc.value, sc.unreached), (0.0, Some(3)));
        assert!((sc.cost + 1e-6 * mean).abs() < 1e-15, "{}", sc.cost);
        assert!(min.infeasible_reason(&sc).unwrap().contains("3 region bins unreached"));
        let sc = objective(&wide, Aggregate::Mean, false).score(&p, &h);
        assert!((sc.value - mean).abs() < 1e-12 && sc.cost == -sc.value, "{sc:?}");
        // The first column only: every bin reached, min 4, mean 6.
        let near = Region { boxes: vec![RegionBox::parse("0..0.05,-0.01..0.01").unwrap()], frames: vec![] };
        let min = objective(&near, Aggregate::Min, true);
        let sc = min.score(&min.prepare(s, "t").unwrap(), &h);
        assert_eq!((sc.value, sc.unreached), (4.0, Some(0)));
        assert!((sc.cost + (4.0 + 6e-6)).abs() < 1e-12, "{}", sc.cost);
        assert_eq!(min.infeasible_reason(&sc), None);
        assert!(min.maximises() && min.name() == "region");
        let m = Objective::match_histogram(h.clone(), false, "t").unwrap();
        assert!(!m.maximises() && m.name() == "match");
    }

    #[test]
    fn region_bins_are_capped() {
        // dx = dy = 1, one angle: a box of i × j bins holds i·j. Exactly the cap is allowed, one
        // more bin is refused, alone or on top of another box.
        let s = Spacing { dx: 1.0, dy: 1.0, angles: 1 };
        let rows = (MAX_REGION_BINS / 1000) as f64;
        let cap = RegionBox::parse(&format!("0..999,0..{}", rows - 1.0)).unwrap();
        let r = Region { boxes: vec![cap], frames: vec![] };
        assert_eq!(r.bins(s).unwrap().len(), MAX_REGION_BINS);
        let over = RegionBox::parse(&format!("0..999,0..{rows}")).unwrap();
        let e = Region { boxes: vec![over], frames: vec![] }.bins(s).unwrap_err().to_string();
        assert!(e.contains(&format!("more than {MAX_REGION_BINS} bins")), "{e}");
        let one = RegionBox::parse("-5..-4.5,-5..-4.5").unwrap();
        let e = Region { boxes: vec![one, cap], frames: vec![] }.bins(s).unwrap_err().to_string();
        assert!(e.contains("more than"), "{e}");
    }

    #[test]
    fn match_is_zero_on_itself_and_scale_free() {
        let s = Spacing { dx: 0.1, dy: 0.1, angles: 2 };
        let g = Grid { spacing: s, i0: 0, nx: 2, j0: 0, ny: 1 };
        let mut h = Histogram::zeros(g);
        h.values[[0, 0, 0]] = 1.0;
        h.values[[1, 0, 1]] = 3.0;
        let o = Objective::match_histogram(h.clone(), false, "t").unwrap();
        let p = o.prepare(s, "t").unwrap();
        let mut twice = h.clone();
        twice.values *= 2.0;
        assert!(o.score(&p, &twice).value < 1e-15);
        let abs = Objective::match_histogram(h.clone(), true, "t").unwrap();
        assert!((abs.score(&p, &twice).value - 1.0).abs() < 1e-15);
        let e = o.prepare(Spacing { angles: 3, ..s }, "spec.toml").unwrap_err().to_string();
        assert!(e.contains("angle") && e.contains("spec.toml"), "{e}");
        let e = o.prepare(Spacing { dx: 0.2, ..s }, "spec.toml").unwrap_err().to_string();
        assert!(e.contains("dx"), "{e}");
        // Spacings agree to 1e-12 relative: rounding passes, anything more is refused.
        assert!(o.prepare(Spacing { dy: 0.1 * (1.0 + 1e-14), ..s }, "spec.toml").is_ok());
        let e = o.prepare(Spacing { dy: 0.1 * (1.0 + 5e-12), ..s }, "spec.toml").unwrap_err().to_string();
        assert!(e.contains("dy"), "{e}");
        let mut bad = h.clone();
        bad.values[[0, 0, 0]] = f64::NAN;
        assert!(Objective::match_histogram(bad, false, "t").unwrap_err().to_string().contains("NaN"));
        assert!(Objective::match_histogram(Histogram::zeros(g), false, "t").is_err());
    }
}
