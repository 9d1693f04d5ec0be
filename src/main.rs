//! The `umbral` binary: parses the command line, runs the library, and turns
//! an error into one line on stderr and an exit code (2 bad input, 1 internal).

use clap::Parser;

fn main() {
    let cli = umbral::cli::Cli::parse();
    match umbral::cli::run(cli) {
        Ok(()) => {}
        Err(err) => {
            eprintln!("umbral: error: {err}");
            std::process::exit(err.exit_code());
        }
    }
}
