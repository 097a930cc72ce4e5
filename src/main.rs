//! The `stlc` command: parses arguments and hands over to [`stlc::cli::run`].

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = stlc::cli::Cli::parse();
    stlc::diag::install_cli_hook();
    let mut stdout = std::io::stdout().lock();
    match stlc::cli::run(&cli, &mut stdout) {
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
