//! Figures: [`ClosedLoopTrace`]s → SVG and PNG files like the paper's Figs. 2-5 (plotters).
//!
//! PNG text needs a font and a fresh machine has none, so the font is embedded: Ubuntu Light
//! from `epaint_default_fonts` (egui's font crate; the Ubuntu Font Licence 1.0 allows embedding
//! and redistribution), registered once with plotters' `ab_glyph` backend as `sans-serif`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::error::MpcError;
use super::trace::ClosedLoopTrace;

/// Figure size in pixels (PNG) and user units (SVG).
const SIZE: (u32, u32) = (900, 540);
/// Font family name the embedded font is registered under.
const FONT: &str = "sans-serif";

static FONT_REGISTERED: OnceLock<bool> = OnceLock::new();

fn ensure_font() -> Result<(), MpcError> {
    let ok = *FONT_REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(MpcError::Plot {
            path: "<font>".to_owned(),
            message: "the embedded font could not be loaded".to_owned(),
        })
    }
}

/// What a figure shows; drawn once per backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

fn err_string<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// Draws `fig` to `<stem>.svg` and `<stem>.png`; returns both paths.
fn render(stem: &Path, fig: &impl Figure) -> Result<Vec<PathBuf>, MpcError> {
    ensure_font()?;
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    let plot_err = |p: &Path, message: String| MpcError::Plot {
        path: p.display().to_string(),
        message,
    };
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        fig.draw(&root).map_err(|m| plot_err(&svg, m))?;
        root.present().map_err(|e| plot_err(&svg, e.to_string()))?;
    }
    {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        fig.draw(&root).map_err(|m| plot_err(&png, m))?;
        root.present().map_err(|e| plot_err(&png, e.to_string()))?;
    }
    Ok(vec![svg, png])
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

fn color(i: usize) -> RGBColor {
    PALETTE.get(i % PALETTE.len()).copied().unwrap_or(BLACK)
}

/// Paper Fig. 2: every state temperature against time.
struct StatesFigure<'a> {
    trace: &'a ClosedLoopTrace,
    labels: &'a [String],
}

impl Figure for StatesFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(err_string)?;
        let t = self.trace.times();
        let t_end = t.last().copied().unwrap_or(1.0);
        let all: Vec<f64> = self.trace.steps.iter().flat_map(|s| s.x.clone()).collect();
        let (lo, hi) = range_of(&all, 1.0);
        let mut chart = ChartBuilder::on(root)
            .caption("water temperature of each component", (FONT, 22))
            .margin(12)
            .margin_right(36)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(err_string)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("temperature [degC]")
            .label_style((FONT, 14))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(err_string)?;
        let n = self.trace.state_names.len();
        for j in 0..n {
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
            let c = color(j);
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(err_string)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err_string)?;
        Ok(())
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

impl OutputInputFigure<'_> {
    fn draw_output<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let t_end = self
            .traces
            .iter()
            .filter_map(|(_, tr)| tr.times().last().copied())
            .fold(1.0, f64::max);
        let ys: Vec<f64> = self
            .traces
            .iter()
            .flat_map(|(_, tr)| tr.outputs())
            .chain([self.threshold])
            .collect();
        let (lo, hi) = range_of(&ys, 1.0);
        let mut chart = ChartBuilder::on(area)
            .caption("output: tank layer 3 temperature", (FONT, 20))
            .margin(12)
            .margin_right(36)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(err_string)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("y [degC]")
            .label_style((FONT, 14))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(err_string)?;
        let th = self.threshold;
        chart
            .draw_series(LineSeries::new(
                vec![(0.0, th), (t_end, th)],
                BLACK.stroke_width(1),
            ))
            .map_err(err_string)?
            .label(format!("{th} degC"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        let ts = self.t_start_s;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(ts, lo), (ts, hi)],
                6,
                4,
                RED.stroke_width(1),
            ))
            .map_err(err_string)?
            .label(format!("{ts} s"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED));
        for (i, (name, tr)) in self.traces.iter().enumerate() {
            let c = color(i);
            let pts: Vec<(f64, f64)> = tr.steps.iter().map(|s| (s.t_s, s.y)).collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(err_string)?
                .label(name.to_string())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                .map_err(err_string)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err_string)?;
        Ok(())
    }

    fn draw_input<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let t_end = self
            .traces
            .iter()
            .filter_map(|(_, tr)| tr.times().last().copied())
            .fold(1.0, f64::max);
        let us: Vec<f64> = self.traces.iter().flat_map(|(_, tr)| tr.inputs()).collect();
        let (_, hi) = range_of(&us, 2.0);
        let mut chart = ChartBuilder::on(area)
            .caption("input: heat-pump power", (FONT, 20))
            .margin(12)
            .margin_right(36)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..t_end, -1.0..hi.max(1.0))
            .map_err(err_string)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("u [kW]")
            .label_style((FONT, 14))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(err_string)?;
        for (i, (name, tr)) in self.traces.iter().enumerate() {
            let c = color(i);
            // The final sample's input is a plan the plant never felt: draw only applied ones.
            let applied: Vec<&super::trace::StepRecord> = tr
                .steps
                .iter()
                .filter(|s| s.status != super::trace::StepStatus::Planned)
                .collect();
            let t: Vec<f64> = applied.iter().map(|s| s.t_s).collect();
            let u: Vec<f64> = applied.iter().map(|s| s.u).collect();
            chart
                .draw_series(LineSeries::new(
                    staircase(&t, &u, tr.period_s),
                    c.stroke_width(2),
                ))
                .map_err(err_string)?
                .label(name.to_string())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err_string)?;
        Ok(())
    }
}

impl Figure for OutputInputFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(err_string)?;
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
) -> Result<Vec<PathBuf>, MpcError> {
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
) -> Result<Vec<PathBuf>, MpcError> {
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
