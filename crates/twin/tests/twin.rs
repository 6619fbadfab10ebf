//! The twin end to end: the real firmware in simavr on the simulated plant, the tracking loop
//! on the host through `ArduinoRobot`, against the pure simulation with the same seed.
//!
//! Builds the firmware and the harness with make (the AVR toolchain and simavr must be
//! installed: scripts/install-firmware-deps); without them it FAILS with that command.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use smarod_controller::Hardware;
use smarod_controller::log::{LogOptions, RunLog, read_log};
use smarod_controller::tension::{RbfSmc, RbfSmcConfig};
use smarod_controller::track::{TrackConfig, TrackError, TrackReport, Tracker};
use smarod_controller::trajectory::{Drawing, ProjectionOptions, Timing, project};
use smarod_cosserat::{Gravity, Robot};
use smarod_hal::ErrorKind;
use smarod_hal_arduino::{ArduinoConfig, ArduinoRobot};
use smarod_sim_plant::{PlantConfig, SimPlant};
use smarod_twin::{Twin, TwinConfig};

const SEED: u64 = 3;
/// Robot time of the short run at 50 Hz: 5 s lead-in, then 10 s of the circle at up to 4 mm/s.
const CYCLES: u64 = 750;

/// One emulator at a time (it runs in real time; the machine has 2 cores).
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn plant() -> SimPlant {
    SimPlant::new(PlantConfig::default(), SEED).unwrap()
}

fn track<H: Hardware>(
    hw: &mut H,
    stop: Arc<AtomicBool>,
    log: Option<RunLog>,
) -> Result<TrackReport, TrackError> {
    let robot = Robot::paper();
    let drawing = Drawing::from_name_or_file("circle").unwrap();
    let trajectory = drawing
        .timed(&Timing {
            max_speed_m_per_s: 4e-3,
            ..Timing::default()
        })
        .unwrap();
    let projection = ProjectionOptions {
        load_kg: 0.0,
        gravity: Gravity::HANGING,
        pretension_n: 0.5,
    };
    let projected = project(&trajectory, &robot, &projection).unwrap();
    let config = TrackConfig {
        lead_in_s: 5.0,
        pretension_n: 0.5,
        ..TrackConfig::default()
    };
    let mut ctl = [0, 1, 2].map(|_| RbfSmc::new(RbfSmcConfig::default()).unwrap());
    let flag = stop.clone();
    let mut tracker = Tracker::new(&robot, &projected, config)
        .unwrap()
        .with_stop(stop)
        .with_progress(move |p| {
            if p.cycle >= CYCLES {
                flag.store(true, Ordering::SeqCst);
            }
        });
    if let Some(log) = log {
        tracker = tracker.with_log(log);
    }
    tracker.run(hw, &mut ctl)
}

fn host_config() -> ArduinoConfig {
    ArduinoConfig {
        response_timeout: Duration::from_millis(1500),
        telemetry_timeout: Duration::from_millis(1500),
        boot_timeout: Duration::from_secs(5),
        ..ArduinoConfig::default()
    }
}

#[test]
fn a_short_circle_through_the_twin_stays_within_1_5x_of_the_pure_simulation() {
    let _g = serial();
    let mut pure = plant();
    let sim = track(&mut pure, Arc::new(AtomicBool::new(false)), None).unwrap();

    let twin = Twin::start(plant(), &TwinConfig::default()).unwrap();
    let mut robot = ArduinoRobot::open(&twin.pty(), host_config()).unwrap();
    let wall = Instant::now();
    let through = track(&mut robot, Arc::new(AtomicBool::new(false)), None).unwrap();
    let wall_s = wall.elapsed().as_secs_f64();
    let counters = robot.counters();
    // The cycle's time budget, on the emulator's clock: telemetry age at the host (emulator
    // time when the host has the frame − the frame's timestamp) and the SET_DUTIES → ACK
    // round trip (the firmware sets the PWM registers before it sends the ACK).
    let mut ages_ms = Vec::new();
    let mut rtts_ms = Vec::new();
    for k in 0..40 {
        let t = robot.next_telemetry(Duration::from_secs(2)).unwrap();
        let now = twin.status().emulator_time_s;
        ages_ms.push((now - f64::from(t.timestamp_us) * 1e-6) * 1e3);
        let before = twin.status();
        robot
            .set_duties([0.05 * f64::from(k % 2), 0.0, 0.0])
            .unwrap();
        let after = twin.status();
        rtts_ms.push((after.emulator_time_s - before.emulator_time_s) * 1e3);
    }
    ages_ms.sort_by(f64::total_cmp);
    rtts_ms.sort_by(f64::total_cmp);
    eprintln!(
        "measured: telemetry age at the host {:.1} / {:.1} / {:.1} ms (min / median / max, emulator clock, +-1 twin tick); \
         SET_DUTIES -> ACK {:.1} / {:.1} / {:.1} ms",
        ages_ms[0], ages_ms[20], ages_ms[39], rtts_ms[0], rtts_ms[20], rtts_ms[39]
    );
    drop(robot);
    let status = twin.stop().unwrap();
    eprintln!(
        "measured: pure sim  max {:.2} % mean {:.2} % (estimated tip), tension error max {:.3} N, {} cycles",
        sim.estimated.max_pct, sim.estimated.mean_pct, sim.max_tension_error_n, sim.cycles
    );
    eprintln!(
        "measured: twin      max {:.2} % mean {:.2} % (estimated tip), tension error max {:.3} N, {} cycles, \
         {:.1} s emulator in {:.1} s wall (run {wall_s:.1} s), host {counters:?}",
        through.estimated.max_pct,
        through.estimated.mean_pct,
        through.max_tension_error_n,
        through.cycles,
        status.emulator_time_s,
        status.wall_time_s
    );
    assert_eq!(sim.cycles, CYCLES);
    assert_eq!(through.cycles, CYCLES);
    assert!(
        through.estimated.mean_pct <= 1.5 * sim.estimated.mean_pct,
        "mean error {:.2} % through the twin, {:.2} % in the pure simulation",
        through.estimated.mean_pct,
        sim.estimated.mean_pct
    );
    assert!(
        through.estimated.max_pct <= 1.5 * sim.estimated.max_pct,
        "max error {:.2} % through the twin, {:.2} % in the pure simulation",
        through.estimated.max_pct,
        sim.estimated.max_pct
    );
    // The tension loop through the twin holds its tensions as well (docs/hal-arduino.md:
    // 0.350 N against 0.360 N).
    assert!(
        through.max_tension_error_n <= 1.5 * sim.max_tension_error_n,
        "max tension error {:.3} N through the twin, {:.3} N in the pure simulation",
        through.max_tension_error_n,
        sim.max_tension_error_n
    );
    // The cycle's time budget (docs/hal-arduino.md: medians 5.0 ms and 3.5 ms): a frame is at
    // most one telemetry period old when the host has it, and a command is acknowledged within
    // one twin tick (10 ms, the resolution of the emulator clock read here). Medians, so one
    // sample taken while this machine stalled the host does not decide it.
    assert!(
        ages_ms[20] <= 20.0,
        "median telemetry age {:.1} ms, more than one 20 ms period: {ages_ms:?}",
        ages_ms[20]
    );
    assert!(
        rtts_ms[20] <= 10.0,
        "median SET_DUTIES -> ACK {:.1} ms, more than one 10 ms tick: {rtts_ms:?}",
        rtts_ms[20]
    );
}

#[test]
fn pulling_the_link_stops_the_run_with_outputs_off_and_a_readable_log() {
    let _g = serial();
    let twin = Arc::new(Twin::start(plant(), &TwinConfig::default()).unwrap());
    let mut robot = ArduinoRobot::open(&twin.pty(), host_config()).unwrap();
    let dir = std::env::temp_dir().join(format!("smarod-twin-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("hangup.mcap");
    let log = RunLog::create(&path, &serde_json_config(), LogOptions::default()).unwrap();
    // Pull the link once the springs are heating (3 s of emulator time into the run).
    let puller = {
        let twin = twin.clone();
        std::thread::spawn(move || {
            let start = twin.status().emulator_time_s;
            let deadline = Instant::now() + Duration::from_secs(60);
            while twin.status().emulator_time_s < start + 3.0 && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            let heating = twin.status().duties;
            twin.hangup().unwrap();
            heating
        })
    };
    let err = track(&mut robot, Arc::new(AtomicBool::new(false)), Some(log)).unwrap_err();
    let heating = puller.join().unwrap();
    let message = err.to_string();
    eprintln!("measured: duties before the hangup {heating:?}; the run stopped with: {message}");
    assert!(
        heating.iter().any(|&d| d > 0.0),
        "nothing was heating: {heating:?}"
    );
    assert!(
        matches!(
            err,
            TrackError::Hardware {
                kind: ErrorKind::LinkLost,
                ..
            }
        ),
        "{message}"
    );
    assert!(message.contains("link lost"), "{message}");
    // Outputs off: the pins read zero over a window that starts after the watchdog's time.
    let t_hangup = twin.status().emulator_time_s;
    let deadline = Instant::now() + Duration::from_secs(20);
    while twin.status().emulator_time_s < t_hangup + 0.5 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let s = twin.status();
    assert_eq!(s.duties, [0.0; 3], "{s:?}");
    assert!(!s.pump_on);
    // The log is complete and says how the run ended.
    let data = read_log(&path).unwrap();
    assert!(data.complete, "the log was not finished");
    assert!(!data.measured.is_empty() && !data.duties.is_empty());
    let outcome = format!("{:?}", data.metadata.get("outcome"));
    eprintln!(
        "measured: log outcome {outcome}, {} cycles logged",
        data.measured.len()
    );
    assert!(outcome.contains("link lost"), "outcome metadata: {outcome}");
    let _ = std::fs::remove_dir_all(&dir);
    drop(robot);
    Arc::try_unwrap(twin).unwrap().stop().unwrap();
}

fn serde_json_config() -> serde_json::Value {
    serde_json::json!({ "command": "twin-test", "seed": SEED })
}

/// A plant with a fan on every spring.
fn fan_plant() -> SimPlant {
    let mut config = PlantConfig::default();
    config.fan.present = true;
    SimPlant::new(config, SEED).unwrap()
}

/// Spring 1 heated at 70 % for 8 s, then cooled for 4 s with the fan at `fan` (duties 0):
/// spring 1's tension at the end, N, and the fan duty the backend reported over the cooling.
fn heat_then_cool<H: Hardware>(hw: &mut H, fan: f64, fan_seen: impl Fn() -> f64) -> (f64, f64)
where
    H::Error: std::fmt::Debug,
{
    let t0 = hw.now_s();
    hw.set_duties([0.7, 0.0, 0.0]).unwrap();
    hw.wait_until(t0 + 8.0).unwrap();
    hw.set_duties([0.0; 3]).unwrap();
    hw.set_fan(fan).unwrap();
    hw.wait_until(t0 + 10.0).unwrap();
    let seen = fan_seen();
    hw.wait_until(t0 + 12.0).unwrap();
    hw.outputs_off().unwrap();
    (hw.read().unwrap().tensions_n[0], seen)
}

#[test]
fn a_plant_with_a_fan_gets_the_fan_firmware_and_its_pin_cools_the_plant_as_in_the_simulation() {
    let _g = serial();
    // The pure simulation, with the fan on and off, the same commands.
    let mut with = fan_plant();
    let (sim_fan_n, _) = heat_then_cool(&mut with, 1.0, || 1.0);
    let mut without = fan_plant();
    let (sim_still_n, _) = heat_then_cool(&mut without, 0.0, || 0.0);

    let twin = Twin::start(fan_plant(), &TwinConfig::default()).unwrap();
    let mut robot = ArduinoRobot::open(&twin.pty(), host_config()).unwrap();
    assert!(robot.has_fan(), "{:?}", robot.identity());
    let (twin_n, fan_seen) = heat_then_cool(&mut robot, 1.0, || twin.status().fan_duty);
    drop(robot);
    let status = twin.stop().unwrap();
    eprintln!(
        "measured: spring 1 after 4 s of cooling: twin with the fan {twin_n:.3} N, simulation with it {sim_fan_n:.3} N, without {sim_still_n:.3} N; fan pin {fan_seen:.3}"
    );
    assert!(fan_seen > 0.99, "fan pin duty {fan_seen}");
    assert_eq!(status.fan_duty, 0.0, "the fan is off after outputs_off");
    // The fan cools measurably in the simulation, and the twin follows it.
    assert!(sim_still_n - sim_fan_n > 0.1, "{sim_still_n} / {sim_fan_n}");
    assert!(
        (twin_n - sim_fan_n).abs() < 0.25 * (sim_still_n - sim_fan_n),
        "twin {twin_n} N, simulation with the fan {sim_fan_n} N, without {sim_still_n} N"
    );
}
