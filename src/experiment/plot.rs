//! Figures: [`ClosedLoopTrace`]s → SVG and PNG files like the paper's Figs. 2-5 (plotters), or a
//! [`PlotError`]. Every panel is a `time_chart` with the same margins, mesh and legend style.
//!
//! PNG text needs a font and a fresh machine has none, so the font is embedded: Ubuntu Light
//! from `epaint_default_fonts` (egui's font crate; the Ubuntu Font Licence 1.0 allows embedding
//! and redistribution), registered once with plotters' `ab_glyph` backend as `sans-serif`.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use miette::Diagnostic;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use thiserror::Error;

use super::trace::{ClosedLoopTrace, StepRecord, StepStatus};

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

/// A backend failure inside a figure's drawing code, before the file it was for is known.
///
/// Each backend has its own error type, so the message is kept rendered; [`render`] turns it
/// into [`PlotError::Draw`] with the path.
#[derive(Debug)]
struct DrawError(String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

/// Figure size in pixels (PNG) and user units (SVG).
const SIZE: (u32, u32) = (900, 540);
/// Font family name the embedded font is registered under.
const FONT: &str = "sans-serif";
/// Font size of axis labels and legend entries.
const LABEL_FONT_SIZE: u32 = 14;
/// Length of a legend entry's line sample, pixels.
const SWATCH_PX: i32 = 18;

static FONT_REGISTERED: OnceLock<bool> = OnceLock::new();

fn ensure_font() -> Result<(), PlotError> {
    let ok = *FONT_REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .is_ok()
    });
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// What a figure shows; drawn once per backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>;
}

/// Draws `fig` to `<stem>.svg` and `<stem>.png`; returns both paths.
fn render(stem: &Path, fig: &impl Figure) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    let plot_err = |p: &Path, DrawError(message)| PlotError::Draw {
        path: p.display().to_string(),
        message,
    };
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| Ok(root.present()?))
            .map_err(|e| plot_err(&svg, e))?;
    }
    {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| Ok(root.present()?))
            .map_err(|e| plot_err(&png, e))?;
    }
    Ok(vec![svg, png])
}

/// A chart of signals against time, as every panel of Figs. 2-5 has.
type TimeChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What differs between the panels: the rest of the chart setup is [`time_chart`]'s.
struct TimeAxes<'a> {
    caption: &'a str,
    caption_size: u32,
    y_desc: &'a str,
    t_end: f64,
    y: Range<f64>,
}

/// Builds a time chart on `area` with the shared margins, label areas and mesh.
fn time_chart<'a, DB: DrawingBackend>(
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
fn swatch(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + SWATCH_PX, y)], style)
}

/// Draws a solid line through `points` with a legend entry `label`.
fn draw_line<'a, DB: DrawingBackend + 'a>(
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
fn draw_legend<'a, DB: DrawingBackend + 'a>(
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
fn staircase(t: &[f64], v: &[f64], period: f64) -> Vec<(f64, f64)> {
    t.iter()
        .zip(v)
        .flat_map(|(&t, &v)| [(t, v), (t + period, v)])
        .collect()
}

fn range_of<'a>(series: impl IntoIterator<Item = &'a f64>, pad: f64) -> (f64, f64) {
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

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Line width of a signal, pixels.
const SERIES_STROKE_PX: u32 = 2;

/// The colour of the `i`-th signal of a chart.
fn color(i: usize) -> RGBColor {
    PALETTE.get(i % PALETTE.len()).copied().unwrap_or(BLACK)
}

/// Paper Fig. 2: every state temperature against time.
struct StatesFigure<'a> {
    trace: &'a ClosedLoopTrace,
    labels: &'a [String],
}

impl Figure for StatesFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        root.fill(&WHITE)?;
        let all: Vec<f64> = self.trace.steps.iter().flat_map(|s| s.x.clone()).collect();
        let (lo, hi) = range_of(&all, 1.0);
        let mut chart = time_chart(
            root,
            TimeAxes {
                caption: "water temperature of each component",
                caption_size: 22,
                y_desc: "temperature [degC]",
                t_end: self.trace.times().last().copied().unwrap_or(1.0),
                y: lo..hi,
            },
        )?;
        for j in 0..self.trace.state_names.len() {
            let pts: Vec<(f64, f64)> = self
                .trace
                .steps
                .iter()
                .filter_map(|s| s.x.get(j).map(|&x| (s.t_s, x)))
                .collect();
            let label = self
                .labels
                .get(j)
                .or_else(|| self.trace.state_names.get(j))
                .cloned()
                .unwrap_or_default();
            draw_line(
                &mut chart,
                pts,
                color(j).stroke_width(SERIES_STROKE_PX),
                label,
            )?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    }
}

/// Paper Fig. 3: output with the threshold and the start of `phi1`, and the input below.
struct OutputInputFigure<'a> {
    traces: Vec<(&'a str, &'a ClosedLoopTrace)>,
    threshold: f64,
    t_start_s: f64,
    /// Which panels: output, input or both.
    panels: Panels,
}

#[derive(Clone, Copy, PartialEq)]
enum Panels {
    Both,
    Output,
    Input,
}

/// Caption font size of a panel of Figs. 3-5.
const PANEL_CAPTION_SIZE: u32 = 20;

impl OutputInputFigure<'_> {
    /// The last sample time of the longest trace.
    fn t_end(&self) -> f64 {
        self.traces
            .iter()
            .filter_map(|(_, tr)| tr.times().last().copied())
            .fold(1.0, f64::max)
    }

    fn draw_output<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawError> {
        let t_end = self.t_end();
        let ys: Vec<f64> = self
            .traces
            .iter()
            .flat_map(|(_, tr)| tr.outputs())
            .chain([self.threshold])
            .collect();
        let (lo, hi) = range_of(&ys, 1.0);
        let mut chart = time_chart(
            area,
            TimeAxes {
                caption: "output: tank layer 3 temperature",
                caption_size: PANEL_CAPTION_SIZE,
                y_desc: "y [degC]",
                t_end,
                y: lo..hi,
            },
        )?;
        let th = self.threshold;
        draw_line(
            &mut chart,
            vec![(0.0, th), (t_end, th)],
            BLACK.stroke_width(1),
            format!("{th} degC"),
        )?;
        let ts = self.t_start_s;
        let start_style = RED.stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(ts, lo), (ts, hi)],
                6,
                4,
                start_style,
            ))?
            .label(format!("{ts} s"))
            .legend(swatch(start_style));
        for (i, (name, tr)) in self.traces.iter().enumerate() {
            let c = color(i);
            let pts: Vec<(f64, f64)> = tr.steps.iter().map(|s| (s.t_s, s.y)).collect();
            draw_line(
                &mut chart,
                pts.clone(),
                c.stroke_width(SERIES_STROKE_PX),
                name.to_string(),
            )?;
            chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    }

    fn draw_input<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawError> {
        let us: Vec<f64> = self.traces.iter().flat_map(|(_, tr)| tr.inputs()).collect();
        let (_, hi) = range_of(&us, 2.0);
        let mut chart = time_chart(
            area,
            TimeAxes {
                caption: "input: heat-pump power",
                caption_size: PANEL_CAPTION_SIZE,
                y_desc: "u [kW]",
                t_end: self.t_end(),
                y: -1.0..hi.max(1.0),
            },
        )?;
        for (i, (name, tr)) in self.traces.iter().enumerate() {
            // The final sample's input is a plan the plant never felt: draw only applied ones.
            let applied: Vec<&StepRecord> = tr
                .steps
                .iter()
                .filter(|s| s.status != StepStatus::Planned)
                .collect();
            let t: Vec<f64> = applied.iter().map(|s| s.t_s).collect();
            let u: Vec<f64> = applied.iter().map(|s| s.u).collect();
            draw_line(
                &mut chart,
                staircase(&t, &u, tr.period_s),
                color(i).stroke_width(SERIES_STROKE_PX),
                name.to_string(),
            )?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

impl Figure for OutputInputFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        root.fill(&WHITE)?;
        match self.panels {
            Panels::Both => {
                let (top, bottom) = root.split_vertically(SIZE.1 / 2);
                self.draw_output(&top)?;
                self.draw_input(&bottom)
            }
            Panels::Output => self.draw_output(root),
            Panels::Input => self.draw_input(root),
        }
    }
}

/// Human labels of the warm-water components, in state order (the paper's Table 1 order).
pub fn warm_water_labels(state_names: &[String]) -> Vec<String> {
    const COMPONENTS: [&str; 6] = [
        "heat pump",
        "pipe 1",
        "tank layer 1",
        "tank layer 2",
        "tank layer 3",
        "pipe 2",
    ];
    state_names
        .iter()
        .enumerate()
        .map(|(i, n)| match (state_names.len(), COMPONENTS.get(i)) {
            (6, Some(c)) => format!("{n} ({c})"),
            _ => n.clone(),
        })
        .collect()
}

/// Writes the paper's Fig. 2 (`fig2_states`) and Fig. 3 (`fig3_output_input`) into `dir`.
pub fn write_closed_loop_figures(
    dir: &Path,
    trace: &ClosedLoopTrace,
    threshold: f64,
    t_start_s: f64,
) -> Result<Vec<PathBuf>, PlotError> {
    let labels = warm_water_labels(&trace.state_names);
    let mut files = render(
        &dir.join("fig2_states"),
        &StatesFigure {
            trace,
            labels: &labels,
        },
    )?;
    files.extend(render(
        &dir.join("fig3_output_input"),
        &OutputInputFigure {
            traces: vec![("K-MPC", trace)],
            threshold,
            t_start_s,
            panels: Panels::Both,
        },
    )?);
    Ok(files)
}

/// Writes the paper's Figs. 4 and 5 (K-MPC vs L-MPC output and input) into `dir`.
pub fn write_comparison_figures(
    dir: &Path,
    koopman: &ClosedLoopTrace,
    linear: &ClosedLoopTrace,
    threshold: f64,
    t_start_s: f64,
) -> Result<Vec<PathBuf>, PlotError> {
    let traces = vec![("K-MPC", koopman), ("L-MPC", linear)];
    let mut files = render(
        &dir.join("fig4_compare_output"),
        &OutputInputFigure {
            traces: traces.clone(),
            threshold,
            t_start_s,
            panels: Panels::Output,
        },
    )?;
    files.extend(render(
        &dir.join("fig5_compare_input"),
        &OutputInputFigure {
            traces,
            threshold,
            t_start_s,
            panels: Panels::Input,
        },
    )?);
    Ok(files)
}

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
    render(stem, &PanelsFigure { panels })
}

/// The points of a zero-order-hold signal (each value held for one period), for a [`Panel`].
pub fn held(times: &[f64], values: &[f64], period_s: f64) -> Vec<(f64, f64)> {
    staircase(times, values, period_s)
}
