//! The `lapmcap` command line (DESIGN.md, CLI contract). Each subcommand is one small
//! function that calls the library and prints what it returns; errors print as one line
//! on stderr and exit with the code of [`lapmcap::Error::exit_code`].

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "lapmcap",
    version,
    about = "Minimum-lap-time energy management from logged race-car laps"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fit the g-g envelope (Problem 2) to a grip-limited point table.
    Fit(FitArgs),
}

#[derive(Args)]
struct FitArgs {
    /// CSV with columns a_lat_mps2, a_p_mps2, v_mps.
    csv: PathBuf,
    /// Print only the envelope JSON {"c1","c2","c3","r_pos","r_neg"}.
    #[arg(long)]
    json: bool,
}

fn cmd_fit(args: &FitArgs) -> lapmcap::Result<()> {
    print!(
        "{}",
        lapmcap::envelope::run_fit_command(&args.csv, args.json)?
    );
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Fit(args) => cmd_fit(args),
    };
    if let Err(e) = result {
        eprintln!("lapmcap: {e}");
        std::process::exit(e.exit_code());
    }
}
