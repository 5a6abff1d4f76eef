//! `flexmb`: the command line.
//!
//! - `flexmb simulate MODEL --solution zero|perturbed|nonlinear [--control on|off] --out DIR`:
//!   runs a model, writes `DIR/states.csv` (and, for a controlled model, the response with the
//!   other control setting) and the pictures of the paper's Sec. VIII (PNG and SVG);
//!   `--path generated` steps the code generated at build time for a model in models/;
//! - `flexmb bench MODEL [--json]`: ns per right-hand side, generated vs generic path;
//! - `flexmb check MODEL`: validates a model file and prints what it describes;
//! - `flexmb report MODEL --out DIR`: work-precision diagram of every integrator (CSV, PNG, SVG);
//! - `flexmb control MODEL --out DIR [--nonlinear]`: LQR with feedforward against direct velocity
//!   feedback at the same force limit (elastic energy, eigenvalues of the design).
//! - `flexmb design MODEL --out DIR`: minimum-time bang-bang maneuver of the model's `[maneuver]`
//!   (zero order), its Pontryagin check, a smoothed profile and their residual vibration.

use clap::Parser;
use flexmb::cli::{Cli, Command};
use flexmb::{bench, check, control, design, fmu, report, report_perturbation, simulate, sweep};
use std::process::ExitCode;

fn main() -> ExitCode {
    // Piped into `head` and the like, a closed stdout ends the process quietly, as it does any
    // Unix tool, instead of a panic in `println!` (Rust starts with SIGPIPE ignored).
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition at start-up, before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(&args),
        Command::Report(args) if args.perturbation => report_perturbation::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Control(args) => control::run(&args),
        Command::Design(args) => design::run(&args),
        Command::Check { model } => check::check(&model),
        Command::Sweep(args) => sweep::run(&args),
        Command::Fmu(args) => fmu::run(&args),
        Command::Bench { model, json, reps } => bench::run(&model, json, reps.max(1)),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
