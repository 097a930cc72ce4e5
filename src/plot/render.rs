//! The backend plumbing every figure shares: the embedded font, [`render`] (one figure to SVG
//! and PNG), the time chart with its margins and mesh, lines, legends and the palette.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::PlotError;

/// A backend failure inside a figure's drawing code, before the file it was for is known.
///
/// Each backend has its own error type, so the message is kept rendered; [`render`] turns it
/// into [`PlotError::Draw`] with the path.
#[derive(Debug)]
pub(crate) struct DrawError(String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

/// Figure size in pixels (PNG) and user units (SVG).
pub(crate) const SIZE: (u32, u32) = (900, 540);
/// Size of a figure of two or three panels.
pub(crate) const TALL_SIZE: (u32, u32) = (900, 860);
/// Font family name the embedded font is registered under.
pub(crate) const FONT: &str = "sans-serif";
/// Font size of axis labels and legend entries.
pub(crate) const LABEL_FONT_SIZE: u32 = 14;
/// Length of a legend entry's line sample, pixels.
pub(crate) const SWATCH_PX: i32 = 18;

static FONT_REGISTERED: OnceLock<bool> = OnceLock::new();

fn ensure_font() -> Result<(), PlotError> {
    let ok = *FONT_REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .is_ok()
    });
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// What a figure shows; drawn once per backend.
pub(crate) trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>;
}

/// Draws `fig` to `<stem>.svg` and `<stem>.png` at `size`; returns both paths.
pub(crate) fn render(
    stem: &Path,
    size: (u32, u32),
    fig: &impl Figure,
) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    let plot_err = |p: &Path, DrawError(message)| PlotError::Draw {
        path: p.display().to_string(),
        message,
    };
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| Ok(root.present()?))
            .map_err(|e| plot_err(&svg, e))?;
    }
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| Ok(root.present()?))
            .map_err(|e| plot_err(&png, e))?;
    }
    Ok(vec![svg, png])
}

/// A chart of signals against time, as every panel of Figs. 2-5 has.
pub(crate) type TimeChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What differs between the panels: the rest of the chart setup is [`time_chart`]'s.
pub(crate) struct TimeAxes<'a> {
    pub(crate) caption: &'a str,
    pub(crate) caption_size: u32,
    pub(crate) y_desc: &'a str,
    pub(crate) t_end: f64,
    pub(crate) y: Range<f64>,
}

/// Builds a time chart on `area` with the shared margins, label areas and mesh.
pub(crate) fn time_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    axes: TimeAxes<'_>,
) -> Result<TimeChart<'a, DB>, DrawError> {
    let mut chart = ChartBuilder::on(area)
        .caption(axes.caption, (FONT, axes.caption_size))
        .margin(12)
        .margin_right(36)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..axes.t_end, axes.y)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(axes.y_desc)
        .label_style((FONT, LABEL_FONT_SIZE))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    Ok(chart)
}

/// A legend entry's sample: a short line in the series' style.
pub(crate) fn swatch(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + SWATCH_PX, y)], style)
}

/// Draws a solid line through `points` with a legend entry `label`.
pub(crate) fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    points: Vec<(f64, f64)>,
    style: ShapeStyle,
    label: String,
) -> Result<(), DrawError> {
    chart
        .draw_series(LineSeries::new(points, style))?
        .label(label)
        .legend(swatch(style));
    Ok(())
}

/// Draws the legend box at `position`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<(), DrawError> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, LABEL_FONT_SIZE))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Points of a zero-order-hold (staircase) signal: each value held for one period.
pub(crate) fn staircase(t: &[f64], v: &[f64], period: f64) -> Vec<(f64, f64)> {
    t.iter()
        .zip(v)
        .flat_map(|(&t, &v)| [(t, v), (t + period, v)])
        .collect()
}

pub(crate) fn range_of<'a>(series: impl IntoIterator<Item = &'a f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = series
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if lo.is_finite() && hi.is_finite() {
        (lo - pad, hi + pad)
    } else {
        (0.0, 1.0)
    }
}

pub(crate) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Line width of a signal, pixels.
pub(crate) const SERIES_STROKE_PX: u32 = 2;

/// `v[j]`, NaN when absent (a NaN point is not drawn).
pub(crate) fn component(v: &[f64], j: usize) -> f64 {
    v.get(j).copied().unwrap_or(f64::NAN)
}

/// The colour of the `i`-th signal of a chart.
pub(crate) fn color(i: usize) -> RGBColor {
    PALETTE.get(i % PALETTE.len()).copied().unwrap_or(BLACK)
}

/// Marker size of samples and marked steps, pixels.
pub(crate) const MARKER_PX: i32 = 4;

/// Caption font size of a panel of Figs. 3-5.
pub(crate) const PANEL_CAPTION_SIZE: u32 = 20;
