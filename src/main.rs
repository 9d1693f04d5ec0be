//! The `umbral` binary: parses the command line, runs the library, and turns
//! an error into one line on stderr and an exit code (2 bad input, 1 internal;
//! 3 when `diagnose --keep-going` finished but skipped input).

use clap::Parser;

fn main() {
    // A closed stdout (`umbral info ... | head`) should end the process like
    // any Unix tool, not panic inside println!.
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists.
    unsafe {
        let _ = libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = umbral::cli::Cli::parse();
    match umbral::cli::run_status(cli) {
        Ok(0) => {}
        Ok(code) => std::process::exit(code),
        Err(err) => {
            eprintln!("umbral: error: {err}");
            std::process::exit(err.exit_code());
        }
    }
}
