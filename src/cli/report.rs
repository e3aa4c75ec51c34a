//! Printing to the user: messages unless `--quiet`, and a progress bar on a terminal for
//! anything that runs longer than a second.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Arc;
use std::time::{Duration, Instant};
use wsdensity::progress::Progress;

/// Where messages go.
pub struct Reporter {
    quiet: bool,
}

impl Reporter {
    pub fn new(quiet: bool) -> Reporter {
        Reporter { quiet }
    }

    /// Prints a line to stdout unless quiet.
    pub fn say(&self, line: impl AsRef<str>) {
        if !self.quiet {
            println!("{}", line.as_ref());
        }
    }

    /// Runs `work` with a progress counter; shows a bar on stderr when it is a terminal, not
    /// quiet, and the work takes more than a second.
    pub fn with_progress<T: Send>(&self, label: &str, work: impl FnOnce(&Progress) -> T + Send) -> T {
        let progress = Arc::new(Progress::new());
        if self.quiet || !std::io::stderr().is_terminal() {
            return work(&progress);
        }
        let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let watcher = {
            let (progress, done, label) = (progress.clone(), done.clone(), label.to_string());
            std::thread::spawn(move || {
                let start = Instant::now();
                let mut bar: Option<ProgressBar> = None;
                while !done.load(std::sync::atomic::Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(100));
                    let (d, t) = progress.get();
                    if bar.is_none() && start.elapsed() > Duration::from_secs(1) && t > 0 {
                        let b = ProgressBar::new(t);
                        b.set_style(
                            ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({elapsed} / ~{eta} left)")
                                .expect("valid template")
                                .progress_chars("=> "),
                        );
                        b.set_message(label.clone());
                        bar = Some(b);
                    }
                    if let Some(b) = &bar {
                        b.set_length(t.max(1));
                        b.set_position(d);
                    }
                }
                if let Some(b) = bar {
                    b.finish_and_clear();
                }
            })
        };
        let out = work(&progress);
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = watcher.join();
        out
    }
}

/// A mass given by its natural log: plain while it fits `f64`, else as a power of ten
/// (the log factor keeps such masses finite in the files).
pub fn mass_text(ln: f64) -> String {
    if ln == f64::NEG_INFINITY {
        "0".to_string()
    } else if ln.is_finite() && ln < 700.0 {
        format!("{:.6e}", ln.exp())
    } else {
        format!("10^{:.4}", ln / std::f64::consts::LN_10)
    }
}
