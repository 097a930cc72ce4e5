//! What every integration-test crate shares: a diagnostic rendered as the snapshots show it,
//! and `stlc` run in this process or as the built binary. Each crate includes it with
//! `#[path = "../common/mod.rs"] mod common;` and uses what it needs.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Output};

use clap::Parser;
use miette::{Diagnostic, GraphicalReportHandler, GraphicalTheme};
use stlc::cli::{Cli, CliError, Exit, run};

/// The width diagnostics are rendered at in the snapshots (miette wraps at it).
pub const SNAPSHOT_WIDTH: usize = 80;

/// A diagnostic as the snapshots show it: no colour, [`SNAPSHOT_WIDTH`] columns, no links.
pub fn render(e: &dyn Diagnostic) -> String {
    render_at(e, SNAPSHOT_WIDTH)
}

/// [`render`] at `width` columns (for diagnostics whose source lines are long).
pub fn render_at(e: &dyn Diagnostic, width: usize) -> String {
    let mut out = String::new();
    GraphicalReportHandler::new_themed(GraphicalTheme::unicode_nocolor())
        .with_width(width)
        .with_links(false)
        .render_report(&mut out, e)
        .unwrap();
    out
}

/// The checkout's root, where relative paths in the tests start.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `stlc ARGS` in this process, from the checkout's root: its outcome and its standard
/// output.
pub fn stlc_in_process(args: &[&str]) -> (Result<Exit, CliError>, String) {
    std::env::set_current_dir(root()).unwrap();
    let cli = Cli::try_parse_from(std::iter::once("stlc").chain(args.iter().copied())).unwrap();
    let mut out = Vec::new();
    let r = run(&cli, &mut out);
    (r, String::from_utf8(out).unwrap())
}

/// `stlc ARGS` as the built binary, from the checkout's root, without colour.
pub fn stlc_binary(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stlc"))
        .args(args)
        .env("NO_COLOR", "1")
        .current_dir(root())
        .output()
        .unwrap()
}
