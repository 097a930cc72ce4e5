//! The command-line interface: clap arguments and one `run` per subcommand.
//!
//! Each subcommand lives in its own file with an `Args` struct and
//! `fn run(&Args, &mut dyn Write) -> Result<Exit, CliError>`; `main.rs` only parses and
//! dispatches, so every command can be tested without a process.

use std::io::Write;

use clap::{Parser, Subcommand};

pub mod check;
pub mod compile;
pub mod explain;
pub mod fit;
pub mod fmt;
pub mod lsp;
pub mod monitor;
pub mod mpc;
pub mod mpc_signals;
#[cfg(feature = "opcua")]
pub mod serve;
pub mod simulate;
pub mod solve;
pub mod spec_file;
pub mod sweep;

/// Signal Temporal Logic specifications for model predictive control.
#[derive(Debug, Parser)]
#[command(name = "stlc", version, about)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Parse, check and lint spec files.
    Check(check::Args),
    /// Print spec files in canonical form.
    Fmt(fmt::Args),
    /// Explain a lint: what it does and why.
    Explain(explain::Args),
    /// Evaluate specs over a trace: satisfaction and robustness.
    Monitor(monitor::Args),
    /// Compile a spec into MILP constraints.
    Compile(compile::Args),
    /// Simulate a plant open loop.
    Simulate(simulate::Args),
    /// Fit a Koopman linear predictor (EDMD) or the linearized baseline.
    Fit(fit::Args),
    /// Run the closed-loop MPC with a spec.
    Mpc(mpc::Args),
    /// Run the feasibility sweep (the paper's Table 2).
    Sweep(sweep::Args),
    /// Synthesise a trajectory of a linear model that satisfies a spec.
    Solve(solve::Args),
    /// Run the language server over standard input and output (for editors).
    Lsp(lsp::Args),
    /// Run the controller against an OPC UA server (feature `opcua`).
    #[cfg(feature = "opcua")]
    Serve(serve::Args),
}

/// Exit status of a command that ran to completion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// Everything held (exit code 0).
    Success,
    /// The command ran but found errors or violations (exit code 1).
    Failure,
    /// A long-running command (`stlc serve`) was stopped by a signal and ended cleanly: exit
    /// code 128 + the signal's number (130 for SIGINT, 143 for SIGTERM), as a shell reports
    /// a command ended by that signal.
    Stopped {
        /// The exit code.
        code: u8,
    },
}

impl Exit {
    /// The process exit code: 0, 1, or a stopped command's.
    pub fn code(self) -> u8 {
        match self {
            Exit::Success => 0,
            Exit::Failure => 1,
            Exit::Stopped { code } => code,
        }
    }
}

impl From<Exit> for std::process::ExitCode {
    fn from(exit: Exit) -> Self {
        std::process::ExitCode::from(exit.code())
    }
}

/// A command that could not run to completion: a report to print and an exit code
/// (1 for errors in the user's inputs, 2 for usage and I/O problems).
#[derive(Debug)]
pub struct CliError {
    /// What went wrong, with source code attached where there is any.
    pub report: miette::Report,
    /// Process exit code.
    pub exit_code: u8,
}

impl CliError {
    /// Whether the error is a closed standard output (`stlc monitor ... | head`): the reader
    /// took what it wanted, which is not a failure of the command.
    pub fn is_closed_pipe(&self) -> bool {
        self.report.chain().any(|e| {
            e.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        })
    }

    /// A usage or I/O problem (exit code 2).
    pub fn usage(report: impl Into<miette::Report>) -> Self {
        CliError {
            report: report.into(),
            exit_code: 2,
        }
    }

    /// An error in the user's inputs (exit code 1).
    pub fn input(report: impl Into<miette::Report>) -> Self {
        CliError {
            report: report.into(),
            exit_code: 1,
        }
    }
}

/// Loads `--plant` (a preset or a file): a file that cannot be read exits 2, bad content 1.
pub(crate) fn load_plant(name_or_path: &str) -> Result<crate::plant::Plant, CliError> {
    crate::plant::Plant::load(name_or_path).map_err(|e| {
        if e.is_io() {
            CliError::usage(e)
        } else {
            CliError::input(e)
        }
    })
}

/// Runs a parsed command line, writing normal output to `out`.
pub fn run(cli: &Cli, out: &mut dyn Write) -> Result<Exit, CliError> {
    match &cli.command {
        Command::Check(args) => check::run(args, out),
        Command::Fmt(args) => fmt::run(args, out),
        Command::Explain(args) => explain::run(args, out),
        Command::Monitor(args) => monitor::run(args, out),
        Command::Compile(args) => compile::run(args, out),
        Command::Simulate(args) => simulate::run(args, out),
        Command::Fit(args) => fit::run(args, out),
        Command::Mpc(args) => mpc::run(args, out),
        Command::Sweep(args) => sweep::run(args, out),
        Command::Solve(args) => solve::run(args, out),
        // The server's transport threads own stdin and stdout; `out` goes unused.
        Command::Lsp(args) => lsp::run(args),
        #[cfg(feature = "opcua")]
        Command::Serve(args) => serve::run(args, out),
    }
}
