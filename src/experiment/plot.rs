//! Figures: [`ClosedLoopTrace`]s → SVG and PNG files like the paper's Figs. 2-5 (the output
//! and input the spec names first, by name) or the stacked signals of any run
//! ([`signal_figure`]) (plotters), or a [`PlotError`]. Every panel is a `time_chart` with the same margins, mesh and legend style.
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
use crate::hir::bands::{Band, Limit, Quantifier, bands_on};
use crate::hir::{self, Bound};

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
/// Size of a figure of two or three panels.
const TALL_SIZE: (u32, u32) = (900, 860);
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

/// Draws `fig` to `<stem>.svg` and `<stem>.png` at `size`; returns both paths.
fn render(stem: &Path, size: (u32, u32), fig: &impl Figure) -> Result<Vec<PathBuf>, PlotError> {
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

/// `v[j]`, NaN when absent (a NaN point is not drawn).
fn component(v: &[f64], j: usize) -> f64 {
    v.get(j).copied().unwrap_or(f64::NAN)
}

/// The colour of the `i`-th signal of a chart.
fn color(i: usize) -> RGBColor {
    PALETTE.get(i % PALETTE.len()).copied().unwrap_or(BLACK)
}

/// Paper Fig. 2: every state temperature against time.
struct StatesFigure<'a> {
    trace: &'a ClosedLoopTrace,
    labels: &'a [String],
    plant: &'a str,
    axis: String,
}

impl Figure for StatesFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        root.fill(&WHITE)?;
        let all: Vec<f64> = self.trace.steps.iter().flat_map(|s| s.x.clone()).collect();
        let (lo, hi) = range_of(&all, 1.0);
        let caption = format!("states of {}", self.plant);
        let mut chart = time_chart(
            root,
            TimeAxes {
                caption: &caption,
                caption_size: 22,
                y_desc: &self.axis,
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

/// What the figures show besides the traces, taken from the spec and the plant: the bands the
/// spec's requirements put on the plotted signals (over the windows where they apply), the
/// signals' names and units, the plant's name, and the cost's reference.
#[derive(Clone, Debug)]
pub struct FigureContext {
    /// The plotted output: its name and unit (from the spec).
    pub output: SignalLabel,
    /// The plotted input.
    pub input: SignalLabel,
    /// The bands on the output, from [`crate::hir::bands::bands_on`].
    pub output_bands: Vec<Band>,
    /// The bands on the input.
    pub input_bands: Vec<Band>,
    /// The spec's sampling period, seconds (band windows are in samples).
    pub period_s: f64,
    /// The cost's output reference, drawn as such (not as a spec threshold).
    pub reference: Option<f64>,
    /// The plant's name, for titles.
    pub plant: String,
    /// Labels of the plant's states (Fig. 2's legend).
    pub state_labels: Vec<String>,
    /// The unit of the plant's states when they share one (Fig. 2's axis), else empty.
    pub state_unit: String,
}

/// A plotted signal's name and unit.
#[derive(Clone, Debug)]
pub struct SignalLabel {
    /// The spec's name, e.g. `y`.
    pub name: String,
    /// The declared unit, e.g. `degC` (empty when the spec declares none).
    pub unit: String,
}

impl SignalLabel {
    fn axis(&self) -> String {
        if self.unit.is_empty() {
            self.name.clone()
        } else {
            format!("{} [{}]", self.name, self.unit)
        }
    }
}

impl FigureContext {
    /// The context of a spec's first output and first input (the experiment's SISO loop).
    pub fn from_spec(
        spec: &hir::Spec,
        plant: &str,
        reference: Option<f64>,
        state_labels: Vec<String>,
        state_unit: &str,
    ) -> Option<FigureContext> {
        let find = |role: hir::Role| {
            spec.signals
                .iter()
                .position(|s| s.role == role)
                .and_then(|i| u32::try_from(i).ok())
                .map(hir::SignalId)
        };
        let (y, u) = (find(hir::Role::Output)?, find(hir::Role::Input)?);
        let label = |id| {
            let sig = spec.signal(id);
            SignalLabel {
                name: sig.name.clone(),
                unit: sig.unit.clone().unwrap_or_default(),
            }
        };
        Some(FigureContext {
            output: label(y),
            input: label(u),
            output_bands: bands_on(spec, y),
            input_bands: bands_on(spec, u),
            period_s: spec.period_s,
            reference,
            plant: plant.to_owned(),
            state_labels,
            state_unit: state_unit.to_owned(),
        })
    }
}

/// A horizontal line a figure draws for a spec bound: where, when, and what it says.
#[derive(Clone, Debug, PartialEq)]
pub struct Guide {
    /// The bound, in the signal's unit.
    pub value: f64,
    /// First time it applies, seconds.
    pub from_s: f64,
    /// Last time it applies, seconds (the figure's end for `end`).
    pub to_s: f64,
    /// The legend text, e.g. `phi1: y >= 40 degC from 420 s`.
    pub label: String,
    /// Whether this is a lower bound (the margin panel measures above it).
    pub lower: bool,
}

/// The guide lines of `bands` on `signal`, clipped to `[0, t_end]`. Both limits of a band get
/// a line; the first line of a band carries its legend text.
pub fn guides(bands: &[Band], signal: &SignalLabel, period_s: f64, t_end: f64) -> Vec<Guide> {
    let mut out = Vec::new();
    for band in bands {
        let from_s = f64::from(band.window.from) * period_s;
        let to_s = match band.window.to {
            Bound::Samples(k) => (f64::from(k) * period_s).min(t_end),
            Bound::End => t_end,
        };
        if from_s > t_end {
            continue;
        }
        let unit = if signal.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", signal.unit)
        };
        let op = |l: &Limit, lower: bool| match (lower, l.inclusive) {
            (true, true) => ">=",
            (true, false) => ">",
            (false, true) => "<=",
            (false, false) => "<",
        };
        let condition = match (&band.lo, &band.hi) {
            (Some(lo), Some(hi)) => format!(
                "{} {} {} {} {}{unit}",
                num(lo.value),
                if lo.inclusive { "<=" } else { "<" },
                signal.name,
                if hi.inclusive { "<=" } else { "<" },
                num(hi.value)
            ),
            (Some(lo), None) => format!("{} {} {}{unit}", signal.name, op(lo, true), num(lo.value)),
            (None, Some(hi)) => {
                format!("{} {} {}{unit}", signal.name, op(hi, false), num(hi.value))
            }
            (None, None) => continue,
        };
        let mut label = format!("{}: {condition}", band.requirement);
        if band.alternative {
            label.push_str(" (one of)");
        }
        if band.quantifier == Quantifier::Some {
            label.push_str(" (at some sample)");
        }
        if from_s > 0.0 {
            label.push_str(&format!(" from {} s", num(from_s)));
        }
        let mut first = true;
        for (limit, lower) in [(&band.lo, true), (&band.hi, false)] {
            if let Some(l) = limit {
                out.push(Guide {
                    value: l.value,
                    from_s,
                    to_s,
                    label: if first { label.clone() } else { String::new() },
                    lower,
                });
                first = false;
            }
        }
    }
    out
}

/// A number as a label shows it: no trailing zeros.
fn num(v: f64) -> String {
    format!("{v}")
}

/// Colour of the spec's bounds.
const GUIDE_COLOR: RGBColor = RGBColor(200, 30, 30);
/// Colour of the cost reference.
const REFERENCE_COLOR: RGBColor = RGBColor(120, 120, 120);

/// Draws the guides as dashed lines over their windows, each labelled band once.
fn draw_guides<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    guides: &[Guide],
) -> Result<(), DrawError> {
    let style = GUIDE_COLOR.stroke_width(1);
    for g in guides {
        let series = chart.draw_series(DashedLineSeries::new(
            vec![(g.from_s, g.value), (g.to_s, g.value)],
            6,
            4,
            style,
        ))?;
        if !g.label.is_empty() {
            series.label(g.label.clone()).legend(swatch(style));
        }
    }
    Ok(())
}

/// How a run's line and markers look, so that compared runs can be told apart in grey too.
#[derive(Clone, Copy)]
struct RunStyle {
    color: RGBColor,
    dashed: bool,
}

/// The style of the `i`-th compared run: solid, then dashed, then solid again.
fn run_style(i: usize) -> RunStyle {
    RunStyle {
        color: color(i),
        dashed: i % 2 == 1,
    }
}

/// Draws a run's line: solid or dashed, with the legend entry `label`.
fn draw_run<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    points: Vec<(f64, f64)>,
    style: RunStyle,
    label: String,
) -> Result<(), DrawError> {
    let stroke = style.color.stroke_width(SERIES_STROKE_PX);
    if style.dashed {
        chart
            .draw_series(DashedLineSeries::new(points, 8, 5, stroke))?
            .label(label)
            .legend(swatch(stroke));
        Ok(())
    } else {
        draw_line(chart, points, stroke, label)
    }
}

/// Marker size of samples and marked steps, pixels.
const MARKER_PX: i32 = 4;

/// Draws the samples of a run: circles for the first run, squares for the second.
fn draw_samples<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    points: &[(f64, f64)],
    i: usize,
) -> Result<(), DrawError> {
    let c = color(i);
    if i % 2 == 0 {
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
    } else {
        chart.draw_series(points.iter().map(|&p| {
            EmptyElement::at(p)
                + Rectangle::new(
                    [
                        (-MARKER_PX + 1, -MARKER_PX + 1),
                        (MARKER_PX - 1, MARKER_PX - 1),
                    ],
                    c.filled(),
                )
        }))?;
    }
    Ok(())
}

/// Steps that did not solve the spec as written, by kind: the figure marks them.
fn marked_steps(trace: &ClosedLoopTrace) -> Vec<(&'static str, RGBColor, Vec<&StepRecord>)> {
    let of = |pred: fn(&StepStatus) -> bool| -> Vec<&StepRecord> {
        trace.steps.iter().filter(|s| pred(&s.status)).collect()
    };
    vec![
        (
            "softened step",
            RGBColor(230, 140, 0),
            of(|s| matches!(s, StepStatus::Softened { .. })),
        ),
        (
            "infeasible step (stopped)",
            RGBColor(200, 0, 0),
            of(|s| matches!(s, StepStatus::Infeasible)),
        ),
        (
            "solver limit",
            RGBColor(120, 0, 160),
            of(|s| matches!(s, StepStatus::SolverLimit)),
        ),
    ]
}

/// Marks the steps of [`marked_steps`] with triangles at `value(step)`, one legend entry per
/// kind that occurs (and per run when several are compared).
fn draw_marked_steps<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    trace: &ClosedLoopTrace,
    run: &str,
    run_index: usize,
    several: bool,
    value: &dyn Fn(&StepRecord) -> f64,
) -> Result<(), DrawError> {
    for (what, c, steps) in marked_steps(trace) {
        if steps.is_empty() {
            continue;
        }
        // The first run's marks are filled, a second run's hollow, so both stay visible.
        let style = if run_index == 0 {
            c.filled()
        } else {
            c.stroke_width(2)
        };
        let label = if several {
            format!("{run}: {what} ({})", steps.len())
        } else {
            format!("{what} ({})", steps.len())
        };
        chart
            .draw_series(
                steps
                    .iter()
                    .map(|s| TriangleMarker::new((s.t_s, value(s)), MARKER_PX + 2, style)),
            )?
            .label(label)
            .legend(move |(x, y)| {
                TriangleMarker::new((x + SWATCH_PX / 2, y), MARKER_PX + 2, style)
            });
    }
    Ok(())
}

/// Figs. 3-5: the output with the spec's bounds, the margin above the output's lower bound,
/// and the input with its bands.
struct OutputInputFigure<'a> {
    traces: Vec<(&'a str, &'a ClosedLoopTrace)>,
    ctx: &'a FigureContext,
    /// Which panels, top to bottom.
    panels: &'a [LoopPanel],
}

/// One panel of Figs. 3-5.
#[derive(Clone, Copy, PartialEq)]
enum LoopPanel {
    Output,
    Margin,
    Input,
}

/// Caption font size of a panel of Figs. 3-5.
const PANEL_CAPTION_SIZE: u32 = 20;

/// Margins smaller than this (in the output's unit) are drawn in thousandths of it, so that a
/// millikelvin difference between runs is visible.
const MILLI_SCALE_BELOW: f64 = 1.0;

impl OutputInputFigure<'_> {
    /// The plotted output's position in `trace` (by name; the first output otherwise).
    fn output_of(&self, trace: &ClosedLoopTrace) -> usize {
        trace.output_index(&self.ctx.output.name).unwrap_or(0)
    }

    /// The plotted input's position in `trace`.
    fn input_of(&self, trace: &ClosedLoopTrace) -> usize {
        trace.input_index(&self.ctx.input.name).unwrap_or(0)
    }

    /// The last sample time of the longest trace.
    fn t_end(&self) -> f64 {
        self.traces
            .iter()
            .filter_map(|(_, tr)| tr.times().last().copied())
            .fold(1.0, f64::max)
    }

    fn several(&self) -> bool {
        self.traces.len() > 1
    }

    fn draw_output<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawError> {
        let t_end = self.t_end();
        let guides = guides(
            &self.ctx.output_bands,
            &self.ctx.output,
            self.ctx.period_s,
            t_end,
        );
        let ys: Vec<f64> = self
            .traces
            .iter()
            .flat_map(|(_, tr)| tr.output(self.output_of(tr)))
            .chain(guides.iter().map(|g| g.value))
            .chain(self.ctx.reference)
            .collect();
        let (lo, hi) = range_of(&ys, 1.0);
        let caption = format!("output {} of {}", self.ctx.output.name, self.ctx.plant);
        let mut chart = time_chart(
            area,
            TimeAxes {
                caption: &caption,
                caption_size: PANEL_CAPTION_SIZE,
                y_desc: &self.ctx.output.axis(),
                t_end,
                y: lo..hi,
            },
        )?;
        draw_guides(&mut chart, &guides)?;
        if let Some(r) = self.ctx.reference {
            let style = REFERENCE_COLOR.stroke_width(1);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, r), (t_end, r)],
                    2,
                    4,
                    style,
                ))?
                .label(format!(
                    "cost reference {} {}",
                    num(r),
                    self.ctx.output.unit
                ))
                .legend(swatch(style));
        }
        for (i, (name, tr)) in self.traces.iter().enumerate() {
            let j = self.output_of(tr);
            let y = |s: &StepRecord| component(&s.y, j);
            let pts: Vec<(f64, f64)> = tr.steps.iter().map(|s| (s.t_s, y(s))).collect();
            draw_run(&mut chart, pts.clone(), run_style(i), name.to_string())?;
            draw_samples(&mut chart, &pts, i)?;
            draw_marked_steps(&mut chart, tr, name, i, self.several(), &y)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    }

    /// The margin `y - bound` above the output's first lower bound, over the bound's window.
    fn draw_margin<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawError> {
        let t_end = self.t_end();
        let guides = guides(
            &self.ctx.output_bands,
            &self.ctx.output,
            self.ctx.period_s,
            t_end,
        );
        let Some(bound) = guides.iter().find(|g| g.lower && !g.label.is_empty()) else {
            return Ok(());
        };
        let margins: Vec<Vec<(f64, f64)>> = self
            .traces
            .iter()
            .map(|(_, tr)| {
                let j = self.output_of(tr);
                tr.steps
                    .iter()
                    .filter(|s| s.t_s >= bound.from_s && s.t_s <= bound.to_s)
                    .map(|s| (s.t_s, component(&s.y, j) - bound.value))
                    .collect()
            })
            .collect();
        let largest = margins
            .iter()
            .flatten()
            .map(|(_, m)| m.abs())
            .fold(0.0, f64::max);
        let (scale, scale_text) = if largest < MILLI_SCALE_BELOW {
            (1e3, format!("1e-3 {}", self.ctx.output.unit))
        } else {
            (1.0, self.ctx.output.unit.clone())
        };
        let scaled: Vec<Vec<(f64, f64)>> = margins
            .iter()
            .map(|m| m.iter().map(|&(t, v)| (t, v * scale)).collect())
            .collect();
        let (lo, hi) = range_of(scaled.iter().flatten().map(|(_, v)| v).chain([&0.0]), 0.5);
        let caption = format!(
            "margin of {} above {} {} ({})",
            self.ctx.output.name,
            num(bound.value),
            self.ctx.output.unit,
            bound.label.split(':').next().unwrap_or("")
        );
        let y_desc = format!("margin [{scale_text}]");
        let mut chart = time_chart(
            area,
            TimeAxes {
                caption: &caption,
                caption_size: PANEL_CAPTION_SIZE,
                y_desc: &y_desc,
                t_end,
                y: lo..hi,
            },
        )?;
        let zero = GUIDE_COLOR.stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(bound.from_s, 0.0), (bound.to_s, 0.0)],
                6,
                4,
                zero,
            ))?
            .label("the bound (margin 0)")
            .legend(swatch(zero));
        for (i, ((name, _), pts)) in self.traces.iter().zip(scaled).enumerate() {
            draw_run(&mut chart, pts.clone(), run_style(i), name.to_string())?;
            draw_samples(&mut chart, &pts, i)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
    }

    fn draw_input<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawError> {
        let t_end = self.t_end();
        let guides = guides(
            &self.ctx.input_bands,
            &self.ctx.input,
            self.ctx.period_s,
            t_end,
        );
        let us: Vec<f64> = self
            .traces
            .iter()
            .flat_map(|(_, tr)| tr.input(self.input_of(tr)))
            .chain(guides.iter().map(|g| g.value))
            .collect();
        let (lo, hi) = range_of(&us, 2.0);
        let caption = format!("input {} of {}", self.ctx.input.name, self.ctx.plant);
        let mut chart = time_chart(
            area,
            TimeAxes {
                caption: &caption,
                caption_size: PANEL_CAPTION_SIZE,
                y_desc: &self.ctx.input.axis(),
                t_end,
                y: lo.min(-1.0)..hi.max(1.0),
            },
        )?;
        draw_guides(&mut chart, &guides)?;
        for (i, (name, tr)) in self.traces.iter().enumerate() {
            let j = self.input_of(tr);
            let u = |s: &StepRecord| component(&s.u, j);
            // The final sample's input is a plan the plant never felt: draw only applied ones.
            let applied: Vec<&StepRecord> = tr
                .steps
                .iter()
                .filter(|s| s.status != StepStatus::Planned)
                .collect();
            let t: Vec<f64> = applied.iter().map(|s| s.t_s).collect();
            let values: Vec<f64> = applied.iter().map(|s| u(s)).collect();
            draw_run(
                &mut chart,
                staircase(&t, &values, tr.period_s),
                run_style(i),
                name.to_string(),
            )?;
            draw_marked_steps(&mut chart, tr, name, i, self.several(), &u)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

impl Figure for OutputInputFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        root.fill(&WHITE)?;
        let n = u32::try_from(self.panels.len().max(1)).unwrap_or(1);
        let areas = root.split_evenly((usize::try_from(n).unwrap_or(1), 1));
        for (panel, area) in self.panels.iter().zip(&areas) {
            match panel {
                LoopPanel::Output => self.draw_output(area)?,
                LoopPanel::Margin => self.draw_margin(area)?,
                LoopPanel::Input => self.draw_input(area)?,
            }
        }
        Ok(())
    }
}

/// Writes the paper's Fig. 2 (`fig2_states`) and Fig. 3 (`fig3_output_input`: output, margin
/// above the output's bound, input) into `dir`.
pub fn write_closed_loop_figures(
    dir: &Path,
    trace: &ClosedLoopTrace,
    ctx: &FigureContext,
) -> Result<Vec<PathBuf>, PlotError> {
    let mut files = render(
        &dir.join("fig2_states"),
        SIZE,
        &StatesFigure {
            trace,
            labels: &ctx.state_labels,
            plant: &ctx.plant,
            axis: if ctx.state_unit.is_empty() {
                "state".to_owned()
            } else {
                format!("state [{}]", ctx.state_unit)
            },
        },
    )?;
    files.extend(render(
        &dir.join("fig3_output_input"),
        TALL_SIZE,
        &OutputInputFigure {
            traces: vec![("K-MPC", trace)],
            ctx,
            panels: &[LoopPanel::Output, LoopPanel::Margin, LoopPanel::Input],
        },
    )?);
    Ok(files)
}

/// Writes the paper's Figs. 4 (output, and the margin where the runs differ by millikelvin)
/// and 5 (input) of two compared runs into `dir`.
pub fn write_comparison_figures(
    dir: &Path,
    koopman: &ClosedLoopTrace,
    linear: &ClosedLoopTrace,
    ctx: &FigureContext,
) -> Result<Vec<PathBuf>, PlotError> {
    let traces = vec![("K-MPC", koopman), ("L-MPC", linear)];
    let mut files = render(
        &dir.join("fig4_compare_output"),
        TALL_SIZE,
        &OutputInputFigure {
            traces: traces.clone(),
            ctx,
            panels: &[LoopPanel::Output, LoopPanel::Margin],
        },
    )?;
    files.extend(render(
        &dir.join("fig5_compare_input"),
        SIZE,
        &OutputInputFigure {
            traces,
            ctx,
            panels: &[LoopPanel::Input],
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
    render(stem, TALL_SIZE, &PanelsFigure { panels })
}

/// The points of a zero-order-hold signal (each value held for one period), for a [`Panel`].
pub fn held(times: &[f64], values: &[f64], period_s: f64) -> Vec<(f64, f64)> {
    staircase(times, values, period_s)
}

/// The figure of a run over named signals: outputs (with `levels`, e.g. comfort limits),
/// inputs (held over each applied period) and disturbances, stacked, written to
/// `<dir>/<stem>.svg` and `.png`. `units` are those of the outputs, inputs and disturbances.
pub fn signal_figure(
    dir: &Path,
    stem: &str,
    trace: &ClosedLoopTrace,
    units: (&str, &str, &str),
    levels: &[(String, f64)],
) -> Result<Vec<PathBuf>, PlotError> {
    let lines = |names: &[String],
                 values: &dyn Fn(&StepRecord) -> &[f64]|
     -> Vec<(String, Vec<(f64, f64)>)> {
        names
            .iter()
            .enumerate()
            .map(|(j, n)| {
                let pts = trace
                    .steps
                    .iter()
                    .filter_map(|s| values(s).get(j).map(|v| (s.t_s, *v)))
                    .collect();
                (n.clone(), pts)
            })
            .collect()
    };
    let applied: Vec<&StepRecord> = trace.steps.iter().filter(|s| s.applied()).collect();
    let t: Vec<f64> = applied.iter().map(|s| s.t_s).collect();
    let inputs: Vec<(String, Vec<(f64, f64)>)> = trace
        .input_names
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let v: Vec<f64> = applied.iter().map(|s| component(&s.u, j)).collect();
            (n.clone(), held(&t, &v, trace.period_s))
        })
        .collect();
    let panels = [
        Panel {
            caption: "outputs".to_owned(),
            y_desc: format!("[{}]", units.0),
            series: lines(&trace.output_names, &|s| &s.y),
            levels: levels.to_vec(),
        },
        Panel {
            caption: "inputs (held over each period)".to_owned(),
            y_desc: format!("[{}]", units.1),
            series: inputs,
            levels: Vec::new(),
        },
        Panel {
            caption: "disturbances".to_owned(),
            y_desc: format!("[{}]", units.2),
            series: lines(&trace.disturbance_names, &|s| &s.w),
            levels: Vec::new(),
        },
    ];
    write_panels(&dir.join(stem), &panels)
}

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
