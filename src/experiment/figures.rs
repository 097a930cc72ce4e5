//! The paper's figures of a closed loop: [`ClosedLoopTrace`]s → SVG and PNG files like Figs. 2-5
//! (the output and input the spec names first, by name), and the stacked signals of any run
//! ([`signal_figure`]), drawn with [`crate::plot`]'s charts.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::trace::{ClosedLoopTrace, StepRecord, StepStatus};
use crate::plot::guides::{GUIDE_COLOR, REFERENCE_COLOR, draw_guides, num};
use crate::plot::render::{
    DrawError, Figure, MARKER_PX, PANEL_CAPTION_SIZE, SERIES_STROKE_PX, SIZE, SWATCH_PX, TALL_SIZE,
    TimeAxes, TimeChart, color, component, draw_legend, draw_line, range_of, render, staircase,
    swatch, time_chart,
};
use crate::plot::{FigureContext, Panel, PlotError, guides, held, write_panels};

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

/// Margins smaller than this (in the output's unit) are drawn in thousandths of it, so that a
/// millikelvin difference between runs is visible.
const MILLI_SCALE_BELOW: f64 = 1.0;

impl OutputInputFigure<'_> {
    /// The plotted output's position in `trace`, by name; a trace without it is not drawn
    /// (another of its outputs would be drawn under this one's name).
    fn plotted_output(&self, trace: &ClosedLoopTrace) -> Option<usize> {
        trace.output_index(&self.ctx.output.name)
    }

    /// The plotted input's position in `trace`, by name, likewise.
    fn plotted_input(&self, trace: &ClosedLoopTrace) -> Option<usize> {
        trace.input_index(&self.ctx.input.name)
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
            .filter_map(|(_, tr)| self.plotted_output(tr).map(|j| tr.output(j)))
            .flatten()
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
            let Some(j) = self.plotted_output(tr) else {
                continue;
            };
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
                // Empty for a trace without the output: the list stays aligned with `traces`.
                let Some(j) = self.plotted_output(tr) else {
                    return Vec::new();
                };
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
            .filter_map(|(_, tr)| self.plotted_input(tr).map(|j| tr.input(j)))
            .flatten()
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
            let Some(j) = self.plotted_input(tr) else {
                continue;
            };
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
