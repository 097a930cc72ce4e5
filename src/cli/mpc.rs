//! `stlc mpc` (placeholder until its issue lands).

use std::io::Write;

use super::{CliError, Exit};

/// Arguments of `stlc mpc`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `stlc mpc`.
pub fn run(_args: &Args, _out: &mut dyn Write) -> Result<Exit, CliError> {
    Err(super::not_yet("mpc"))
}
