//! Whatever way a job ends, the heaters and the pump are off.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_controller::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};
use smarod_jobs::{LogChoice, TrackOptions, WeighOptions, track_on_hardware, weigh_on_hardware};

#[derive(Debug, thiserror::Error)]
#[error("link lost")]
struct Lost;

impl HardwareError for Lost {
    fn kind(&self) -> ErrorKind {
        ErrorKind::LinkLost
    }
}

/// A robot with a tracker whose link drops after `reads_left` reads.
#[derive(Debug)]
struct Flaky {
    now_s: f64,
    reads_left: usize,
    duties: [f64; 3],
    pump: bool,
}

impl Hardware for Flaky {
    type Error = Lost;
    fn read(&mut self) -> Result<Measurement, Lost> {
        if self.reads_left == 0 {
            return Err(Lost);
        }
        self.reads_left -= 1;
        Ok(Measurement {
            time_s: self.now_s,
            tensions_n: [0.6; 3],
            status: StatusFlags::default(),
            tracked_tip_m: Some([0.0, 0.0, 0.2]),
        })
    }
    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), Lost> {
        self.duties = duties;
        Ok(())
    }
    fn set_pump(&mut self, on: bool) -> Result<(), Lost> {
        self.pump = on;
        Ok(())
    }
    fn tare(&mut self) -> Result<(), Lost> {
        Ok(())
    }
    fn now_s(&self) -> f64 {
        self.now_s
    }
    fn wait_until(&mut self, time_s: f64) -> Result<(), Lost> {
        self.now_s = self.now_s.max(time_s);
        Ok(())
    }
}

fn flaky(reads_left: usize) -> Flaky {
    Flaky {
        now_s: 0.0,
        reads_left,
        duties: [0.0; 3],
        pump: true,
    }
}

#[test]
fn a_calibration_that_fails_leaves_the_outputs_off() {
    let mut hw = flaky(30);
    let options = TrackOptions {
        trajectory: "circle".into(),
        log: LogChoice::Off,
        ..TrackOptions::default()
    };
    let e = track_on_hardware(&options, &mut hw, "test", &mut Default::default()).unwrap_err();
    assert!(e.to_string().contains("link lost"), "{e}");
    assert_eq!(hw.duties, [0.0; 3]);
    assert!(!hw.pump);
}

#[test]
fn a_weighing_that_fails_leaves_the_outputs_off() {
    let mut hw = flaky(5);
    let options = WeighOptions {
        settle_s: 1.0,
        record_s: 1.0,
        ..WeighOptions::default()
    };
    let e = weigh_on_hardware(&options, &mut hw, None, None, |_, _| Ok(())).unwrap_err();
    assert!(e.to_string().contains("link lost"), "{e}");
    assert_eq!(hw.duties, [0.0; 3]);
    assert!(!hw.pump);
}
