//! The digital twin: the real robot's whole path, closed on the simulated plant.
//!
//! [`Twin::start`] runs the firmware ELF in the simavr harness (`firmware/harness`), whose UART
//! is a pseudo-terminal ([`Twin::pty`]). A thread ticks every [`TwinConfig::tick`]: it sends
//! the plant's latest HX711 counts to the three emulated HX711s and gets back, in one line,
//! the duty measured on each spring pin (and the pump pin) since the last tick and the
//! emulator's clock; the plant then runs that window at those duties up to the emulator's
//! time. So the plant advances with the emulator's clock, the tensions the firmware samples
//! come from springs its own PWM heats, and a host on the pty (`smarod hello`, `weigh`,
//! `track --port`) runs exactly as on the robot: same HAL, protocol and firmware binary.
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
use smarod_sim_plant::{PlantError, PlantState, SimPlant};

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
}

impl Default for TwinConfig {
    fn default() -> Self {
        Self {
            firmware_dir: default_firmware_dir(),
            build: true,
            tick: Duration::from_millis(10),
            store_calibration: true,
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
    /// HX711 counts delivered at the last tick.
    pub counts: [i32; 3],
    /// Ticks so far.
    pub ticks: u64,
    /// The plant's state (true forces, tip, temperatures) at the last tick.
    pub plant: PlantState,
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

/// One `step` answer: duties, pump duty, emulator time.
fn parse_step(line: &str) -> Option<([f64; 3], f64, f64)> {
    let mut it = line.split_whitespace();
    if it.next()? != "step" {
        return None;
    }
    let v: Vec<f64> = it
        .map(|s| s.parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()?;
    if v.len() != 6 {
        return None;
    }
    Some(([v[0], v[1], v[2]], v[3], v[5] * 1e-6))
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A running twin. Dropping it stops it (use [`Twin::stop`] to see how it ended).
pub struct Twin {
    pty: Mutex<String>,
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
        let dir = config.firmware_dir.clone();
        if config.build {
            build(&dir)?;
        }
        let elf = dir.join("build/smarod.elf");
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
        let counts = plant.raw_counts();
        let started = Instant::now();
        let answer = ctl.cmd(&format!("step {} {} {}", counts[0], counts[1], counts[2]))?;
        let Some((_, _, t0)) = parse_step(&answer) else {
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
            counts,
            ticks: 0,
            plant: plant.state(),
        };
        let mut twin = Self {
            pty: Mutex::new(pty.clone()),
            ctl: Arc::new(Mutex::new(ctl)),
            plant: Arc::new(Mutex::new(plant)),
            status: Arc::new(Mutex::new(status)),
            stop: Arc::new(AtomicBool::new(false)),
            thread: None,
            child,
        };
        let (ctl, plant, status, stop) = (
            twin.ctl.clone(),
            twin.plant.clone(),
            twin.status.clone(),
            twin.stop.clone(),
        );
        let tick = config.tick;
        twin.thread = Some(std::thread::spawn(move || {
            run_ticks(&ctl, &plant, &status, &stop, tick, started)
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

    /// The twin's latest status.
    pub fn status(&self) -> TwinStatus {
        *lock(&self.status)
    }

    /// Sets the load on the plant's tip (the operator placing a mass), kg.
    pub fn set_load_kg(&self, load_kg: f64) -> Result<(), TwinError> {
        lock(&self.plant).set_load_kg(load_kg)?;
        Ok(())
    }

    /// Pulls the link: the pty closes (the host sees the port go away) and a new one, under a
    /// new name, takes its place. Returns the new path.
    pub fn hangup(&self) -> Result<String, TwinError> {
        let answer = lock(&self.ctl).cmd("hangup")?;
        match answer.strip_prefix("pty ") {
            Some(p) => {
                *lock(&self.pty) = p.to_string();
                Ok(p.to_string())
            }
            None => Err(TwinError::Harness {
                command: "hangup".into(),
                answer,
            }),
        }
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

fn run_ticks(
    ctl: &Mutex<Control>,
    plant: &Mutex<SimPlant>,
    status: &Mutex<TwinStatus>,
    stop: &AtomicBool,
    tick: Duration,
    started: Instant,
) -> Result<(), TwinError> {
    let mut next = Instant::now() + tick;
    let mut counts = lock(plant).raw_counts();
    let mut ticks = 0u64;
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
        let Some((duties, pump, t_emu)) = parse_step(&answer) else {
            return Err(TwinError::Harness { command, answer });
        };
        let duties = duties.map(|d| d.clamp(0.0, 1.0));
        let pump_on = pump > 0.5;
        let state = {
            let mut p = lock(plant);
            // The duty measured over the window that just ended drives the plant over it.
            p.set_duties(duties)?;
            p.set_pump(pump_on)?;
            if t_emu > p.now_s() {
                p.wait_until(t_emu)?;
            }
            counts = p.raw_counts();
            p.state()
        };
        ticks += 1;
        *lock(status) = TwinStatus {
            emulator_time_s: t_emu,
            wall_time_s: started.elapsed().as_secs_f64(),
            duties,
            pump_on,
            counts,
            ticks,
            plant: state,
        };
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn step_answers_parse_and_junk_does_not() {
        let (d, pump, t) = parse_step("step 0.25000 0.50000 0.00000 1.00000 10000 123456").unwrap();
        assert_eq!(d, [0.25, 0.5, 0.0]);
        assert_eq!(pump, 1.0);
        assert!((t - 0.123456).abs() < 1e-12);
        assert!(parse_step("pwm 0.1 0.2 0.3 0 100").is_none());
        assert!(parse_step("step 0.1 x 0.3 0 100 5").is_none());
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
