//! The `wsdensity` command line: parses arguments into typed options, calls the library,
//! reports. All computation lives in the library.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    default_sigpipe();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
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
