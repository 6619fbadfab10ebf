//! The tracking loop on a small, honest test double: three first-order tension plants
//! (T' = (gain · duty − T) / τ, integrated exactly between cycles) and, for the "true" tip,
//! the forward kinematics of the plant's tensions on a rod 5 % stiffer than the controller's
//! model, so the estimated and the true tip differ as they do on the real robot.
#![allow(clippy::unwrap_used, clippy::panic)] // tests may unwrap (STANDARDS.md), helpers included

use smarod_controller::log::{LogOptions, RunLog, RunStatus, read_log, topics};
use smarod_controller::track::{
    Correction, CorrectionSource, FnController, SlowDown, TensionLoop, TrackConfig, TrackError,
    Tracker,
};
use smarod_controller::trajectory::{
    Drawing, ProjectedTrajectory, ProjectionError, ProjectionOptions, Timing, project,
};
use smarod_controller::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};
use smarod_cosserat::{BACKBONE_POINTS, FkInput, Guess, Robot};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Debug, thiserror::Error)]
#[error("test plant: {0}")]
struct PlantError(ErrorKind);

impl HardwareError for PlantError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

struct FirstOrderPlant {
    time_s: f64,
    tensions_n: [f64; 3],
    duties: [f64; 3],
    tau_s: f64,
    /// Time constant while a tension falls (a spring cooling), s; `tau_s` when `None`.
    cool_tau_s: Option<f64>,
    gain_n: f64,
    true_robot: Option<Robot>,
    guess: Guess,
    fail_read_after_s: Option<f64>,
    nonzero_duties_seen: bool,
}

impl FirstOrderPlant {
    fn new() -> Self {
        let mut true_robot = Robot::paper();
        true_robot.rod.youngs_modulus_pa *= 1.05;
        Self {
            time_s: 0.0,
            tensions_n: [0.0; 3],
            duties: [0.0; 3],
            tau_s: 0.4,
            cool_tau_s: None,
            gain_n: 6.0,
            true_robot: Some(true_robot),
            guess: Guess::default(),
            fail_read_after_s: None,
            nonzero_duties_seen: false,
        }
    }
}

impl Hardware for FirstOrderPlant {
    type Error = PlantError;

    fn read(&mut self) -> Result<Measurement, PlantError> {
        if self.fail_read_after_s.is_some_and(|t| self.time_s >= t) {
            return Err(PlantError(ErrorKind::LinkLost));
        }
        let tracked_tip_m = match &self.true_robot {
            Some(robot) => Some(
                robot
                    .forward(&FkInput::new(self.tensions_n), &mut self.guess)
                    .map_err(|_| PlantError(ErrorKind::Other))?
                    .tip_position_m,
            ),
            None => None,
        };
        Ok(Measurement {
            time_s: self.time_s,
            tensions_n: self.tensions_n,
            status: StatusFlags(0),
            tracked_tip_m,
        })
    }

    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), PlantError> {
        if duties.iter().any(|d| !(0.0..=1.0).contains(d)) {
            return Err(PlantError(ErrorKind::OutOfRange));
        }
        self.nonzero_duties_seen |= duties.iter().any(|&d| d > 0.0);
        self.duties = duties;
        Ok(())
    }

    fn set_pump(&mut self, _on: bool) -> Result<(), PlantError> {
        Ok(())
    }

    fn tare(&mut self) -> Result<(), PlantError> {
        Ok(())
    }

    fn now_s(&self) -> f64 {
        self.time_s
    }

    fn wait_until(&mut self, time_s: f64) -> Result<(), PlantError> {
        let dt = time_s - self.time_s;
        if dt > 0.0 {
            for i in 0..3 {
                let target = self.gain_n * self.duties[i];
                let tau_s = match self.cool_tau_s {
                    Some(c) if target < self.tensions_n[i] => c,
                    _ => self.tau_s,
                };
                let decay = (-dt / tau_s).exp();
                self.tensions_n[i] = target + (self.tensions_n[i] - target) * decay;
            }
            self.time_s = time_s;
        }
        Ok(())
    }
}

/// Feed-forward plus PI, tuned for the double's gain and time constant.
fn pi_controller() -> impl TensionLoop {
    let mut integral = 0.0;
    FnController(move |desired: f64, measured: f64, dt: f64| {
        let e = desired - measured;
        integral = (integral + e * dt).clamp(-1.0, 1.0);
        desired / 6.0 + 0.5 * e + 1.5 * integral
    })
}

fn controllers() -> [impl TensionLoop; 3] {
    [pi_controller(), pi_controller(), pi_controller()]
}

fn projected(drawing: &Drawing, speed_m_per_s: f64) -> ProjectedTrajectory {
    let t = drawing
        .timed(&Timing {
            max_speed_m_per_s: speed_m_per_s,
            ..Timing::default()
        })
        .unwrap();
    project(&t, &Robot::paper(), &ProjectionOptions::default()).unwrap()
}

fn short_line() -> ProjectedTrajectory {
    let d = Drawing::from_csv("line", "x_mm,y_mm,t_s\n0,0,0\n5,0,1\n5,5,2.02\n").unwrap();
    projected(&d, 1e-3)
}

fn config(lead_in_s: f64) -> TrackConfig {
    TrackConfig {
        lead_in_s,
        ..TrackConfig::default()
    }
}

#[test]
fn log_of_a_short_run_holds_every_channel_with_the_right_message_count() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let robot = Robot::paper();
    let traj = short_line();
    let log = RunLog::create(
        &path,
        &serde_json::json!({"test": true}),
        LogOptions::default(),
    )
    .unwrap();
    let mut plant = FirstOrderPlant::new();
    let tracker = Tracker::new(&robot, &traj, config(0.5)).unwrap();
    // 0.5 s lead-in + 2.02 s of trajectory at 50 Hz: cycles at 0, 0.02, ..., 2.52 s.
    assert_eq!(tracker.cycles(), 127);
    let report = tracker
        .with_log(log)
        .run(&mut plant, &mut controllers())
        .unwrap();
    assert_eq!(report.status, RunStatus::Completed);
    assert_eq!(report.cycles, 127);
    assert_eq!(report.log.as_deref(), Some(path.as_path()));

    let data = read_log(&path).unwrap();
    assert!(data.complete);
    for topic in [
        topics::DESIRED_TENSIONS,
        topics::MEASURED_TENSIONS,
        topics::DUTIES,
        topics::REFERENCE_TIP,
        topics::ESTIMATED_TIP,
        topics::TRUE_TIP,
        topics::LOAD,
    ] {
        assert_eq!(data.count(topic), 127, "{topic}");
    }
    assert_eq!(data.count(topics::BACKBONE), 26); // cycles 0, 5, ..., 125
    assert_eq!(data.last_backbone_points, BACKBONE_POINTS);
    assert_eq!(data.count(topics::TIP_PATH), 3); // at 1 s, 2 s and at the end
    assert_eq!(data.count(topics::REFERENCE_PATH), 1);
    assert_eq!(data.count(topics::TF), 1);
    assert_eq!(data.metadata["outcome"]["status"], "completed");
    assert!(data.metadata["outcome"]["result"].contains("\"cycles\":127"));
    // The logged reference ends on the last point, on the workspace surface.
    let last = data.reference.last().unwrap();
    assert!((last.position_m[0] - 0.005).abs() < 1e-5 && (last.position_m[1] - 0.005).abs() < 1e-5);
    assert!(last.position_m[2] < 0.12 && last.position_m[2] > 0.11);
}

#[test]
fn stop_flag_ends_the_run_with_zero_duty_and_a_readable_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let robot = Robot::paper();
    let traj = short_line();
    let stop = Arc::new(AtomicBool::new(false));
    let mut plant = FirstOrderPlant::new();
    let log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
    let flag = stop.clone();
    let report = Tracker::new(&robot, &traj, config(0.5))
        .unwrap()
        .with_log(log)
        .with_stop(stop.clone())
        .with_progress(move |p| {
            if p.cycle == 40 {
                flag.store(true, Ordering::SeqCst);
            }
        })
        .run(&mut plant, &mut controllers())
        .unwrap();
    assert_eq!(report.status, RunStatus::Stopped);
    assert_eq!(report.cycles, 40);
    assert!(
        plant.nonzero_duties_seen,
        "the springs were heated before the stop"
    );
    assert_eq!(plant.duties, [0.0; 3]);
    let data = read_log(&path).unwrap();
    assert!(data.complete);
    assert_eq!(data.count(topics::DUTIES), 40);
    assert_eq!(data.metadata["outcome"]["status"], "stopped");
}

#[test]
fn hardware_error_mid_run_turns_outputs_off_and_finishes_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let robot = Robot::paper();
    let traj = short_line();
    let mut plant = FirstOrderPlant::new();
    plant.fail_read_after_s = Some(0.99);
    let log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
    let err = Tracker::new(&robot, &traj, config(0.5))
        .unwrap()
        .with_log(log)
        .run(&mut plant, &mut controllers())
        .unwrap_err();
    assert!(
        matches!(
            err,
            TrackError::Hardware {
                kind: ErrorKind::LinkLost,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(plant.duties, [0.0; 3]);
    let data = read_log(&path).unwrap();
    assert!(data.complete);
    assert_eq!(data.count(topics::DUTIES), 50); // cycles at 0 .. 0.98 s
    assert_eq!(data.metadata["outcome"]["status"], "error");
    assert!(data.metadata["outcome"]["result"].contains("link lost"));
}

#[test]
fn unreachable_point_is_refused_before_the_run_with_its_index_and_coordinates() {
    let d = Drawing::from_csv("far", "0,0\n10,0\n95,5\n10,0\n100,0\n").unwrap();
    let t = d.timed(&Timing::default()).unwrap();
    let err = project(&t, &Robot::paper(), &ProjectionOptions::default()).unwrap_err();
    let ProjectionError::Unreachable { points, total } = &err else {
        panic!("expected Unreachable, got {err}");
    };
    assert_eq!(*total, 5);
    let indices: Vec<usize> = points.iter().map(|p| p.index).collect();
    assert_eq!(indices, [2, 4]);
    assert!((points[0].xy_mm[0] - 95.0).abs() < 1e-9 && (points[0].xy_mm[1] - 5.0).abs() < 1e-9);
    assert!(points[0].distance_mm > 0.0);
    let message = err.to_string();
    assert!(message.contains("#2 at (95.00, 5.00) mm"), "{message}");
    assert!(message.contains("#4 at (100.00, 0.00) mm"), "{message}");
}

#[test]
fn every_builtin_drawing_projects_onto_the_workspace() {
    for name in smarod_controller::trajectory::BUILTIN_NAMES {
        let d = Drawing::builtin(name).unwrap();
        let t = d.timed(&Timing::default()).unwrap();
        let p = project(&t, &Robot::paper(), &ProjectionOptions::default());
        assert!(p.is_ok(), "{name}: {}", p.unwrap_err());
    }
}

#[test]
fn letter_t_reports_its_error_per_letter_for_both_tips() {
    let robot = Robot::paper();
    let traj = projected(&Drawing::builtin("t").unwrap(), 5e-3);
    let mut plant = FirstOrderPlant::new();
    let report = Tracker::new(&robot, &traj, config(3.0))
        .unwrap()
        .run(&mut plant, &mut controllers())
        .unwrap();
    assert_eq!(report.labels.len(), 1);
    let t = &report.labels[0];
    assert_eq!(t.label, "T");
    let tracked = t.tracked.unwrap();
    // Every point of `t` is labelled T, so the letter's numbers are the trajectory's.
    assert_eq!(t.estimated, report.estimated);
    assert!(t.estimated.samples > 100);
    // The estimate follows the controller's model; the "true" rod is 5 % stiffer, so its tip
    // lags further behind the reference than the estimated tip does.
    assert!(t.estimated.max_pct < 2.0, "{:?}", t.estimated);
    assert!(
        tracked.mean_pct > t.estimated.mean_pct,
        "{tracked:?} vs {:?}",
        t.estimated
    );
}

#[test]
fn outer_correction_on_the_tracked_tip_reduces_the_true_error() {
    let robot = Robot::paper();
    let traj = projected(&Drawing::builtin("circle").unwrap(), 4e-3);
    let run = |correction| {
        let mut plant = FirstOrderPlant::new();
        Tracker::new(
            &robot,
            &traj,
            TrackConfig {
                correction,
                ..config(5.0)
            },
        )
        .unwrap()
        .run(&mut plant, &mut controllers())
        .unwrap()
    };
    let open = run(None).tracked.unwrap();
    let closed = run(Some(Correction {
        source: CorrectionSource::Tracked,
        gain_per_s: 1.0,
        max_m: 0.01,
    }))
    .tracked
    .unwrap();
    assert!(
        closed.mean_pct < 0.7 * open.mean_pct,
        "with correction {closed:?}, without {open:?}"
    );
}

#[test]
fn tracked_correction_without_a_tracker_is_refused() {
    let robot = Robot::paper();
    let traj = short_line();
    let mut plant = FirstOrderPlant::new();
    plant.true_robot = None;
    let err = Tracker::new(
        &robot,
        &traj,
        TrackConfig {
            correction: Some(Correction {
                source: CorrectionSource::Tracked,
                gain_per_s: 1.0,
                max_m: 0.01,
            }),
            ..config(0.5)
        },
    )
    .unwrap()
    .run(&mut plant, &mut controllers())
    .unwrap_err();
    assert!(matches!(err, TrackError::NoTracker), "{err}");
    assert_eq!(plant.duties, [0.0; 3]);
}

#[test]
fn same_run_writes_the_same_log_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let robot = Robot::paper();
    let traj = short_line();
    let mut bytes = Vec::new();
    for name in ["a.mcap", "b.mcap"] {
        let path = dir.path().join(name);
        let log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
        let mut plant = FirstOrderPlant::new();
        Tracker::new(&robot, &traj, config(0.5))
            .unwrap()
            .with_log(log)
            .run(&mut plant, &mut controllers())
            .unwrap();
        bytes.push(std::fs::read(&path).unwrap());
    }
    assert_eq!(bytes[0], bytes[1]);
}

#[test]
fn bad_configuration_is_refused_with_the_value_and_the_limit() {
    let robot = Robot::paper();
    let traj = short_line();
    let err = Tracker::new(
        &robot,
        &traj,
        TrackConfig {
            rate_hz: 0.0,
            ..TrackConfig::default()
        },
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "rate (Hz) = 0 is out of range: must be in [1, 1000] Hz"
    );
}

#[derive(Debug, thiserror::Error)]
#[error("refused a measured tension of {0} N")]
struct Refusal(f64);

/// A controller that refuses to go on once a tension passes 0.3 N.
struct Picky;

impl TensionLoop for Picky {
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        _dt_s: f64,
    ) -> Result<f64, smarod_controller::track::TensionLoopError> {
        if measured_n > 0.3 {
            return Err(Box::new(Refusal(measured_n)));
        }
        Ok(desired_n / 6.0 + 0.5)
    }
}

#[test]
fn a_controller_error_ends_the_run_with_outputs_off() {
    let robot = Robot::paper();
    let traj = short_line();
    let mut plant = FirstOrderPlant::new();
    let err = Tracker::new(&robot, &traj, config(0.5))
        .unwrap()
        .run(&mut plant, &mut [Picky, Picky, Picky])
        .unwrap_err();
    let TrackError::Controller { spring, source, .. } = &err else {
        panic!("expected a controller error, got {err}");
    };
    assert!((1..=3).contains(spring));
    assert!(source.to_string().starts_with("refused a measured tension"));
    assert!(plant.nonzero_duties_seen);
    assert_eq!(plant.duties, [0.0; 3]);
}

#[test]
fn circle_with_10_g_and_square_with_20_g_project_as_in_the_paper() {
    for (name, load_kg) in [("circle", 0.010), ("square", 0.020)] {
        let t = Drawing::builtin(name)
            .unwrap()
            .timed(&Timing::default())
            .unwrap();
        let options = ProjectionOptions {
            load_kg,
            ..ProjectionOptions::default()
        };
        let p = project(&t, &Robot::paper(), &options);
        assert!(p.is_ok(), "{name} with {load_kg} kg: {}", p.unwrap_err());
        // The load costs tension: the same drawing needs more with it.
        let unloaded = project(&t, &Robot::paper(), &ProjectionOptions::default()).unwrap();
        let p = p.unwrap();
        let max = |v: &[[f64; 3]]| v.iter().flatten().copied().fold(0.0, f64::max);
        assert!(max(&p.tensions_n) > max(&unloaded.tensions_n), "{name}");
    }
}

/// The feed-forward's friction follows each tendon's path length in the IK, by the
/// estimator's Dahl law: bending toward a tendon pulls it in (the load cell must read
/// T·e^(μφ)), unbending pays it out (T·e^(−μφ)); after a slide of many slip lengths the state
/// is at the band's edge, within one slip length it is inside the band, never beyond it.
#[test]
fn friction_feed_forward_turns_with_the_tendons_path_length_not_with_a_setting() {
    use smarod_controller::track::FrictionFeedForward;
    use smarod_cosserat::{Friction, IkInput};
    let mut robot = Robot::paper();
    robot.friction = Friction::Capstan { mu: 0.1 };
    let slip_m = 1e-3;
    let mut ff = FrictionFeedForward::new(slip_m);
    let mut guess = Guess::default();
    let mut solve = |x_mm: f64| {
        let mut input = IkInput::xy(x_mm * 1e-3, 0.0);
        input.pretension_n = 0.5;
        robot.inverse(&input, &mut guess).unwrap()
    };
    // Bending toward +X pulls the tendon with the most tension there: its path shortens.
    let out: Vec<_> = (0..=40).map(|k| solve(f64::from(k))).collect();
    let t_end = out[40].tensions_n;
    let i = (0..3).fold(0, |a, b| if t_end[b] > t_end[a] { b } else { a });
    assert!(
        out[40].tendon_lengths_m[i] < out[0].tendon_lengths_m[i] - 5.0 * slip_m,
        "{:?} {:?} {:?}",
        out[0].tendon_lengths_m,
        out[40].tendon_lengths_m,
        t_end
    );
    for ik in &out {
        let d = ff.desired_n(ik);
        assert!(ff.direction().iter().all(|s| (-1.0..=1.0).contains(s)));
        assert!(d.iter().all(|t| t.is_finite()));
    }
    let last = out.last().unwrap();
    let d = ff.desired_n(last);
    assert!(ff.direction()[i] > 0.99, "{:?}", ff.direction());
    assert!((d[i] - last.tensions_n[i]).abs() < 0.01 * last.tensions_n[i]);
    // Back a little (less than a slip length of path): inside the band.
    let back = solve(39.8);
    let slid_m = back.tendon_lengths_m[i] - last.tendon_lengths_m[i];
    assert!(slid_m > 0.0 && slid_m < slip_m, "slide {slid_m}");
    ff.desired_n(&back);
    let s = ff.direction()[i];
    assert!(
        s < 0.99 && s > -0.99,
        "state {s} after a slide of {slid_m} m"
    );
    // All the way back: paying out.
    for k in (0..=39).rev() {
        ff.desired_n(&solve(f64::from(k)));
    }
    let home = solve(0.0);
    let d = ff.desired_n(&home);
    assert!(ff.direction()[i] < -0.99, "{:?}", ff.direction());
    let mu_phi = home.friction_mu * home.friction_angle_rad;
    let paying_out = home.effective_tensions_n[i] * (-mu_phi).exp();
    assert!((d[i] - paying_out).abs() <= 1e-9 + 0.01 * paying_out);
}

#[test]
fn a_lead_in_that_waits_for_the_springs_holds_until_they_have_cooled_to_the_first_point() {
    let robot = Robot::paper();
    let traj = short_line();
    let run = |settle_n| {
        // Springs hot from an earlier pose (3 N), cooling with a 2 s time constant.
        let mut plant = FirstOrderPlant::new();
        plant.tensions_n = [3.0; 3];
        plant.cool_tau_s = Some(2.0);
        let cfg = TrackConfig {
            settle_n,
            max_lead_in_s: 30.0,
            ..config(1.0)
        };
        Tracker::new(&robot, &traj, cfg)
            .unwrap()
            .run(&mut plant, &mut controllers())
            .unwrap()
    };
    let fixed = run(None);
    assert!((fixed.lead_in_s - 1.0).abs() < 1e-12, "{}", fixed.lead_in_s);
    let waited = run(Some(0.05));
    // 3 N down to ~0.5 N with τ = 2 s takes several seconds, not the configured 1 s.
    assert!(
        waited.lead_in_s > 3.0 && waited.lead_in_s < 30.0,
        "lead-in {} s",
        waited.lead_in_s
    );
    assert!(waited.settled);
    assert!(waited.plant_time_s > fixed.plant_time_s + 2.0);
    // The drawing starts on springs at their tensions, not on springs still cooling.
    assert!(
        waited.max_tension_error_n < 0.5 * fixed.max_tension_error_n,
        "waited {} N, fixed {} N",
        waited.max_tension_error_n,
        fixed.max_tension_error_n
    );
    // Never settling (a tolerance no loop meets) ends at the longest lead-in, reported.
    let mut plant = FirstOrderPlant::new();
    plant.tensions_n = [3.0; 3];
    let cfg = TrackConfig {
        settle_n: Some(1e-9),
        max_lead_in_s: 4.0,
        ..config(1.0)
    };
    let capped = Tracker::new(&robot, &traj, cfg)
        .unwrap()
        .run(&mut plant, &mut controllers())
        .unwrap();
    assert!(!capped.settled);
    assert!(
        (capped.lead_in_s - 4.0).abs() < 0.021,
        "{}",
        capped.lead_in_s
    );
}

#[test]
fn the_drawing_slows_down_while_a_spring_cannot_cool_fast_enough_and_tracks_better() {
    let robot = Robot::paper();
    let traj = projected(&Drawing::builtin("circle").unwrap(), 4e-3);
    let run = |slow_down| {
        // Springs that cool slowly: at 4 mm/s a tension lags whenever it must fall.
        let mut plant = FirstOrderPlant::new();
        plant.cool_tau_s = Some(15.0);
        let cfg = TrackConfig {
            slow_down,
            ..config(5.0)
        };
        Tracker::new(&robot, &traj, cfg)
            .unwrap()
            .run(&mut plant, &mut controllers())
            .unwrap()
    };
    let plain = run(None);
    assert_eq!(plain.slowed_down_s, 0.0);
    assert_eq!(plain.slowest_rate, 1.0);
    let slow = SlowDown {
        lag_n: 0.08,
        band_n: 0.05,
        min_rate: 0.2,
        max_lost_fraction: 0.5,
    };
    let slowed = run(Some(slow));
    let drawing_s = traj.trajectory.duration_s();
    assert!(
        slowed.slowed_down_s > 0.05 * drawing_s && slowed.slowed_down_s <= 0.5 * drawing_s + 1e-9,
        "lost {} s of a {drawing_s} s drawing",
        slowed.slowed_down_s
    );
    assert!(slowed.slowest_rate >= 0.2 && slowed.slowest_rate < 1.0);
    assert!(
        (slowed.plant_time_s - plain.plant_time_s - slowed.slowed_down_s).abs() < 0.05,
        "plant time {} vs {} + {}",
        slowed.plant_time_s,
        plain.plant_time_s,
        slowed.slowed_down_s
    );
    let (a, b) = (plain.tracked.unwrap(), slowed.tracked.unwrap());
    assert!(b.mean_pct < 0.8 * a.mean_pct, "slowed {b:?}, plain {a:?}");
}
