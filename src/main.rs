//! The `lapmcap` command line (DESIGN.md, CLI contract). Each subcommand only parses
//! its flags, calls the library stage and maps errors to the contract's exit codes
//! (2 bad input or usage, 3 solver failure or infeasible problem).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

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
    /// Solve Problem 1 (g-g envelope) or Problem 3 (v_max profile) on a curvature profile.
    Solve(SolveArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum ProblemArg {
    P1,
    P3,
}

#[derive(Args)]
struct SolveArgs {
    /// Curvature CSV: s_m, gamma_1pm [, slope_rad, v_max_mps], one closed lap.
    #[arg(long)]
    curvature: PathBuf,
    /// Grid spacing [m].
    #[arg(long, default_value_t = 5.0)]
    ds: f64,
    /// Vehicle TOML (default: the built-in F1 hybrid).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Envelope JSON {"c1","c2","c3","r_pos","r_neg"}.
    #[arg(long)]
    envelope: PathBuf,
    #[arg(long, value_enum)]
    problem: ProblemArg,
    /// Grip scale κ (multiplies c1, c2, c3).
    #[arg(long, default_value_t = 1.0)]
    kappa: f64,
    /// Also write the JSON to this file (stdout then gets a one-line summary).
    #[arg(long)]
    json: Option<PathBuf>,
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Solve(a) => solve(a),
    };
    std::process::exit(code);
}

fn solve(a: SolveArgs) -> i32 {
    let cmd = lapmcap::ocp::SolveCommand {
        curvature: a.curvature,
        ds: a.ds,
        vehicle: a.vehicle,
        envelope: a.envelope,
        problem: match a.problem {
            ProblemArg::P1 => lapmcap::ocp::ProblemKind::P1,
            ProblemArg::P3 => lapmcap::ocp::ProblemKind::P3,
        },
        kappa: a.kappa,
        json: a.json.clone(),
    };
    match lapmcap::ocp::run_solve_command(&cmd) {
        Ok(json) => {
            match &a.json {
                None => println!("{json}"),
                Some(p) => println!("lapmcap solve: wrote {}", p.display()),
            }
            0
        }
        Err(e) => {
            eprintln!("lapmcap solve: {e}");
            e.exit_code()
        }
    }
}
