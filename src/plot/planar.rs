//! A path in the plane over the spec's regions (`stlc solve` for two position signals).

use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::PlotError;
use super::render::{
    DrawError, FONT, Figure, LABEL_FONT_SIZE, MARKER_PX, PANEL_CAPTION_SIZE, SERIES_STROKE_PX,
    color, render,
};

/// A box of a planar figure: `[x_lo, x_hi] x [y_lo, y_hi]`, to reach (a goal, a target) or to
/// avoid (an obstacle).
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarRegion {
    /// `(x_lo, x_hi, y_lo, y_hi)`.
    pub bounds: (f64, f64, f64, f64),
    /// Whether the spec requires being inside (`true`) or outside (`false`).
    pub inside: bool,
}

/// A path in the plane over the spec's regions (`stlc solve` for two position signals).
#[derive(Clone, Debug, PartialEq)]
pub struct Planar {
    /// The caption.
    pub caption: String,
    /// Axis descriptions.
    pub axes: (String, String),
    /// Axis ranges (the declared ranges of the two signals).
    pub x: Range<f64>,
    /// See `x`.
    pub y: Range<f64>,
    /// The path, one point per sample.
    pub path: Vec<(f64, f64)>,
    /// The regions.
    pub regions: Vec<PlanarRegion>,
}

/// Fill opacity of a region.
const REGION_ALPHA: f64 = 0.35;
/// Colours of regions to reach and to avoid.
const REACH_COLOR: RGBColor = RGBColor(44, 160, 44);
const AVOID_COLOR: RGBColor = RGBColor(90, 90, 90);
/// Square size of a planar figure.
const PLANAR_SIZE: (u32, u32) = (700, 700);

impl Figure for Planar {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.caption, (FONT, PANEL_CAPTION_SIZE))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(self.x.clone(), self.y.clone())?;
        chart
            .configure_mesh()
            .x_desc(self.axes.0.as_str())
            .y_desc(self.axes.1.as_str())
            .label_style((FONT, LABEL_FONT_SIZE))
            .draw()?;
        for r in &self.regions {
            let (x0, x1, y0, y1) = r.bounds;
            let c = if r.inside { REACH_COLOR } else { AVOID_COLOR };
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, y0), (x1, y1)],
                c.mix(REGION_ALPHA).filled(),
            )))?;
        }
        let style = color(0).stroke_width(SERIES_STROKE_PX);
        chart.draw_series(LineSeries::new(self.path.clone(), style))?;
        chart.draw_series(
            self.path
                .iter()
                .map(|&p| Circle::new(p, MARKER_PX, color(0).filled())),
        )?;
        Ok(())
    }
}

/// Writes a planar figure to `<stem>.svg` and `<stem>.png`; returns both paths.
pub fn write_planar(stem: &Path, figure: &Planar) -> Result<Vec<PathBuf>, PlotError> {
    render(stem, PLANAR_SIZE, figure)
}
