//! The `wsdensity` command line: parses arguments into typed options, calls the library,
//! reports. All computation lives in the library.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    default_sigpipe();
    interrupt_cleanly();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// On Ctrl-C (`SIGINT`) or `SIGTERM`: removes the temporaries of results not yet moved into
/// place (waiting for a move in progress to finish), so an interrupted command leaves its
/// result directory wholly as it was, and exits with status 130 as shells expect.
/// The `ctrlc` crate runs the handler on its own thread (no work in signal context).
fn interrupt_cleanly() {
    let installed = ctrlc::set_handler(|| {
        wsdensity::output::abandon_pending_writes();
        eprintln!("interrupted: nothing written (earlier results are unchanged)");
        std::process::exit(130);
    });
    if let Err(e) = installed {
        eprintln!("warning: cannot handle Ctrl-C cleanly ({e}); an interrupted run may leave temporary files");
    }
}

/// Restores the default action of `SIGPIPE` (the Rust runtime ignores it, so a write to a
/// closed pipe fails and `println!` panics): like other Unix tools, `wsdensity info … | head`
/// then ends quietly when `head` stops reading.
fn default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: `signal` is called once, first thing in `main`, before any other thread exists;
    // it only changes the disposition of SIGPIPE to the default, installing no handler code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
