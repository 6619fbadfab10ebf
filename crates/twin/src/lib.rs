//! The digital twin: the real robot's whole path, closed on the simulated plant.
//!
//! [`Twin::start`] runs the firmware ELF in the simavr harness (`firmware/harness`), whose UART
//! is a pseudo-terminal ([`Twin::pty`]). A thread ticks every [`TwinConfig::tick`]: it sends
//! the plant's latest HX711 counts without their white noise to the three emulated HX711s
//! (each of which draws every conversion's own noise of the plant's `noise_counts_rms`, so a
//! late tick never repeats a reading the real converter would not) and gets back, in one line,
//! the duty measured on each spring pin (and the pump pin) since the last tick and the
//! emulator's clock; the plant then runs that window at those duties up to the emulator's
//! time. So the plant advances with the emulator's clock, the tensions the firmware samples
//! come from springs its own PWM heats, and a host on the pty (`smarod hello`, `weigh`,
//! `track --port`) runs exactly as on the robot: same HAL, protocol and firmware binary.
//!
//! Faults: the plant config's `[[faults]]` reach the firmware as they would on the robot. At
//! the onset (plant time = emulator time) a `cell-unplugged` cell's emulated HX711 stops
//! answering (`hxstall CH 1`), so the firmware itself reports SENSOR_FAULT with that channel;
//! a `cell-stall` cell keeps handing the converter the counts it had at the onset (what the
//! plant's stalled cell reports too); the spring, heater and tendon faults are the plant's
//! physics. [`TwinConfig::hangup_at_s`] pulls the USB link at a given emulator time. The twin
//! records every time the firmware's outputs (the three spring pins and the pump pin) went all
//! off or came back ([`Twin::output_edges`]), so a test measures "onset → every output off"
//! on the pins themselves.
//!
//! An operator: [`Twin::place_load_kg`] takes the operator's time in wall time before the load
//! changes, as a host at a prompt waits for Enter (the host does nothing with the link then).
//!
//! At start the twin plays the lab that calibrated its load cells once: it stores the plant's
//! host-side load-cell calibration (offset, counts per newton) in the firmware's EEPROM with
//! SET_CALIBRATION, so the firmware's tensions are the ones the pure simulation reports.
//!
//! ```no_run
//! use smarod_sim_plant::{PlantConfig, SimPlant};
//! use smarod_twin::{Twin, TwinConfig};
//!
//! let plant = SimPlant::new(PlantConfig::default(), 7)?;
//! let twin = Twin::start(plant, &TwinConfig::default())?;
//! println!("pty {}", twin.pty());
//! // ... a host talks to the pty ...
//! let status = twin.stop()?;
//! println!("{:.1} s of emulator time", status.emulator_time_s);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use smarod_hal::Hardware;
use smarod_hal_arduino::message::Calibration;
use smarod_hal_arduino::{ArduinoConfig, ArduinoError, ArduinoRobot};
use smarod_sim_plant::{FaultKind, FaultSpec, PlantError, PlantState, SimPlant};

/// How the twin runs.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinConfig {
    /// The firmware folder (`make -C DIR all harness` builds the ELF and the harness there).
    pub firmware_dir: PathBuf,
    /// Run `make` first (it does nothing when the build is up to date).
    pub build: bool,
    /// Wall time between two exchanges with the emulator.
    pub tick: Duration,
    /// Store the plant's host-side load-cell calibration in the firmware's EEPROM at start.
    pub store_calibration: bool,
    /// Pull the USB link (as [`Twin::hangup`]) once the emulator's clock reaches this, s.
    pub hangup_at_s: Option<f64>,
}

impl Default for TwinConfig {
    fn default() -> Self {
        Self {
            firmware_dir: default_firmware_dir(),
            build: true,
            tick: Duration::from_millis(10),
            store_calibration: true,
            hangup_at_s: None,
        }
    }
}

/// The repository's `firmware/` folder (where this crate was built from).
pub fn default_firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../firmware")
}

/// What can go wrong with the twin.
#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    /// The firmware or the harness did not build.
    #[error(
        "cannot build the firmware and the simavr harness (make -C {dir} all harness): {detail}; \
         scripts/install-firmware-deps installs gcc-avr, avr-libc, simavr and libsimavr-dev"
    )]
    Build {
        /// The firmware folder.
        dir: String,
        /// What make said.
        detail: String,
    },
    /// The harness could not be started or talked to.
    #[error("simavr harness {path}: {source}")]
    Io {
        /// The harness binary.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The harness answered something unexpected (or stopped).
    #[error("simavr harness: unexpected answer {answer:?} to {command:?}")]
    Harness {
        /// The command sent.
        command: String,
        /// What came back.
        answer: String,
    },
    /// The simulated plant failed.
    #[error("simulated plant: {0}")]
    Plant(#[from] PlantError),
    /// Storing the load-cell calibration in the firmware failed.
    #[error("storing the plant's load-cell calibration in the firmware on {pty}: {source}")]
    Calibration {
        /// The pseudo-terminal.
        pty: String,
        /// The host error.
        source: ArduinoError,
    },
    /// A load-cell calibration that cannot be stored (counts per newton must be finite and
    /// give a scale within the firmware's limit).
    #[error(
        "load cell {channel}: {counts_per_n} counts per N gives no storable scale (|1e6 / counts_per_n| must be within 1e-6..1e6 uN per count)"
    )]
    BadCalibration {
        /// Cell 0..2.
        channel: usize,
        /// The plant's host-side counts per newton.
        counts_per_n: f64,
    },
    /// A time that is not a finite non-negative number of seconds.
    #[error("{what} {value} is out of range: must be a finite time within 0..={max_s} s")]
    BadTime {
        /// Which setting.
        what: &'static str,
        /// The value given.
        value: f64,
        /// The largest accepted.
        max_s: f64,
    },
    /// The twin's thread panicked.
    #[error("the twin's plant thread stopped unexpectedly")]
    Thread,
}

/// What the twin knows now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinStatus {
    /// Emulator (firmware) clock at the last tick, s.
    pub emulator_time_s: f64,
    /// Wall time since the start at the last tick, s (emulator / wall is the real-time factor).
    pub wall_time_s: f64,
    /// Duty measured on the three spring pins over the last tick's window.
    pub duties: [f64; 3],
    /// Pump pin high over most of the last window.
    pub pump_on: bool,
    /// Duty measured on the fan pin over the last tick's window (0 with the firmware built
    /// without a fan, whose fan pin stays low).
    pub fan_duty: f64,
    /// HX711 counts set at the last tick, without noise (each conversion adds its own).
    pub counts: [i32; 3],
    /// Ticks so far.
    pub ticks: u64,
    /// The plant's state (true forces, tip, temperatures) at the last tick.
    pub plant: PlantState,
    /// Some output (a spring pin or the pump pin) was on over the last window.
    pub outputs_on: bool,
    /// Emulator time at which the outputs last went all off (see [`OutputEdge`]), s.
    pub outputs_off_at_s: Option<f64>,
    /// Emulator time at which the link was pulled ([`TwinConfig::hangup_at_s`] or
    /// [`Twin::hangup`]), s.
    pub hangup_at_s: Option<f64>,
}

/// How long every pin must stay low before the twin calls the outputs off, s: longer than
/// the low part of a PWM period (the firmware's PWM runs at about 490 Hz, 2 ms), so a window
/// shorter than a period that happens to fall between two pulses is not an edge.
pub const OFF_SPAN_S: f64 = 0.005;

/// A change of the firmware's outputs seen on its pins: all three spring pins, the pump pin
/// and the fan pin went low for at least [`OFF_SPAN_S`] (`on == false`), or one of them came back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputEdge {
    /// Emulator time of the change, s. An off edge falls inside the last window of one tick
    /// with a pin high; the twin places it by the share of that window the pins were still
    /// high against the window before (exact for the pump pin, within about one PWM period
    /// for the spring pins). An on edge is the start of the first window with a pin high.
    pub at_s: f64,
    /// Wall time since the twin's start at the tick that saw it, s.
    pub wall_s: f64,
    /// On (something came on) or off (everything went off).
    pub on: bool,
}

/// A plant fault as the twin applied it to the firmware's side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppliedFault {
    /// The fault from the plant's config.
    pub fault: FaultSpec,
    /// Emulator (= plant) time at the tick that applied it, s.
    pub applied_at_s: f64,
}

/// What the tick thread records for tests: output edges and applied faults.
#[derive(Debug, Default)]
struct Record {
    edges: Vec<OutputEdge>,
    faults: Vec<AppliedFault>,
}

struct Control {
    path: String,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
}

impl Control {
    fn cmd(&mut self, c: &str) -> Result<String, TwinError> {
        let io = |path: &str, source| TwinError::Io {
            path: path.to_string(),
            source,
        };
        writeln!(self.stdin, "{c}").map_err(|e| io(&self.path, e))?;
        self.stdin.flush().map_err(|e| io(&self.path, e))?;
        let mut line = String::new();
        let n = self
            .stdout
            .read_line(&mut line)
            .map_err(|e| io(&self.path, e))?;
        if n == 0 {
            return Err(TwinError::Harness {
                command: c.to_string(),
                answer: "(the harness exited)".into(),
            });
        }
        Ok(line.trim().to_string())
    }
}

/// One `step` answer: duties, pump duty, emulator time, fan duty.
fn parse_step(line: &str) -> Option<([f64; 3], f64, f64, f64)> {
    let mut it = line.split_whitespace();
    if it.next()? != "step" {
        return None;
    }
    let v: Vec<f64> = it
        .map(|s| s.parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()?;
    if v.len() != 7 {
        return None;
    }
    Some(([v[0], v[1], v[2]], v[3], v[5] * 1e-6, v[6]))
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A running twin. Dropping it stops it (use [`Twin::stop`] to see how it ended).
pub struct Twin {
    pty: Arc<Mutex<String>>,
    record: Arc<Mutex<Record>>,
    started: Instant,
    ctl: Arc<Mutex<Control>>,
    plant: Arc<Mutex<SimPlant>>,
    status: Arc<Mutex<TwinStatus>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(), TwinError>>>,
    child: Child,
}

impl core::fmt::Debug for Twin {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Twin")
            .field("pty", &*lock(&self.pty))
            .field("status", &*lock(&self.status))
            .finish_non_exhaustive()
    }
}

fn build(dir: &Path) -> Result<(), TwinError> {
    let out = Command::new("make")
        .arg("-s")
        .arg("-C")
        .arg(dir)
        .args(["all", "harness"])
        .output()
        .map_err(|e| TwinError::Build {
            dir: dir.display().to_string(),
            detail: format!("cannot run make: {e}"),
        })?;
    if !out.status.success() {
        let text = String::from_utf8_lossy(&out.stderr);
        let last = text
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("");
        return Err(TwinError::Build {
            dir: dir.display().to_string(),
            detail: last.to_string(),
        });
    }
    Ok(())
}

/// The firmware calibration that makes its tensions those of the plant's host calibration.
fn firmware_calibrations(plant: &SimPlant) -> Result<[Calibration; 3], TwinError> {
    let cell = &plant.config().load_cell;
    let mut out = [Calibration {
        offset_counts: 0,
        scale_un_per_count: 1.0,
    }; 3];
    for (i, c) in out.iter_mut().enumerate() {
        let scale = 1e6 / cell.host_counts_per_n;
        if !(scale.is_finite() && scale.abs() <= 1e6 && scale.abs() >= 1e-6) {
            return Err(TwinError::BadCalibration {
                channel: i,
                counts_per_n: cell.host_counts_per_n,
            });
        }
        *c = Calibration {
            offset_counts: cell.host_offset_counts[i],
            scale_un_per_count: scale as f32,
        };
    }
    Ok(out)
}

impl Twin {
    /// Starts the firmware in the emulator on `plant` (which starts at its own time zero
    /// state), stores the load-cell calibration, and returns once the pty answers.
    pub fn start(plant: SimPlant, config: &TwinConfig) -> Result<Self, TwinError> {
        if let Some(t) = config.hangup_at_s {
            check_time("hangup_at_s", t)?;
        }
        let dir = config.firmware_dir.clone();
        if config.build {
            build(&dir)?;
        }
        // A plant with a fan gets the firmware built with one (`make FAN=1`'s ELF): the
        // firmware cannot see a fan, its build says whether one is fitted.
        let elf = dir.join(if plant.has_fan() {
            "build/smarod-fan.elf"
        } else {
            "build/smarod.elf"
        });
        let harness = dir.join("build/smarod-harness");
        let path = harness.display().to_string();
        let calibrations = firmware_calibrations(&plant)?;
        let mut child = Command::new(&harness)
            .arg(&elf)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|source| TwinError::Io {
                path: path.clone(),
                source,
            })?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(TwinError::Harness {
                command: "(start)".into(),
                answer: "no stdin/stdout pipes".into(),
            });
        };
        let mut ctl = Control {
            path,
            stdin,
            stdout: BufReader::new(stdout),
        };
        let mut first = String::new();
        let _ = ctl.stdout.read_line(&mut first);
        let Some(pty) = first.trim().strip_prefix("pty ").map(str::to_string) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(TwinError::Harness {
                command: "(start)".into(),
                answer: first.trim().to_string(),
            });
        };
        // Each emulated HX711 draws every conversion's own noise, as the real converter does
        // (the plant's own noise is drawn per plant sample, and a plant update that comes late
        // would hand the firmware the same reading several conversions in a row).
        let noise_rms = plant.config().load_cell.noise_counts_rms;
        for ch in 0..3 {
            let command = format!("hxnoise {ch} {noise_rms} {}", plant.seed());
            let answer = ctl.cmd(&command)?;
            if answer != "ok" {
                return Err(TwinError::Harness { command, answer });
            }
        }
        let counts = plant.noiseless_counts();
        let started = Instant::now();
        let answer = ctl.cmd(&format!("step {} {} {}", counts[0], counts[1], counts[2]))?;
        let Some((_, _, t0, _)) = parse_step(&answer) else {
            return Err(TwinError::Harness {
                command: "step".into(),
                answer,
            });
        };
        let status = TwinStatus {
            emulator_time_s: t0,
            wall_time_s: 0.0,
            duties: [0.0; 3],
            pump_on: false,
            fan_duty: 0.0,
            counts,
            ticks: 0,
            plant: plant.state(),
            outputs_on: false,
            outputs_off_at_s: None,
            hangup_at_s: None,
        };
        let mut twin = Self {
            pty: Arc::new(Mutex::new(pty.clone())),
            record: Arc::new(Mutex::new(Record::default())),
            started,
            ctl: Arc::new(Mutex::new(ctl)),
            plant: Arc::new(Mutex::new(plant)),
            status: Arc::new(Mutex::new(status)),
            stop: Arc::new(AtomicBool::new(false)),
            thread: None,
            child,
        };
        let shared = Shared {
            ctl: twin.ctl.clone(),
            plant: twin.plant.clone(),
            status: twin.status.clone(),
            record: twin.record.clone(),
            pty: twin.pty.clone(),
            stop: twin.stop.clone(),
        };
        let tick = config.tick;
        let hangup_at_s = config.hangup_at_s;
        twin.thread = Some(std::thread::spawn(move || {
            run_ticks(&shared, tick, started, hangup_at_s)
        }));
        if config.store_calibration {
            twin.store_calibration(&pty, calibrations)?;
        }
        Ok(twin)
    }

    fn store_calibration(&self, pty: &str, cals: [Calibration; 3]) -> Result<(), TwinError> {
        let err = |source| TwinError::Calibration {
            pty: pty.to_string(),
            source,
        };
        let config = ArduinoConfig {
            response_timeout: Duration::from_millis(1500),
            boot_timeout: Duration::from_secs(5),
            ..ArduinoConfig::default()
        };
        let mut robot = ArduinoRobot::open(pty, config).map_err(err)?;
        for (ch, c) in cals.iter().enumerate() {
            robot.set_calibration(ch as u8, *c).map_err(err)?;
        }
        Ok(())
    }

    /// The pseudo-terminal a host opens (as it would open /dev/ttyACM0).
    pub fn pty(&self) -> String {
        lock(&self.pty).clone()
    }

    /// The emulator's clock now, s (asked of the harness; [`Twin::status`] has it as of the
    /// last tick, up to a tick old).
    pub fn emulator_time_s(&self) -> Result<f64, TwinError> {
        emulator_time_s(&self.ctl)
    }

    /// The twin's latest status.
    pub fn status(&self) -> TwinStatus {
        *lock(&self.status)
    }

    /// The plant the firmware's pins heat, shared with the tick thread: for what the world
    /// does to the robot (obstacles, an object under the cup, a mass an operator puts on) and
    /// what an observer beside it sees (its body, an external tip tracker), never for the host's
    /// controller, which has the pty. Hold its lock briefly: the ticks wait on it.
    pub fn plant(&self) -> Arc<Mutex<SimPlant>> {
        self.plant.clone()
    }

    /// Sets the load on the plant's tip at once (no operator time), kg.
    pub fn set_load_kg(&self, load_kg: f64) -> Result<(), TwinError> {
        lock(&self.plant).set_load_kg(load_kg)?;
        Ok(())
    }

    /// The operator places `load_kg` on the tip (0: takes it off): the call takes
    /// `operator_s` of wall time, as a host waits at its prompt until the operator presses
    /// Enter, and the load changes at its end. The plant and the firmware run on meanwhile.
    pub fn place_load_kg(&self, load_kg: f64, operator_s: f64) -> Result<(), TwinError> {
        check_time("operator_s", operator_s)?;
        std::thread::sleep(Duration::from_secs_f64(operator_s));
        self.set_load_kg(load_kg)
    }

    /// Pulls the link: the pty closes (the host sees the port go away) and a new one, under a
    /// new name, takes its place. Returns the new path.
    pub fn hangup(&self) -> Result<String, TwinError> {
        let (p, at_s) = hangup(&self.ctl, &self.pty)?;
        lock(&self.status).hangup_at_s = Some(at_s);
        Ok(p)
    }

    /// Wall time since the twin started, s (the clock of [`OutputEdge::wall_s`] and
    /// [`TwinStatus::wall_time_s`]).
    pub fn wall_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Every change of the firmware's outputs so far, oldest first.
    pub fn output_edges(&self) -> Vec<OutputEdge> {
        lock(&self.record).edges.clone()
    }

    /// The first time at or after `since_s` (emulator time) at which every output was off:
    /// `since_s` itself if they were all off then, else the first off edge after it.
    pub fn outputs_off_after(&self, since_s: f64) -> Option<f64> {
        let rec = lock(&self.record);
        let on_at_since = rec
            .edges
            .iter()
            .rev()
            .find(|e| e.at_s <= since_s)
            .is_some_and(|e| e.on);
        if !on_at_since {
            return Some(since_s);
        }
        rec.edges
            .iter()
            .find(|e| e.at_s > since_s && !e.on)
            .map(|e| e.at_s)
    }

    /// The plant faults the twin applied to the firmware's side so far.
    pub fn applied_faults(&self) -> Vec<AppliedFault> {
        lock(&self.record).faults.clone()
    }

    /// True while the plant thread runs (false after a plant or harness failure).
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops the emulator and the plant; returns the last status, or what stopped it early.
    pub fn stop(mut self) -> Result<TwinStatus, TwinError> {
        let r = self.shutdown();
        r.map(|()| self.status())
    }

    fn shutdown(&mut self) -> Result<(), TwinError> {
        self.stop.store(true, Ordering::SeqCst);
        let r = match self.thread.take() {
            Some(t) => t.join().unwrap_or(Err(TwinError::Thread)),
            None => Ok(()),
        };
        {
            let mut ctl = lock(&self.ctl);
            let _ = writeln!(ctl.stdin, "quit");
            let _ = ctl.stdin.flush();
        }
        let deadline = Instant::now() + Duration::from_secs(1);
        loop {
            match self.child.try_wait() {
                Ok(Some(_)) => break,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                _ => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    break;
                }
            }
        }
        r
    }
}

impl Drop for Twin {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.shutdown();
        }
    }
}

/// A time setting: finite, 0..=1e6 s.
fn check_time(what: &'static str, value: f64) -> Result<(), TwinError> {
    let max_s = 1e6;
    if value.is_finite() && (0.0..=max_s).contains(&value) {
        Ok(())
    } else {
        Err(TwinError::BadTime { what, value, max_s })
    }
}

/// The emulator's clock now, s (the harness's `time`).
fn emulator_time_s(ctl: &Mutex<Control>) -> Result<f64, TwinError> {
    let answer = lock(ctl).cmd("time")?;
    answer
        .strip_prefix("time ")
        .and_then(|us| us.trim().parse::<f64>().ok())
        .map(|us| us * 1e-6)
        .ok_or(TwinError::Harness {
            command: "time".into(),
            answer,
        })
}

/// Pulls the link; returns the new pty's path and the emulator's clock just before the old
/// one closed (the earliest the host can have lost it: a delay measured from it is an upper
/// bound).
fn hangup(ctl: &Mutex<Control>, pty: &Mutex<String>) -> Result<(String, f64), TwinError> {
    let at_s = emulator_time_s(ctl)?;
    let answer = lock(ctl).cmd("hangup")?;
    match answer.strip_prefix("pty ") {
        Some(p) => {
            *lock(pty) = p.to_string();
            Ok((p.to_string(), at_s))
        }
        None => Err(TwinError::Harness {
            command: "hangup".into(),
            answer,
        }),
    }
}

/// What the tick thread shares with the [`Twin`].
struct Shared {
    ctl: Arc<Mutex<Control>>,
    plant: Arc<Mutex<SimPlant>>,
    status: Arc<Mutex<TwinStatus>>,
    record: Arc<Mutex<Record>>,
    pty: Arc<Mutex<String>>,
    stop: Arc<AtomicBool>,
}

/// Where in the window `[from_s, to_s]` the outputs went off: by the share of the window the
/// pins were still high, against their duty over the window before.
fn off_time_in_window(from_s: f64, to_s: f64, before: &[f64; 5], last: &[f64; 5]) -> f64 {
    let share = before
        .iter()
        .zip(last.iter())
        .filter(|(b, _)| **b > 0.0)
        .map(|(b, l)| (l / b).clamp(0.0, 1.0))
        .fold(0.0_f64, f64::max);
    from_s + share * (to_s - from_s)
}

fn run_ticks(
    sh: &Shared,
    tick: Duration,
    started: Instant,
    mut hangup_at_s: Option<f64>,
) -> Result<(), TwinError> {
    let (ctl, plant, status, stop) = (&*sh.ctl, &*sh.plant, &*sh.status, &*sh.stop);
    let mut next = Instant::now() + tick;
    let mut counts = lock(plant).noiseless_counts();
    let mut ticks = 0u64;
    let mut pending: Vec<FaultSpec> = lock(plant).config().faults.clone();
    // Cells that stalled, with the counts they keep handing out.
    let mut frozen: [Option<i32>; 3] = [None; 3];
    // Outputs over the previous window (three spring duties, pump duty) and its start.
    let mut prev_out = [0.0; 5];
    let mut prev_t = lock(status).emulator_time_s;
    let mut was_on = false;
    // While every pin is low, but not yet for OFF_SPAN_S: where the off edge would be.
    let mut low_since: Option<f64> = None;
    // The last window with a pin high, and the one before it.
    let mut last_on = ([0.0; 5], [0.0; 5], 0.0, 0.0);
    while !stop.load(Ordering::SeqCst) {
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        next += tick;
        if next < Instant::now() {
            next = Instant::now() + tick; // fell behind: no burst of catch-up ticks
        }
        let command = format!("step {} {} {}", counts[0], counts[1], counts[2]);
        let answer = lock(ctl).cmd(&command)?;
        let Some((duties, pump, t_emu, fan)) = parse_step(&answer) else {
            return Err(TwinError::Harness { command, answer });
        };
        let duties = duties.map(|d| d.clamp(0.0, 1.0));
        let pump_on = pump > 0.5;
        let wall_s = started.elapsed().as_secs_f64();
        // The outputs seen on the pins over the window that just ended.
        let fan = fan.clamp(0.0, 1.0);
        let out = [duties[0], duties[1], duties[2], pump.clamp(0.0, 1.0), fan];
        let high = out.iter().any(|&d| d > 0.0);
        let mut edge = None;
        if high {
            low_since = None;
            last_on = (prev_out, out, prev_t, t_emu);
            if !was_on {
                edge = Some((prev_t, true));
            }
        } else if was_on {
            let since = *low_since.get_or_insert(prev_t);
            if t_emu - since >= OFF_SPAN_S - 1e-9 {
                let (before, last, from, to) = last_on;
                edge = Some((off_time_in_window(from, to, &before, &last), false));
            }
        }
        if let Some((at_s, on)) = edge {
            was_on = on;
            lock(&sh.record).edges.push(OutputEdge { at_s, wall_s, on });
            let mut st = lock(status);
            st.outputs_on = on;
            if !on {
                st.outputs_off_at_s = Some(at_s);
            }
        }
        let (state, now_s) = {
            let mut p = lock(plant);
            // The duty measured over the window that just ended drives the plant over it.
            p.set_duties(duties)?;
            p.set_pump(pump_on)?;
            // The fan pin's duty drives the plant's fan; a plant without one runs the firmware
            // built without it, whose fan pin stays low.
            if p.has_fan() {
                p.set_fan(fan)?;
            }
            if t_emu > p.now_s() {
                p.wait_until(t_emu)?;
            }
            counts = p.noiseless_counts();
            (p.state(), p.now_s())
        };
        // Faults whose onset has come, on the firmware's side of the cells.
        let mut i = 0;
        while i < pending.len() {
            let f = pending[i];
            if !f.active_at(now_s) {
                i += 1;
                continue;
            }
            pending.remove(i);
            let ch = f.index().min(2);
            match f.kind {
                FaultKind::CellUnplugged => {
                    let command = format!("hxstall {ch} 1");
                    let answer = lock(ctl).cmd(&command)?;
                    if answer != "ok" {
                        return Err(TwinError::Harness { command, answer });
                    }
                }
                FaultKind::CellStall => {
                    // A stalled converter repeats one reading exactly: no noise from now on.
                    let command = format!("hxnoise {ch} 0 0");
                    let answer = lock(ctl).cmd(&command)?;
                    if answer != "ok" {
                        return Err(TwinError::Harness { command, answer });
                    }
                    frozen[ch].get_or_insert(counts[ch]);
                }
                FaultKind::SpringBreak | FaultKind::HeaterOpen | FaultKind::TendonSnap => {}
            }
            lock(&sh.record).faults.push(AppliedFault {
                fault: f,
                applied_at_s: now_s,
            });
        }
        for (c, f) in counts.iter_mut().zip(frozen.iter()) {
            if let Some(v) = f {
                *c = *v;
            }
        }
        if hangup_at_s.is_some_and(|h| t_emu >= h) {
            hangup_at_s = None;
            let (_, at_s) = hangup(ctl, &sh.pty)?;
            lock(status).hangup_at_s = Some(at_s);
        }
        ticks += 1;
        {
            let mut st = lock(status);
            st.emulator_time_s = t_emu;
            st.wall_time_s = wall_s;
            st.duties = duties;
            st.pump_on = pump_on;
            st.fan_duty = fan;
            st.counts = counts;
            st.ticks = ticks;
            st.plant = state;
        }
        prev_out = out;
        prev_t = t_emu;
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn step_answers_parse_and_junk_does_not() {
        let (d, pump, t, fan) =
            parse_step("step 0.25000 0.50000 0.00000 1.00000 10000 123456 0.75000").unwrap();
        assert_eq!(d, [0.25, 0.5, 0.0]);
        assert_eq!(pump, 1.0);
        assert!((t - 0.123456).abs() < 1e-12);
        assert_eq!(fan, 0.75);
        assert!(parse_step("pwm 0.1 0.2 0.3 0 100 0").is_none());
        assert!(parse_step("step 0.25000 0.50000 0.00000 1.00000 10000 123456").is_none());
        assert!(parse_step("step 0.1 x 0.3 0 100 5 0").is_none());
        assert!(parse_step("step 0.1 0.2").is_none());
    }

    #[test]
    fn firmware_calibration_reproduces_the_plant_host_calibration() {
        let plant = SimPlant::new(smarod_sim_plant::PlantConfig::default(), 1).unwrap();
        let cell = plant.config().load_cell.clone();
        let cals = firmware_calibrations(&plant).unwrap();
        for i in 0..3 {
            // 1 N above the host's zero reads 1e6 uN through the firmware's formula.
            let raw = f64::from(cell.host_offset_counts[i]) + cell.host_counts_per_n;
            let un =
                (raw - f64::from(cals[i].offset_counts)) * f64::from(cals[i].scale_un_per_count);
            assert!((un - 1e6).abs() < 1.0, "cell {i}: {un} uN");
        }
    }
}
