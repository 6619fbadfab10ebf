#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
//!
//! Each backend brings its own error type, and the control loop reasons about
//! [`HardwareError::kind`].

use core::fmt;

/// What went wrong, in terms the control loop can act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The hardware did not answer in time.
    Timeout,
    /// The link to the hardware is gone (port closed, device unplugged).
    LinkLost,
    /// A sensor reports a fault (load cell not ready, reading saturated).
    SensorFault,
    /// A command or reading is outside its allowed range (a duty outside [0, 1], NaN).
    OutOfRange,
    /// A supervisor saw a fault (a firmware flag, a broken part) and switched every output
    /// off: the run ends with the fault as its reason.
    Fault,
    /// Anything else.
    Other,
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::LinkLost => "link lost",
            ErrorKind::SensorFault => "sensor fault",
            ErrorKind::OutOfRange => "out of range",
            ErrorKind::Fault => "fault",
            ErrorKind::Other => "other",
        };
        f.write_str(s)
    }
}

/// The error type of a [`Hardware`] backend.
pub trait HardwareError: std::error::Error + Send + Sync + 'static {
    /// The kind of this error.
    fn kind(&self) -> ErrorKind;
}

/// Status flags reported with every measurement (the firmware's telemetry flags; the simulator
/// sets the same bits).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
pub struct StatusFlags(pub u16);

impl StatusFlags {
    /// The command watchdog cut every output because the host went silent.
    pub const WATCHDOG_TRIPPED: u16 = 1 << 0;
    /// A spring hit its maximum continuous heating time and was switched off.
    pub const HEAT_LIMIT: u16 = 1 << 1;
    /// A load cell did not deliver a reading.
    pub const SENSOR_FAULT: u16 = 1 << 2;
    /// The hardware missed a cycle.
    pub const OVERRUN: u16 = 1 << 3;
    /// A requested duty was above the duty cap and was limited.
    pub const DUTY_CAPPED: u16 = 1 << 4;

    /// Channel 1 is the faulty one (bits 12–14, one per channel): the load cell when
    /// [`SENSOR_FAULT`](Self::SENSOR_FAULT) is set, the spring when
    /// [`HEAT_LIMIT`](Self::HEAT_LIMIT) is. The firmware reports the same mask in its
    /// telemetry's `channel_faults`; the simulator sets the same bits.
    pub const CHANNEL_FAULT_1: u16 = 1 << 12;
    /// Channel 2 is the faulty one (see [`CHANNEL_FAULT_1`](Self::CHANNEL_FAULT_1)).
    pub const CHANNEL_FAULT_2: u16 = 1 << 13;
    /// Channel 3 is the faulty one (see [`CHANNEL_FAULT_1`](Self::CHANNEL_FAULT_1)).
    pub const CHANNEL_FAULT_3: u16 = 1 << 14;

    /// True when every bit of `flag` is set.
    pub fn contains(self, flag: u16) -> bool {
        self.0 & flag == flag
    }

    /// The channel-fault bit of channel `index` (0, 1, 2); 0 for any other index.
    pub fn channel_bit(index: usize) -> u16 {
        match index {
            0 => Self::CHANNEL_FAULT_1,
            1 => Self::CHANNEL_FAULT_2,
            2 => Self::CHANNEL_FAULT_3,
            _ => 0,
        }
    }

    /// Which channels (0, 1, 2) are marked faulty.
    pub fn faulty_channels(self) -> [bool; 3] {
        [0, 1, 2].map(|i| self.0 & Self::channel_bit(i) != 0)
    }
}

/// One reading of the robot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Measurement {
    /// Monotonic timestamp of the reading, seconds since the backend started.
    pub time_s: f64,
    /// Load-cell tensions of springs 1, 2, 3 in newtons.
    pub tensions_n: [f64; 3],
    /// Status flags.
    pub status: StatusFlags,
    /// Tip position in the base frame, metres, from an external tracker, when there is one
    /// (the simulator can provide it; the real robot usually cannot).
    pub tracked_tip_m: Option<[f64; 3]>,
}

/// A tendon-driven SMA robot: three PWM heating channels, three load cells, a pump.
///
/// The control loop runs at a fixed rate through [`Hardware::wait_until`]: the real robot
/// sleeps, the simulator advances its clock. One code path for both.
pub trait Hardware {
    /// The backend's error type.
    type Error: HardwareError;

    /// Reads the latest measurement.
    fn read(&mut self) -> Result<Measurement, Self::Error>;

    /// Applies three PWM duties, each in [0, 1]. A duty outside [0, 1] or a NaN is refused
    /// with an [`ErrorKind::OutOfRange`] error, never clamped silently.
    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), Self::Error>;

    /// Switches the suction pump.
    fn set_pump(&mut self, on: bool) -> Result<(), Self::Error>;

    /// Tares the three load cells (the current reading becomes zero).
    fn tare(&mut self) -> Result<(), Self::Error>;

    /// The backend's monotonic clock, seconds.
    fn now_s(&self) -> f64;

    /// Returns when the backend's clock has reached `time_s` (sleeps on the robot, advances
    /// the simulation in the simulator). A time in the past returns at once.
    fn wait_until(&mut self, time_s: f64) -> Result<(), Self::Error>;

    /// True when the robot has a fan that cools the springs ([`Hardware::set_fan`]). Default:
    /// none.
    fn has_fan(&self) -> bool {
        false
    }

    /// Sets the fan's PWM duty in [0, 1] (out of range or NaN: an [`ErrorKind::OutOfRange`]
    /// error). Only for a robot with [`Hardware::has_fan`]; the default, for a robot without
    /// one, accepts 0 (off, which it is) and does nothing, so callers ask `has_fan` first.
    fn set_fan(&mut self, duty: f64) -> Result<(), Self::Error> {
        let _ = duty;
        Ok(())
    }

    /// Switches every output off: zero duty on all springs, pump off, the fan (if any) off
    /// (it only speeds up cooling: nothing gets hotter without it).
    fn outputs_off(&mut self) -> Result<(), Self::Error> {
        self.set_duties([0.0; 3])?;
        if self.has_fan() {
            self.set_fan(0.0)?;
        }
        self.set_pump(false)
    }

    /// [`Hardware::wait_until`] that shows `watch` a reading (tensions and flags; the tracker
    /// may be left out) about every [`WATCH_PERIOD_S`] on the way; a `watch` that returns
    /// `false` ends the wait there. A supervisor waits this way, so a long wait (a weighing's
    /// hour of warm-up) still sees a fault within a cycle. The default waits in steps of
    /// [`WATCH_PERIOD_S`] and reads after each; the simulator shows every integration step
    /// without changing its own stepping or its random numbers.
    fn wait_watching(
        &mut self,
        time_s: f64,
        watch: &mut dyn FnMut(&Measurement) -> bool,
    ) -> Result<(), Self::Error> {
        loop {
            let now = self.now_s();
            // A NaN time goes to `wait_until`, which refuses it.
            if now >= time_s || time_s.is_nan() {
                return self.wait_until(time_s);
            }
            self.wait_until((now + WATCH_PERIOD_S).min(time_s))?;
            let m = self.read()?;
            let later = self.now_s();
            // Done at the time, on a stop by `watch`, or when the backend's clock stays put
            // (it counts the time as reached).
            if !watch(&m) || later >= time_s || later <= now {
                return Ok(());
            }
        }
    }
}

/// How often [`Hardware::wait_watching`] shows a reading by default, s (the control rate).
pub const WATCH_PERIOD_S: f64 = 0.02;

/// A borrowed hardware is a hardware: wrappers (a supervisor, a stop guard) can hold
/// `&mut H` and the caller keeps its robot.
impl<H: Hardware + ?Sized> Hardware for &mut H {
    type Error = H::Error;

    fn read(&mut self) -> Result<Measurement, Self::Error> {
        (**self).read()
    }

    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), Self::Error> {
        (**self).set_duties(duties)
    }

    fn set_pump(&mut self, on: bool) -> Result<(), Self::Error> {
        (**self).set_pump(on)
    }

    fn tare(&mut self) -> Result<(), Self::Error> {
        (**self).tare()
    }

    fn has_fan(&self) -> bool {
        (**self).has_fan()
    }

    fn set_fan(&mut self, duty: f64) -> Result<(), Self::Error> {
        (**self).set_fan(duty)
    }

    fn now_s(&self) -> f64 {
        (**self).now_s()
    }

    fn wait_until(&mut self, time_s: f64) -> Result<(), Self::Error> {
        (**self).wait_until(time_s)
    }

    fn outputs_off(&mut self) -> Result<(), Self::Error> {
        (**self).outputs_off()
    }

    fn wait_watching(
        &mut self,
        time_s: f64,
        watch: &mut dyn FnMut(&Measurement) -> bool,
    ) -> Result<(), Self::Error> {
        (**self).wait_watching(time_s, watch)
    }
}
