//! `wsdensity workspace --method hermite --paper`: the paper's Section 4 example, stage by
//! stage (Figs. 6–10), with the error of each stage measured.

use super::report::Reporter;
use super::result::{doc_link, load_spec};
use super::{MethodArg, WorkspaceArgs};
use anyhow::Context;
use clap::ValueEnum;
use std::fmt::Write as _;
use std::time::Instant;
use wsdensity::enumerate::{EnumerateOptions, enumerate};
use wsdensity::hermite::{RECOMMENDED_ORDER, Scale, Series, Sizes, Truncation, fit_chain};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::Chain;
use wsdensity::output::{AtomicFiles, prepare_dir};
use wsdensity::spec::Spec;
use wsdensity::workspace::{Limits, Method, Workspace, workspace};

/// The paper's series settings: N = 10 terms per axis at L = 0.25.
const PAPER_ORDER: usize = 10;
/// The paper's scale L.
const PAPER_SCALE: f64 = 0.25;

/// One row of the stage table.
struct Stage {
    figure: &'static str,
    what: String,
    seconds: f64,
    against: &'static str,
    l1_xy: f64,
    l1_3d: f64,
    mass_error: f64,
}

/// One row of the contrast table: our settings against the same reference.
struct Contrast {
    describe: String,
    seconds: f64,
    l1_xy: f64,
    l1_3d: f64,
    mass_error: f64,
}

/// The reproduction's inputs and where it writes.
struct Paper<'a> {
    args: &'a WorkspaceArgs,
    spec: &'a Spec,
    /// Modules per segment (the chain is two segments).
    seg: usize,
    /// The segment.
    half: Chain,
    limits: Limits<'static>,
    files: AtomicFiles,
}

/// The exact segment histogram (Fig. 6).
struct SegmentHistogram {
    hist: Histogram,
    seconds: f64,
}

/// `wsdensity workspace --method hermite --paper`: each figure a step, then the report.
pub fn reproduce(rep: &Reporter, a: &WorkspaceArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        matches!(a.method, MethodArg::Auto | MethodArg::Hermite),
        "--paper reproduces the paper's Hermite–Fourier pipeline; it cannot be used with --method {}",
        a.method.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default()
    );
    let spec = load_spec(&a.spec)?;
    let mut paper = Paper::new(a, &spec)?;
    let segment = paper.enumerate_segment(rep)?;
    let (fit, fit_stage) = paper.fit_segment(rep, &segment)?;
    let squared = paper.square(&fit);
    let reference = paper.reference(rep)?;
    let mut stages = vec![fit_stage];
    stages.extend(paper.square_stages(squared, &reference.histogram)?);
    let contrast = paper.contrast(&reference.histogram)?;
    let md = paper.report(&segment, &reference, &stages, &contrast);
    paper.files.write(&a.out.join("report.md"), md.as_bytes())?;
    paper.files.commit()?;
    rep.say(md);
    rep.say(format!("wrote {}/{{fig6..fig10 *.png, report.md}}", a.out.display()));
    Ok(())
}

/// The square of the fitted segment, before and after truncation, with the convolution time.
struct Squared {
    full: Series,
    cut: Series,
    seconds: f64,
}

impl<'a> Paper<'a> {
    /// Checks the chain is two segments and that the output directory is usable.
    fn new(args: &'a WorkspaceArgs, spec: &'a Spec) -> anyhow::Result<Paper<'a>> {
        let chain = &spec.chain;
        let seg = args.segment.unwrap_or(4);
        anyhow::ensure!(
            seg > 0 && chain.len() % seg == 0 && chain.len() / seg == 2,
            "--paper squares one segment: the chain of {} modules must be two segments of --segment {} modules",
            chain.len(),
            seg
        );
        prepare_dir(&args.out).with_context(|| format!("cannot use output directory {}", args.out.display()))?;
        Ok(Paper {
            args,
            spec,
            seg,
            half: chain.slice(0..seg),
            limits: (&args.memory).into(),
            files: AtomicFiles::new(),
        })
    }

    /// Reserves `name` in the output directory and draws the xy-marginal of `h` there.
    fn picture(&mut self, name: &str, h: &Histogram, title: String) -> anyhow::Result<()> {
        let png = wsdensity::render::xy_heatmap(&h.xy_marginal(), &h.grid, h.log_factor, &title);
        self.files.write_picture(&self.args.out.join(name), png)?;
        Ok(())
    }

    /// Fig. 6: the segment's exact histogram.
    fn enumerate_segment(&mut self, rep: &Reporter) -> anyhow::Result<SegmentHistogram> {
        let seg = self.seg;
        rep.say(format!("Fig. 6: enumerating the {seg}-module segment ({} frames)", self.half.configurations()));
        let t = Instant::now();
        let opts = EnumerateOptions::from(&self.limits);
        let hist = enumerate(&self.half, self.spec.spacing, &opts)?;
        let seconds = t.elapsed().as_secs_f64();
        self.picture("fig6-histogram-4.png", &hist, format!("Fig. 6 analogue: exact histogram, {seg} modules"))?;
        Ok(SegmentHistogram { hist, seconds })
    }

    /// Fig. 7: the paper's fit to every frame of the segment, compared with its histogram.
    fn fit_segment(&mut self, rep: &Reporter, segment: &SegmentHistogram) -> anyhow::Result<(Series, Stage)> {
        let (n, l, seg) = (PAPER_ORDER, PAPER_SCALE, self.seg);
        rep.say(format!("Fig. 7: fitting N = {n}, L = {l} to every frame"));
        let t = Instant::now();
        let limits = self.limits;
        let fit = rep.with_progress("fitting", |p| {
            fit_chain(&self.half, Sizes::cube(n), Scale::Fixed(l), &(&Limits { progress: Some(p), ..limits }).into())
        })?;
        let seconds = t.elapsed().as_secs_f64();
        let fit_h = fit.bin_averages(&segment.hist.grid);
        self.picture("fig7-series-4.png", &fit_h, format!("Fig. 7 analogue: series N = {n}, L = {l}, {seg} modules"))?;
        let stage = Stage {
            figure: "7",
            what: format!("fit N = {n}, L = {l} ({seg} modules)"),
            seconds,
            against: "exact histogram (Fig. 6)",
            l1_xy: fit_h.relative_l1_xy(&segment.hist),
            l1_3d: fit_h.relative_l1(&segment.hist),
            mass_error: fit.mass() / segment.hist.mass() - 1.0,
        };
        Ok((fit, stage))
    }

    /// Figs. 8–9: the exact closed-form square, and its truncation to the paper's N.
    fn square(&self, fit: &Series) -> Squared {
        let t = Instant::now();
        let full = wsdensity::hermite::convolve(fit, fit);
        let seconds = t.elapsed().as_secs_f64();
        let cut = full.truncate(Sizes::cube(PAPER_ORDER));
        Squared { full, cut, seconds }
    }

    /// Fig. 10: the Monte Carlo reference of the whole chain.
    fn reference(&mut self, rep: &Reporter) -> anyhow::Result<Workspace> {
        let a = self.args;
        rep.say(format!("Fig. 10: reference, {} Monte Carlo samples of {} modules", a.samples, self.spec.chain.len()));
        let limits = self.limits;
        let reference = rep.with_progress("reference", |p| {
            workspace(
                &self.spec.chain,
                self.spec.spacing,
                Method::Sample { samples: a.samples, seed: a.seed },
                &Limits { progress: Some(p), ..limits },
            )
        })?;
        self.picture(
            "fig10-reference-8.png",
            &reference.histogram,
            format!("Fig. 10 analogue: Monte Carlo, {} samples", a.samples),
        )?;
        Ok(reference)
    }

    /// Figs. 8–9 pictures, and their rows against the reference.
    fn square_stages(&mut self, sq: Squared, ref_h: &Histogram) -> anyhow::Result<Vec<Stage>> {
        let n = PAPER_ORDER;
        let full_grid = self.spec.chain.grid(self.spec.spacing)?;
        let sq_h = sq.full.bin_averages(&full_grid);
        let cut_h = sq.cut.bin_averages(&full_grid);
        let sz = sq.full.sizes();
        self.picture(
            "fig8-convolution.png",
            &sq_h,
            format!("Fig. 8 analogue: series squared, {}×{}×{} terms", sz.nx, sz.ny, sz.nk),
        )?;
        self.picture("fig9-truncated.png", &cut_h, format!("Fig. 9 analogue: squared series cut to {n} terms"))?;
        let ref_mass = self.spec.chain.configurations().as_f64();
        let stages = [
            ("8", format!("square, untruncated ({}×{}×{} terms at L√2)", sz.nx, sz.ny, sz.nk), &sq_h, &sq.full),
            ("9", format!("square truncated to {n} terms"), &cut_h, &sq.cut),
        ]
        .into_iter()
        .map(|(figure, what, h, s)| Stage {
            figure,
            what,
            seconds: sq.seconds,
            against: "Monte Carlo reference (Fig. 10)",
            l1_xy: h.relative_l1_xy(ref_h),
            l1_3d: h.relative_l1(ref_h),
            mass_error: s.mass() / ref_mass - 1.0,
        })
        .collect();
        Ok(stages)
    }

    /// Our best settings, for contrast, against the same reference.
    fn contrast(&self, ref_h: &Histogram) -> anyhow::Result<Vec<Contrast>> {
        let chain = &self.spec.chain;
        let ours = |truncate| Method::Hermite {
            segment: Some(self.seg),
            order: RECOMMENDED_ORDER,
            scale: Scale::Auto,
            truncate,
            truncation: Truncation::Project,
            exact_frames: false,
        };
        let ref_mass = chain.configurations().as_f64();
        let mut rows = Vec::new();
        for m in [ours(None), ours(Some(RECOMMENDED_ORDER)), wsdensity::workspace::choose(chain)] {
            let ws = workspace(chain, self.spec.spacing, m, &self.limits)?;
            rows.push(Contrast {
                describe: m.describe(),
                seconds: ws.seconds,
                l1_xy: ws.histogram.relative_l1_xy(ref_h),
                l1_3d: ws.histogram.relative_l1(ref_h),
                mass_error: ws.histogram.mass() / ref_mass - 1.0,
            });
        }
        Ok(rows)
    }

    /// `report.md`.
    fn report(
        &self,
        segment: &SegmentHistogram,
        reference: &Workspace,
        stages: &[Stage],
        contrast: &[Contrast],
    ) -> String {
        let (a, spec, chain, n, l) = (self.args, self.spec, &self.spec.chain, PAPER_ORDER, PAPER_SCALE);
        let (_, ref_noise_xy) = reference.noise.unwrap_or((0.0, 0.0));
        let mut md = String::new();
        let _ = writeln!(md, "# The paper's Section 4 example, reproduced\n");
        let _ = writeln!(
            md,
            "Manipulator `{}`: {} truss modules, {} configurations; grid dx = {}, dy = {}, {} angles. The {}-module segment \
             ({} frames) is enumerated exactly in {:.3} s (Fig. 6), fitted with the paper's N = {n}, L = {l} (Fig. 7), squared \
             by the exact closed-form convolution (Fig. 8) and truncated back to {n} terms per axis as the paper does (Fig. 9). \
             Reference (Fig. 10): {} uniformly random configurations (seed {}), expected relative L1 noise {:.3}% of the xy-marginal.\n",
            spec.name,
            chain.len(),
            chain.configurations(),
            spec.spacing.dx,
            spec.spacing.dy,
            spec.spacing.angles,
            self.seg,
            self.half.configurations(),
            segment.seconds,
            a.samples,
            a.seed,
            100.0 * ref_noise_xy
        );
        let _ = writeln!(md, "| Fig. | stage | seconds | compared with | rel. L1 xy | rel. L1 3-D | mass error |");
        let _ = writeln!(md, "|---|---|---|---|---|---|---|");
        for s in stages {
            let _ = writeln!(
                md,
                "| {} | {} | {:.4} | {} | {:.1}% | {:.1}% | {:+.2}% |",
                s.figure,
                s.what,
                s.seconds,
                s.against,
                100.0 * s.l1_xy,
                100.0 * s.l1_3d,
                100.0 * s.mass_error
            );
        }
        let _ = writeln!(
            md,
            "\nThe paper's settings capture the shape only: the truncated result (Fig. 9) is off by the L1 figure above, the ripples the paper mentions. For contrast, against the same reference:\n"
        );
        let _ = writeln!(md, "| method | seconds | rel. L1 xy | rel. L1 3-D | mass error |");
        let _ = writeln!(md, "|---|---|---|---|---|");
        for c in contrast {
            let _ = writeln!(
                md,
                "| {} | {:.3} | {:.2}% | {:.2}% | {:+.2}% |",
                c.describe,
                c.seconds,
                100.0 * c.l1_xy,
                100.0 * c.l1_3d,
                100.0 * c.mass_error
            );
        }
        let _ = writeln!(
            md,
            "\nRelative L1 of bin averages against the reference histogram ({}). Rerun: `wsdensity workspace --method hermite --paper --samples {} --seed {} --out DIR`.",
            doc_link(&a.out, "conventions, \"Accuracy measures\"", "conventions.md#accuracy-measures"),
            a.samples,
            a.seed
        );
        md
    }
}
