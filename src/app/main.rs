//! The `lapmcap` binary: parses the flags (`cli`), makes one library call per subcommand
//! (`commands`), renders the result (`render`, the envelope stage's text in
//! `render_envelope`), and maps errors to the exit codes of the
//! CLI contract (0 ok, 1 a check failed, 2 bad input or usage, 3 solver failure or
//! infeasible problem).

mod cli;
mod commands;
mod compare_view;
mod render;
mod render_envelope;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match commands::run(cli) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            // One line: what failed, naming the file and field.
            let msg = e.to_string().replace('\n', " ");
            eprintln!("lapmcap: error: {msg}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
