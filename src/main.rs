//! The `stlc` command: parses arguments and hands over to [`stlc::cli::run`].

use std::process::ExitCode;

use clap::Parser;

/// A page-keeping allocator: see the `mimalloc` entry in Cargo.toml.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    let cli = stlc::cli::Cli::parse();
    stlc::diag::install_cli_hook();
    // `stlc lsp` writes to stdout from its own thread, which a lock held here would block.
    let result = if let stlc::cli::Command::Lsp(args) = &cli.command {
        stlc::cli::lsp::run(args)
    } else {
        stlc::cli::run(&cli, &mut std::io::stdout().lock())
    };
    match result {
        Ok(code) => code.into(),
        // A reader that closed the pipe took what it wanted (`| head`): a quiet success, as
        // for `cat`.
        Err(err) if err.is_closed_pipe() => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("{:?}", err.report);
            ExitCode::from(err.exit_code)
        }
    }
}
