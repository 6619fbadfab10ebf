//! The search for the weighing pose's bend tension ([`find_bend`]) on a double whose spring 1
//! has a play-type hysteresis: its state follows the duty with a dead band, so a duty reached
//! cooling reads more tension than the same duty reached heating, as an SMA spring does. The
//! search must end within its tolerance on the heating curve, report a target past the
//! highest duty or below the unheated bend as such, and refuse bad settings before anything
//! moves.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_controller::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};
use smarod_estimation::routine::{BendError, BendSearch, BendTarget, bend_tension_n, find_bend};

#[derive(Debug, thiserror::Error)]
#[error("double: {0}")]
struct DoubleError(String);

impl HardwareError for DoubleError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// Half the dead band of spring 1's state, in duty.
const PLAY: f64 = 0.04;
/// Thermal lag of the tensions, s.
const TAU_S: f64 = 3.0;

struct Double {
    duties: [f64; 3],
    /// Spring 1's state: follows the duty within ±PLAY.
    state: f64,
    time_s: f64,
    tensions_n: [f64; 3],
    /// Spring 1's tension at a state (the heating curve shifted by the play).
    curve: fn(f64) -> f64,
    /// Bend tension with spring 1 unheated, N.
    unheated_bend_n: f64,
    fail_at_s: Option<f64>,
    outputs_off: bool,
}

impl Double {
    fn new(curve: fn(f64) -> f64) -> Self {
        Double {
            duties: [0.0; 3],
            state: 0.0,
            time_s: 0.0,
            tensions_n: [0.5; 3],
            curve,
            unheated_bend_n: 0.0,
            fail_at_s: None,
            outputs_off: false,
        }
    }

    fn settled_n(&self) -> [f64; 3] {
        [
            0.5 + self.unheated_bend_n + (self.curve)(self.state),
            0.5,
            0.5,
        ]
    }

    /// What spring 1 reads settled at `duty` reached from below.
    fn heating_bend_n(&self, duty: f64) -> f64 {
        self.unheated_bend_n + (self.curve)(duty - PLAY)
    }
}

impl Hardware for Double {
    type Error = DoubleError;
    fn read(&mut self) -> Result<Measurement, DoubleError> {
        Ok(Measurement {
            time_s: self.time_s,
            tensions_n: self.tensions_n,
            status: StatusFlags::default(),
            tracked_tip_m: None,
        })
    }
    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), DoubleError> {
        self.duties = duties;
        let d = duties[0];
        if d > self.state + PLAY {
            self.state = d - PLAY;
        } else if d < self.state - PLAY {
            self.state = d + PLAY;
        }
        Ok(())
    }
    fn set_pump(&mut self, _on: bool) -> Result<(), DoubleError> {
        Ok(())
    }
    fn tare(&mut self) -> Result<(), DoubleError> {
        Ok(())
    }
    fn outputs_off(&mut self) -> Result<(), DoubleError> {
        self.outputs_off = true;
        self.set_duties([0.0; 3])
    }
    fn now_s(&self) -> f64 {
        self.time_s
    }
    fn wait_until(&mut self, time_s: f64) -> Result<(), DoubleError> {
        if self.fail_at_s.is_some_and(|at| time_s >= at) {
            return Err(DoubleError("the line went quiet".into()));
        }
        if time_s > self.time_s {
            let a = (-(time_s - self.time_s) / TAU_S).exp();
            let target = self.settled_n();
            for (f, t) in self.tensions_n.iter_mut().zip(target) {
                *f = t + (*f - t) * a;
            }
            self.time_s = time_s;
        }
        Ok(())
    }
}

/// A straight heating curve: 10 N per unit duty above 0.15.
fn straight(s: f64) -> f64 {
    10.0 * (s - 0.15).max(0.0)
}

/// A curve that steepens (the secant from the first steps overshoots).
fn steepening(s: f64) -> f64 {
    60.0 * (s - 0.15).max(0.0).powi(2)
}

fn search(bend_n: f64) -> BendSearch {
    BendSearch {
        settle_s: 30.0,
        ..BendSearch::new(BendTarget {
            bend_n,
            slack_duty: 0.1,
        })
    }
}

#[test]
fn the_bend_is_reached_on_the_heating_curve() {
    for curve in [straight as fn(f64) -> f64, steepening] {
        let mut hw = Double::new(curve);
        let s = search(3.3);
        let pose = find_bend(&mut hw, &s).unwrap();
        assert!((pose.bend_n - 3.3).abs() <= s.tolerance_n, "{pose:?}");
        assert_eq!(pose.duties[1..], [0.1, 0.1]);
        // The duties are left on, and what the pose reads is the heating curve at its duty
        // (the cooling curve reads 2 × PLAY of duty more).
        assert_eq!(hw.duties, pose.duties);
        let heating = hw.heating_bend_n(pose.duties[0]);
        assert!(
            (bend_tension_n(hw.tensions_n) - heating).abs() < 0.01,
            "{pose:?}"
        );
        assert!(pose.steps.len() <= s.max_steps);
    }
}

#[test]
fn an_overshoot_is_approached_again_from_below_after_cooling() {
    // The steepening curve: 0.3 → 0.4 read 0.0 → 1.35 N, the secant's 0.8 step lands past
    // 3.3 N; the search cools spring 1 and heats to the interpolation.
    let mut hw = Double::new(steepening);
    let pose = find_bend(&mut hw, &search(3.3)).unwrap();
    let over = pose
        .steps
        .iter()
        .position(|s| s.bend_n > 3.3 + 0.05)
        .expect("an overshoot on this curve");
    // Every step after the overshoot that reads below the target is on the heating curve.
    for s in &pose.steps[over + 1..] {
        assert!(
            (s.bend_n - hw.heating_bend_n(s.duty)).abs() < 0.01,
            "{s:?} in {pose:?}"
        );
    }
}

#[test]
fn a_bend_past_the_highest_duty_is_reported_with_what_it_reached() {
    let mut hw = Double::new(straight);
    let err = find_bend(&mut hw, &search(15.0)).unwrap_err();
    match &err {
        BendError::Unreachable {
            max_duty, bend_n, ..
        } => {
            assert_eq!(*max_duty, 0.8);
            assert!((bend_n - hw.heating_bend_n(0.8)).abs() < 0.01, "{err}");
        }
        e => panic!("{e}"),
    }
    assert!(err.to_string().contains("short of the 15.000 N"), "{err}");
}

#[test]
fn a_robot_bent_past_the_target_unheated_is_reported() {
    let mut hw = Double::new(straight);
    hw.unheated_bend_n = 2.0;
    let err = find_bend(&mut hw, &search(1.0)).unwrap_err();
    assert!(matches!(err, BendError::TooBent { .. }), "{err}");
    assert!(err.to_string().contains("with spring 1 off"), "{err}");
}

#[test]
fn bad_settings_are_refused_before_anything_moves() {
    for (s, name) in [
        (search(f64::NAN), "bend_n"),
        (search(-1.0), "bend_n"),
        (
            BendSearch {
                max_duty: 1.5,
                ..search(3.3)
            },
            "max_duty",
        ),
        (
            BendSearch {
                max_steps: 0,
                ..search(3.3)
            },
            "max_steps",
        ),
    ] {
        let mut hw = Double::new(straight);
        let err = find_bend(&mut hw, &s).unwrap_err();
        assert!(
            matches!(err, BendError::InvalidSetting { name: n, .. } if n == name),
            "{err}"
        );
        assert_eq!(hw.duties, [0.0; 3]);
        assert_eq!(hw.time_s, 0.0);
    }
}

#[test]
fn a_hardware_error_switches_the_outputs_off() {
    let mut hw = Double::new(straight);
    hw.fail_at_s = Some(40.0);
    let err = find_bend(&mut hw, &search(3.3)).unwrap_err();
    assert!(matches!(err, BendError::Hardware(_)), "{err}");
    assert!(hw.outputs_off);
    assert_eq!(hw.duties, [0.0; 3]);
}
