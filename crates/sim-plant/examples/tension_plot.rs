//! Plots one tension-tracking run (paper Figure 7A conditions: f = 1/27.6 Hz, 200 s, seed 0)
//! as an SVG: desired and measured tension for RBF-SMC and PID, and their errors.
//!
//! `cargo run --release -p smarod-sim-plant --example tension_plot -- docs/img/tension-track.svg`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use plotters::prelude::*;
use smarod_controller::tension::{
    Pid, PidConfig, RbfSmc, RbfSmcConfig, TensionController, TensionTrackConfig,
    TensionTrackResult, run_tension_track,
};
use smarod_sim_plant::{PlantConfig, SimPlant};

fn run(controller: &mut dyn TensionController, period_s: f64) -> TensionTrackResult {
    let mut plant = SimPlant::new(PlantConfig::default(), 0).unwrap();
    let cfg = TensionTrackConfig {
        freq_hz: 1.0 / period_s,
        ..TensionTrackConfig::default()
    };
    run_tension_track(&mut plant, controller, &cfg).unwrap()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "docs/img/tension-track.svg".to_string());
    let period = 27.6;
    let rbf = run(&mut RbfSmc::new(RbfSmcConfig::default())?, period);
    let pid = run(&mut Pid::new(PidConfig::default())?, period);
    let root = SVGBackend::new(&path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(400);
    let scored = |r: &TensionTrackResult| {
        r.samples
            .iter()
            .filter(|s| s.time_s >= 0.0)
            .step_by(5)
            .copied()
            .collect::<Vec<_>>()
    };
    let (rs, ps) = (scored(&rbf), scored(&pid));
    let mut chart = ChartBuilder::on(&top)
        .caption(
            format!(
                "Tension tracking 1.5 + sin(2 pi t / {period} s) N, simulated plant (seed 0): \
                 RBF-SMC max/mean {:.2}/{:.2} N, PID {:.2}/{:.2} N",
                rbf.max_error_n, rbf.mean_error_n, pid.max_error_n, pid.mean_error_n
            ),
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..200.0, 0.0..3.0)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("tension (N)")
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            rs.iter().map(|s| (s.time_s, s.desired_n)),
            BLACK.stroke_width(2),
        ))?
        .label("desired")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series(LineSeries::new(
            rs.iter().map(|s| (s.time_s, s.measured_n)),
            BLUE,
        ))?
        .label("RBF-SMC (load cell)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .draw_series(LineSeries::new(
            ps.iter().map(|s| (s.time_s, s.measured_n)),
            RED.mix(0.7),
        ))?
        .label("PID (load cell)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    let mut err = ChartBuilder::on(&bottom)
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..200.0, -0.8..0.8)?;
    err.configure_mesh()
        .x_desc("time (s)")
        .y_desc("error (N)")
        .draw()?;
    err.draw_series(LineSeries::new(
        rs.iter().map(|s| (s.time_s, s.measured_n - s.desired_n)),
        BLUE,
    ))?;
    err.draw_series(LineSeries::new(
        ps.iter().map(|s| (s.time_s, s.measured_n - s.desired_n)),
        RED.mix(0.7),
    ))?;
    root.present()?;
    println!("wrote {path}");
    Ok(())
}
