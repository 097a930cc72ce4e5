//! Stacked time panels (the case studies' figures and `stlc solve`'s time figure).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::PlotError;
use super::render::{
    DrawError, Figure, PANEL_CAPTION_SIZE, SERIES_STROKE_PX, TALL_SIZE, TimeAxes, color,
    draw_legend, draw_line, range_of, render, staircase, time_chart,
};

/// One panel of a stacked time figure: a caption, the y axis and named signals.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// The panel's caption.
    pub caption: String,
    /// The y axis description (with the unit).
    pub y_desc: String,
    /// `(label, points)` per signal, drawn as lines.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
    /// Horizontal reference lines `(label, value)` (limits, thresholds), drawn dashed-grey.
    pub levels: Vec<(String, f64)>,
}

/// Stacked panels sharing the time axis (the case studies' figures).
struct PanelsFigure<'a> {
    panels: &'a [Panel],
}

impl Figure for PanelsFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        root.fill(&WHITE)?;
        let t_end = self
            .panels
            .iter()
            .flat_map(|p| p.series.iter().flat_map(|(_, pts)| pts.iter().map(|q| q.0)))
            .fold(1.0, f64::max);
        let areas = root.split_evenly((self.panels.len().max(1), 1));
        for (panel, area) in self.panels.iter().zip(&areas) {
            let values = panel
                .series
                .iter()
                .flat_map(|(_, pts)| pts.iter().map(|q| q.1))
                .chain(panel.levels.iter().map(|l| l.1))
                .collect::<Vec<f64>>();
            let (lo, hi) = range_of(&values, 0.5);
            let mut chart = time_chart(
                area,
                TimeAxes {
                    caption: &panel.caption,
                    caption_size: PANEL_CAPTION_SIZE,
                    y_desc: &panel.y_desc,
                    t_end,
                    y: lo..hi,
                },
            )?;
            for (label, value) in &panel.levels {
                draw_line(
                    &mut chart,
                    vec![(0.0, *value), (t_end, *value)],
                    RGBColor(128, 128, 128).stroke_width(1),
                    label.clone(),
                )?;
            }
            for (i, (label, pts)) in panel.series.iter().enumerate() {
                draw_line(
                    &mut chart,
                    pts.clone(),
                    color(i).stroke_width(SERIES_STROKE_PX),
                    label.clone(),
                )?;
            }
            draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        Ok(())
    }
}

/// Writes stacked `panels` to `<stem>.svg` and `<stem>.png`; returns both paths.
pub fn write_panels(stem: &Path, panels: &[Panel]) -> Result<Vec<PathBuf>, PlotError> {
    render(stem, TALL_SIZE, &PanelsFigure { panels })
}

/// The points of a zero-order-hold signal (each value held for one period), for a [`Panel`].
pub fn held(times: &[f64], values: &[f64], period_s: f64) -> Vec<(f64, f64)> {
    staircase(times, values, period_s)
}
