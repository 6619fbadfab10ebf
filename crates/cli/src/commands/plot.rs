//! `smarod plot run.mcap -o run.svg`: the tip in XY (reference, true, estimated), the tip error
//! over time and the tensions over time, from a run log. The XY and error panels leave out the
//! lead-in (the reference holding the first point while the robot gets there), as the metrics
//! do; the tensions panel shows the whole run. A run whose load changed or was estimated
//! online (`/load/true`, or `/load/estimate` with a 1σ) gets a fourth panel, the load used
//! against the plant's; stretches whose reference was out of reach at the load used
//! (`/reference/unreachable`) are shaded on the error and load panels.

use super::common::{emit, say, warn_if_cut};
use crate::error::{CliError, CliResult};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use smarod_controller::log::{LogData, TipMsg, read_log};
use std::path::{Path, PathBuf};

/// Plot a run log as SVG.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The run log (MCAP) written by `smarod track --log`.
    pub log: PathBuf,
    /// Output SVG file [default: the log's name with .svg].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print one JSON object instead of a line of text.
    #[arg(long)]
    pub json: bool,
}

const REFERENCE: RGBColor = RGBColor(40, 40, 40);
const TRUE_TIP: RGBColor = RGBColor(214, 39, 40);
const ESTIMATED: RGBColor = RGBColor(31, 119, 180);
const SPRINGS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
];

/// Runs `smarod plot`.
pub fn run(args: Args) -> CliResult {
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| args.log.with_extension("svg"));
    crate::args::check_output("-o", &output)?;
    let data = read_log(&args.log).map_err(|e| CliError::BadInput(e.to_string()))?;
    warn_if_cut(&args.log, &data);
    if data.reference.is_empty() {
        return Err(CliError::BadInput(format!(
            "'{}' holds no tracking cycles (no /tip/reference messages)",
            args.log.display()
        )));
    }
    draw(&data, &output)
        .map_err(|e| CliError::Runtime(format!("cannot draw '{}': {e}", output.display())))?;
    if args.json {
        let v = serde_json::json!({
            "svg": output.display().to_string(),
            "cycles": data.reference.len(),
            "tracking_from_s": tracking_start_s(&data),
            "plant_time_s": data.reference.last().map_or(0.0, |m| m.time_s),
            "complete": data.complete,
            "damage": data.damage,
            "load_panel": has_load_panel(&data),
            "unreachable_stretches": data.unreachable.len(),
        });
        emit(&v.to_string())?;
    } else {
        say!(
            "wrote {} ({} cycles, {:.1} s of plant time{})",
            output.display(),
            data.reference.len(),
            data.reference.last().map_or(0.0, |m| m.time_s),
            if data.damage.is_some() {
                ", log damaged"
            } else if data.complete {
                ""
            } else {
                ", log cut short"
            }
        );
    }
    Ok(())
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// A panel's chart on `f64` axes.
type Panel<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The time axis' label.
const TIME: &str = "plant time (s)";

/// A panel: its caption, the two axes (range and label) and the mesh drawn.
fn panel<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    (x, x_desc): (std::ops::Range<f64>, &str),
    (y, y_desc): (std::ops::Range<f64>, &str),
) -> Result<Panel<'a, DB>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()?;
    Ok(chart)
}

/// The legend's mark of a series: a short line in its colour.
fn legend_mark(color: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
}

/// Draws a chart's legend box.
fn legend_box<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    Ok(())
}

/// Draws the three panels into `output`.
pub fn draw(data: &LogData, output: &Path) -> DrawResult {
    let root = SVGBackend::new(output, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(560);
    let (xy_area, error_area) = top.split_horizontally(620);
    draw_xy(data, &xy_area)?;
    draw_error(data, &error_area)?;
    if has_load_panel(data) {
        let (tensions, load) = bottom.split_horizontally(820);
        draw_tensions(data, &tensions)?;
        draw_load(data, &load)?;
    } else {
        draw_tensions(data, &bottom)?;
    }
    root.present()?;
    Ok(())
}

/// Plant time at which tracking starts: the first reference cycle after the lead-in.
pub fn tracking_start_s(data: &LogData) -> f64 {
    data.reference
        .iter()
        .find(|m| !m.lead_in)
        .map_or(0.0, |m| m.time_s)
}

fn xy_mm(msgs: &[TipMsg], from_s: f64) -> Vec<(f64, f64)> {
    msgs.iter()
        .filter(|m| m.time_s >= from_s)
        .map(|m| (m.position_m[0] * 1e3, m.position_m[1] * 1e3))
        .collect()
}

fn bounds(series: &[&[(f64, f64)]]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &(a, b) in s.iter() {
            if a.is_finite() && b.is_finite() {
                x = (x.0.min(a), x.1.max(a));
                y = (y.0.min(b), y.1.max(b));
            }
        }
    }
    if !x.0.is_finite() {
        return ((-1.0, 1.0), (-1.0, 1.0));
    }
    (pad(x), pad(y))
}

fn pad((lo, hi): (f64, f64)) -> (f64, f64) {
    let span = (hi - lo).max(1e-6);
    (lo - 0.05 * span, hi + 0.05 * span)
}

fn draw_xy<DB: DrawingBackend>(
    data: &LogData,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let from_s = tracking_start_s(data);
    let reference = xy_mm(&data.reference, from_s);
    let estimated = xy_mm(&data.estimated, from_s);
    let true_tip = xy_mm(&data.true_tip, from_s);
    let ((x0, x1), (y0, y1)) = bounds(&[&reference, &estimated, &true_tip]);
    // Equal scales on both axes.
    let half = ((x1 - x0).max(y1 - y0)) / 2.0;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut chart = panel(
        area,
        "Tip in XY (base frame)",
        (cx - half..cx + half, "x (mm)"),
        (cy - half..cy + half, "y (mm)"),
    )?;
    chart
        .draw_series(LineSeries::new(reference, REFERENCE.stroke_width(2)))?
        .label("reference")
        .legend(legend_mark(REFERENCE));
    if !true_tip.is_empty() {
        chart
            .draw_series(LineSeries::new(true_tip, TRUE_TIP.stroke_width(1)))?
            .label("true tip")
            .legend(legend_mark(TRUE_TIP));
    }
    chart
        .draw_series(LineSeries::new(estimated, ESTIMATED.stroke_width(1)))?
        .label("estimated tip (FK of tensions)")
        .legend(legend_mark(ESTIMATED));
    legend_box(&mut chart)
}

fn error_series(msgs: &[TipMsg], from_s: f64) -> Vec<(f64, f64)> {
    msgs.iter()
        .filter(|m| m.time_s >= from_s)
        .filter_map(|m| m.error_m.map(|e| (m.time_s, e * 1e3)))
        .collect()
}

fn draw_error<DB: DrawingBackend>(
    data: &LogData,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let from_s = tracking_start_s(data);
    let estimated = error_series(&data.estimated, from_s);
    let true_tip = error_series(&data.true_tip, from_s);
    let t1 = data
        .reference
        .last()
        .map_or(1.0, |m| m.time_s)
        .max(from_s + 1e-3);
    let e1 = estimated
        .iter()
        .chain(&true_tip)
        .map(|p| p.1)
        .fold(0.0, f64::max)
        .max(1e-3)
        * 1.05;
    let mut chart = panel(
        area,
        "Tip error (after the lead-in)",
        (from_s..t1, TIME),
        (0.0..e1, "error (mm)"),
    )?;
    if !true_tip.is_empty() {
        chart
            .draw_series(LineSeries::new(true_tip, TRUE_TIP.stroke_width(1)))?
            .label("true tip")
            .legend(legend_mark(TRUE_TIP));
    }
    shade_unreachable(data, &mut chart, e1)?;
    chart
        .draw_series(LineSeries::new(estimated, ESTIMATED.stroke_width(1)))?
        .label("estimated tip")
        .legend(legend_mark(ESTIMATED));
    legend_box(&mut chart)
}

const OUT_OF_REACH: RGBColor = RGBColor(255, 200, 200);

/// Shades each stretch out of reach from 0 to `top` (labelled once).
fn shade_unreachable<'a, DB: DrawingBackend + 'a>(
    data: &LogData,
    chart: &mut Panel<'a, DB>,
    top: f64,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    if data.unreachable.is_empty() {
        return Ok(());
    }
    let dt = data
        .reference
        .get(1)
        .zip(data.reference.first())
        .map_or(0.01, |(b, a)| b.time_s - a.time_s);
    chart
        .draw_series(data.unreachable.iter().map(|u| {
            Rectangle::new(
                [(u.start_s, 0.0), (u.end_s + dt, top)],
                OUT_OF_REACH.filled(),
            )
        }))?
        .label("out of reach")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], OUT_OF_REACH.filled()));
    Ok(())
}

/// A run whose load changed on the plant or was estimated online.
fn has_load_panel(data: &LogData) -> bool {
    !data.true_load.is_empty() || data.load.iter().any(|m| m.sigma_kg.is_some())
}

/// The load the loop used (with its 2σ band when estimated online) and the plant's, g.
fn draw_load<DB: DrawingBackend>(
    data: &LogData,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let g = |m: &smarod_controller::log::LoadMsg| (m.time_s, m.load_kg * 1e3);
    let used: Vec<(f64, f64)> = data.load.iter().map(g).collect();
    let truth: Vec<(f64, f64)> = data.true_load.iter().map(g).collect();
    let band = |sign: f64| -> Vec<(f64, f64)> {
        data.load
            .iter()
            .filter_map(|m| {
                m.sigma_kg
                    .map(|s| (m.time_s, (m.load_kg + sign * 2.0 * s) * 1e3))
            })
            .collect()
    };
    let (upper, lower) = (band(1.0), band(-1.0));
    let t1 = data.reference.last().map_or(1.0, |m| m.time_s).max(1e-3);
    let top = used
        .iter()
        .chain(&truth)
        .chain(&upper)
        .map(|p| p.1)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1.0)
        * 1.1;
    let mut chart = panel(area, "Load", (0.0..t1, TIME), (0.0..top, "load (g)"))?;
    shade_unreachable(data, &mut chart, top)?;
    if !truth.is_empty() {
        chart
            .draw_series(LineSeries::new(truth, TRUE_TIP.stroke_width(2)))?
            .label("plant")
            .legend(legend_mark(TRUE_TIP));
    }
    for b in [upper, lower] {
        if !b.is_empty() {
            chart.draw_series(DashedLineSeries::new(b, 4, 4, ESTIMATED.stroke_width(1)))?;
        }
    }
    chart
        .draw_series(LineSeries::new(used, ESTIMATED.stroke_width(1)))?
        .label("used (dashed: 2σ)")
        .legend(legend_mark(ESTIMATED));
    legend_box(&mut chart)
}

fn draw_tensions<DB: DrawingBackend>(
    data: &LogData,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let t1 = data.reference.last().map_or(1.0, |m| m.time_s).max(1e-3);
    let top = data
        .desired
        .iter()
        .flat_map(|m| m.tension_n)
        .chain(data.measured.iter().flat_map(|m| m.tension_n))
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(0.1)
        * 1.05;
    let mut chart = panel(
        area,
        "Tensions (solid: measured, dashed: desired)",
        (0.0..t1, TIME),
        (0.0..top, "tension (N)"),
    )?;
    for (i, color) in SPRINGS.iter().enumerate() {
        let measured: Vec<(f64, f64)> = data
            .measured
            .iter()
            .map(|m| (m.time_s, m.tension_n[i]))
            .collect();
        let desired: Vec<(f64, f64)> = data
            .desired
            .iter()
            .map(|m| (m.time_s, m.tension_n[i]))
            .collect();
        chart
            .draw_series(LineSeries::new(measured, color.stroke_width(1)))?
            .label(format!("spring {}", i + 1))
            .legend(legend_mark(*color));
        chart.draw_series(DashedLineSeries::new(desired, 6, 4, color.stroke_width(1)))?;
    }
    legend_box(&mut chart)
}
