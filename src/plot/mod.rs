//! Plotting, below `experiment` and `solve` (both draw with it): SVG and PNG figures through
//! plotters, or a [`PlotError`]. Every time panel is a `time_chart` with the same margins, mesh
//! and legend style (`render`); [`guides`] turns a spec's bands into the lines a figure
//! draws; [`write_panels`] stacks time panels and [`write_planar`] draws a path in the plane.
//! The paper's closed-loop figures (Figs. 2-5) are `crate::experiment::figures`, over these.
//! Compiled with the `plots` feature only.
//!
//! PNG text needs a font and a fresh machine has none, so the font is embedded: Ubuntu Light
//! from `epaint_default_fonts` (egui's font crate; the Ubuntu Font Licence 1.0 allows embedding
//! and redistribution), registered once with plotters' `ab_glyph` backend as `sans-serif`.

use miette::Diagnostic;
use thiserror::Error;

pub(crate) mod guides;
mod panels;
mod planar;
pub(crate) mod render;

pub use guides::{FigureContext, Guide, SignalLabel, guides};
pub use panels::{Panel, held, write_panels};
pub use planar::{Planar, PlanarRegion, write_planar};

/// Why a figure could not be written.
#[derive(Debug, Error, Diagnostic)]
pub enum PlotError {
    /// The embedded font was rejected by the text backend (a build problem, not the user's).
    #[error("the embedded font could not be loaded")]
    #[diagnostic(code(stlc::mpc::plot_font))]
    Font,

    /// The backend failed to draw or write a figure file (e.g. the directory is not writable).
    #[error("cannot draw `{path}`: {message}")]
    #[diagnostic(
        code(stlc::mpc::plot),
        help("check that the output directory is writable, or pass `--no-plots`")
    )]
    Draw {
        /// The figure file.
        path: String,
        /// The plotting backend's message.
        message: String,
    },
}
