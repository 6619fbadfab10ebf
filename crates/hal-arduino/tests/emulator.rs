//! End-to-end: the real firmware ELF runs in simavr (firmware/harness), its UART is a
//! pseudo-terminal, and these tests drive it through `ArduinoRobot` and `serialport`.
//!
//! The tests build the firmware and the harness with `make -C firmware` themselves. Without
//! the AVR toolchain or simavr they FAIL with the command that installs them
//! (`scripts/install-firmware-deps`); they never pass silently.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

use smarod_hal::{ErrorKind, Hardware, HardwareError, StatusFlags};
use smarod_hal_arduino::frame::{self, MAX_PAYLOAD, MAX_WIRE};
use smarod_hal_arduino::message::{Calibration, FirmwareConfig, NackCode, Request};
use smarod_hal_arduino::{ArduinoConfig, ArduinoError, ArduinoRobot};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// One emulator at a time: simavr runs in real time and the machine has 2 cores.
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn build_firmware() -> (PathBuf, PathBuf) {
    static BUILT: OnceLock<Result<(PathBuf, PathBuf), String>> = OnceLock::new();
    let r = BUILT.get_or_init(|| {
        for tool in ["avr-g++", "pkg-config", "make", "cc"] {
            let found = Command::new("sh")
                .arg("-c")
                .arg(format!("command -v {tool}"))
                .output()
                .map(|o| o.status.success())
                .unwrap_or(false);
            if !found {
                return Err(format!(
                    "`{tool}` is missing: the emulator test needs the AVR toolchain and simavr \
                     (run scripts/install-firmware-deps, or apt-get install gcc-avr avr-libc \
                     simavr libsimavr-dev libelf-dev pkg-config)"
                ));
            }
        }
        let simavr = Command::new("pkg-config")
            .args(["--exists", "simavr"])
            .status();
        if !simavr.map(|s| s.success()).unwrap_or(false) {
            return Err(
                "pkg-config finds no simavr: apt-get install simavr libsimavr-dev \
                        libelf-dev (or run scripts/install-firmware-deps)"
                    .into(),
            );
        }
        let fw = repo_root().join("firmware");
        let out = Command::new("make")
            .arg("-C")
            .arg(&fw)
            .args(["all", "harness"])
            .output()
            .map_err(|e| format!("cannot run make: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "make -C firmware all harness failed:\n{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        Ok((fw.join("build/smarod.elf"), fw.join("build/smarod-harness")))
    });
    match r {
        Ok(p) => p.clone(),
        Err(e) => panic!("{e}"),
    }
}

struct Emulator {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    pty: String,
}

impl Emulator {
    fn start() -> Self {
        Self::start_build(false)
    }

    /// The firmware built with a fan fitted (`make FAN=1`: build/smarod-fan.elf) when `fan`.
    fn start_build(fan: bool) -> Self {
        let (elf, harness) = build_firmware();
        let elf = if fan {
            elf.with_file_name("smarod-fan.elf")
        } else {
            elf
        };
        let mut child = Command::new(harness)
            .arg(elf)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdin = child.stdin.take().unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        let pty = line
            .strip_prefix("pty ")
            .unwrap_or_else(|| panic!("harness said {line:?}"));
        let pty = pty.trim().to_string();
        let mut emu = Self {
            child,
            stdin,
            stdout,
            pty,
        };
        for ch in 0..3 {
            emu.cmd(&format!("hx {ch} 0"));
        }
        emu
    }

    fn cmd(&mut self, c: &str) -> String {
        writeln!(self.stdin, "{c}").unwrap();
        self.stdin.flush().unwrap();
        let mut line = String::new();
        self.stdout.read_line(&mut line).unwrap();
        line.trim().to_string()
    }

    fn set_counts(&mut self, counts: [i32; 3]) {
        for (ch, c) in counts.iter().enumerate() {
            assert_eq!(self.cmd(&format!("hx {ch} {c}")), "ok");
        }
    }

    /// Duty measured on the three spring pins and the pump pin since the last call.
    fn pwm(&mut self) -> ([f64; 3], f64) {
        let (springs, pump, _) = self.pwm_fan();
        (springs, pump)
    }

    /// The same and the fan pin's duty.
    fn pwm_fan(&mut self) -> ([f64; 3], f64, f64) {
        let line = self.cmd("pwm");
        let v: Vec<f64> = line
            .split_whitespace()
            .skip(1)
            .map(|s| s.parse().unwrap())
            .collect();
        // "pwm D0 D1 D2 PUMP WINDOW_US FAN"
        ([v[0], v[1], v[2]], v[3], v[5])
    }

    fn robot(&self, config: ArduinoConfig) -> ArduinoRobot {
        // The firmware needs a moment after power-on; hello retries cover it.
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            match ArduinoRobot::open(&self.pty, config.clone()) {
                Ok(r) => return r,
                Err(e) if Instant::now() > deadline => panic!("cannot open the emulator: {e}"),
                Err(_) => std::thread::sleep(Duration::from_millis(100)),
            }
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = writeln!(self.stdin, "quit");
        let _ = self.stdin.flush();
        let deadline = Instant::now() + Duration::from_secs(1);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Generous timeouts: simavr may run slower than real time on a loaded machine. No
/// keep-alive thread: these tests play a host that is silent between its calls, to test the
/// firmware's own watchdog (the keep-alive has tests of its own below).
fn test_config() -> ArduinoConfig {
    ArduinoConfig {
        response_timeout: Duration::from_millis(1500),
        telemetry_timeout: Duration::from_millis(500),
        keep_alive: false,
        ..ArduinoConfig::default()
    }
}

/// Keeps the watchdog fed (heartbeats) until `d` has passed on the firmware's clock, which
/// lags the wall clock when simavr cannot keep up on a loaded machine.
fn hold(robot: &mut ArduinoRobot, d: Duration) {
    let start = robot
        .next_telemetry(Duration::from_secs(2))
        .unwrap()
        .timestamp_us;
    loop {
        let t = robot.now_s() + 0.02;
        robot.wait_until(t).unwrap();
        let now = robot
            .next_telemetry(Duration::from_secs(2))
            .unwrap()
            .timestamp_us;
        if u128::from(now.wrapping_sub(start)) >= d.as_micros() {
            return;
        }
    }
}

#[test]
fn hello_reports_firmware_and_protocol_version() {
    let _g = serial();
    let emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    let h = robot.hello().unwrap();
    assert_eq!(h.firmware_version, [0, 2, 0]);
    // The default build has no fan fitted (`make FAN=1` builds build/smarod-fan.elf).
    assert_eq!(h.features, 0);
    assert!(!robot.has_fan());
    assert_eq!(h.protocol_version, 1);
    assert_eq!(h.channels, 3);
    assert_eq!(h.telemetry_hz, 50);
    assert_eq!(h.watchdog_ms, 250);
    assert_eq!(h.duty_cap, 9000);
    // A fresh EEPROM holds no calibration.
    assert_eq!(h.calibration_stored, 0);
}

#[test]
fn telemetry_arrives_at_50_hz_with_the_emulated_counts() {
    let _g = serial();
    let mut emu = Emulator::start();
    emu.set_counts([120_000, -3_000, 8_388_000]);
    let mut robot = emu.robot(test_config());
    let first = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    // `next_telemetry` returns the newest frame; count the frames after `first` from here (on
    // a loaded machine frames arrive during the set-up too, and counting from the first of
    // those read 51 Hz).
    let counted_at_first = robot.counters().telemetry;
    let mut last = first;
    let mut frames = 0;
    while frames < 50 {
        robot.heartbeat().unwrap();
        last = robot.next_telemetry(Duration::from_secs(1)).unwrap();
        frames = robot.counters().telemetry - counted_at_first;
    }
    let span_s = f64::from(last.timestamp_us.wrapping_sub(first.timestamp_us)) * 1e-6;
    let rate_hz = frames as f64 / span_s;
    eprintln!("measured: telemetry {rate_hz:.3} Hz over {frames} frames");
    assert!(
        (rate_hz - 50.0).abs() < 0.5,
        "telemetry at {rate_hz:.2} Hz (firmware clock)"
    );
    assert_eq!(robot.counters().telemetry_lost, 0);
    assert_eq!(last.raw_counts, [120_000, -3_000, 8_388_000]);
    // Default calibration: offset 0, 1 uN per count.
    assert_eq!(last.tension_un, [120_000, -3_000, 8_388_000]);
    assert_eq!(last.flags & StatusFlags::SENSOR_FAULT, 0);
}

#[test]
fn measured_pwm_duty_matches_the_command_within_one_percent() {
    let _g = serial();
    let mut emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    for duties in [[0.25, 0.5, 0.75], [0.1, 0.9, 0.0], [0.0, 0.33, 0.6]] {
        robot.set_duties(duties).unwrap();
        hold(&mut robot, Duration::from_millis(60));
        emu.pwm();
        hold(&mut robot, Duration::from_millis(300));
        let (measured, _) = emu.pwm();
        eprintln!("measured: duty {duties:?} -> {measured:?}");
        for i in 0..3 {
            assert!(
                (measured[i] - duties[i]).abs() <= 0.01,
                "spring {i}: commanded {}, measured {:.4}",
                duties[i],
                measured[i]
            );
        }
        let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
        for i in 0..3 {
            assert_eq!(t.duty[i], (duties[i] * 10_000.0).round() as u16);
        }
    }
}

#[test]
fn duty_above_the_cap_is_limited_and_flagged() {
    let _g = serial();
    let mut emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    robot.set_duties([1.0, 0.95, 0.2]).unwrap();
    hold(&mut robot, Duration::from_millis(60));
    emu.pwm();
    hold(&mut robot, Duration::from_millis(250));
    let (measured, _) = emu.pwm();
    assert!((measured[0] - 0.9).abs() <= 0.01, "measured {measured:?}");
    assert!((measured[1] - 0.9).abs() <= 0.01, "measured {measured:?}");
    assert!((measured[2] - 0.2).abs() <= 0.01, "measured {measured:?}");
    let m = robot.read().unwrap();
    assert!(m.status.contains(StatusFlags::DUTY_CAPPED));
    // Out-of-range duties never reach the line.
    let e = robot.set_duties([1.2, 0.0, 0.0]).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::OutOfRange);
    let e = robot.set_duties([f64::NAN, 0.0, 0.0]).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::OutOfRange);
}

#[test]
fn tare_zeroes_the_current_reading() {
    let _g = serial();
    let mut emu = Emulator::start();
    emu.set_counts([50_000, 60_000, -70_000]);
    let mut robot = emu.robot(test_config());
    hold(&mut robot, Duration::from_millis(200));
    robot.tare().unwrap();
    let m = robot.read().unwrap();
    hold(&mut robot, Duration::from_millis(60));
    assert_eq!(
        robot.read().unwrap().tensions_n,
        [0.0; 3],
        "first read {m:?}"
    );
    emu.set_counts([51_000, 60_000, -69_500]);
    hold(&mut robot, Duration::from_millis(150));
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_eq!(t.tension_un, [1000, 0, 500]);
    let c = robot.calibration(0).unwrap();
    assert_eq!(c.calibration.offset_counts, 50_000);
    assert_eq!(c.source, 2);
}

#[test]
fn calibration_survives_a_reset() {
    let _g = serial();
    let mut emu = Emulator::start();
    emu.set_counts([10_000, 20_000, 30_000]);
    let mut robot = emu.robot(test_config());
    let cals = [
        Calibration {
            offset_counts: 1_000,
            scale_un_per_count: 2.5,
        },
        Calibration {
            offset_counts: -2_000,
            scale_un_per_count: 0.5,
        },
        Calibration {
            offset_counts: 30_000,
            scale_un_per_count: 7.25,
        },
    ];
    for (ch, c) in cals.iter().enumerate() {
        robot.set_calibration(ch as u8, *c).unwrap();
    }
    // Through the firmware's own reboot (hardware watchdog reset) ...
    let h = robot.reboot().unwrap();
    assert_eq!(
        h.reset_cause & 0x08,
        0x08,
        "reset cause {:#x} is not the watchdog",
        h.reset_cause
    );
    assert_eq!(h.calibration_stored, 0b111);
    // ... and through the reset pin.
    assert_eq!(emu.cmd("reset"), "ok");
    std::thread::sleep(Duration::from_millis(300));
    let h = robot.hello().unwrap();
    assert_eq!(
        h.reset_cause & 0x02,
        0x02,
        "reset cause {:#x} is not external",
        h.reset_cause
    );
    for (ch, c) in cals.iter().enumerate() {
        let r = robot.calibration(ch as u8).unwrap();
        assert_eq!(r.calibration, *c);
        assert_eq!(r.source, 1);
    }
    hold(&mut robot, Duration::from_millis(200));
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    // Channel 3 read (30000 >> 5 − 30000) · 7.25 = −210707 µN here while the harness's reset
    // left its DOUT pin low (simavr dropped the repeated raise of 1), so the firmware read it
    // in the middle of a conversion.
    assert_eq!(t.tension_un, [22_500, 11_000, 0]);
}

/// The HX711s do not reset with the MCU. One caught in the middle of a readout (10 of its 24
/// bits clocked out) would hand the rest of that word, padded with ones, to the rebooted
/// firmware as a reading; the firmware power-cycles the converters at boot, so a reading after
/// a reset is always a whole conversion. The converter is stalled as well, so that no later
/// conversion can overwrite what the first read after the boot got.
#[test]
fn a_reset_in_the_middle_of_a_readout_gives_no_torn_reading() {
    let _g = serial();
    let mut emu = Emulator::start();
    let counts = [10_000, -20_000, 300_000];
    emu.set_counts(counts);
    let mut robot = emu.robot(test_config());
    hold(&mut robot, Duration::from_millis(100));
    assert_eq!(emu.cmd("hxstall 1 1"), "ok");
    assert_eq!(emu.cmd("reset-midread 1 10"), "ok");
    std::thread::sleep(Duration::from_millis(300));
    let h = robot.hello().unwrap();
    assert_eq!(
        h.reset_cause & 0x02,
        0x02,
        "reset cause {:#x}",
        h.reset_cause
    );
    for _ in 0..10 {
        robot.heartbeat().unwrap();
        let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
        // Channel 1 has had no whole conversion since the boot: it reports none.
        assert_eq!(t.raw_counts[1], 0, "torn reading {:?}", t.raw_counts);
        assert_eq!([t.raw_counts[0], t.raw_counts[2]], [counts[0], counts[2]]);
    }
}

#[test]
fn watchdog_cuts_pwm_after_silence() {
    let _g = serial();
    let mut emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    robot.set_pump(false).unwrap();
    robot.set_duties([0.5, 0.5, 0.5]).unwrap();
    robot.set_pump(true).unwrap();
    hold(&mut robot, Duration::from_millis(60));
    emu.pwm();
    // Heartbeats keep it alive well past the 250 ms watchdog.
    hold(&mut robot, Duration::from_millis(600));
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_eq!(t.duty, [5000; 3]);
    assert_eq!(t.flags & StatusFlags::WATCHDOG_TRIPPED, 0);
    let (alive, pump) = emu.pwm();
    assert!(alive.iter().all(|d| (d - 0.5).abs() < 0.01), "{alive:?}");
    assert!(pump > 0.99);
    let t_last_cmd = t.timestamp_us;
    // Silence: read telemetry only, send nothing.
    let mut tripped_at = None;
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
        if t.flags & StatusFlags::WATCHDOG_TRIPPED != 0 {
            assert_eq!(t.duty, [0; 3]);
            tripped_at = Some(t.timestamp_us);
            break;
        }
    }
    let tripped_at = tripped_at.expect("the watchdog never tripped");
    let after_ms = f64::from(tripped_at.wrapping_sub(t_last_cmd)) * 1e-3;
    eprintln!("measured: watchdog flag {after_ms:.1} ms after the last pre-silence telemetry");
    // The last command was sent before `t` was stamped, so the trip comes <= 250 ms + one
    // telemetry period after it.
    assert!(
        after_ms <= 250.0 + 20.0 + 1.0,
        "tripped {after_ms:.1} ms after the last frame"
    );
    emu.pwm();
    std::thread::sleep(Duration::from_millis(200));
    let (off, pump) = emu.pwm();
    assert_eq!(off, [0.0; 3]);
    assert_eq!(pump, 0.0);
    // A new duty command re-arms it.
    robot.set_duties([0.2, 0.0, 0.0]).unwrap();
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_eq!(t.flags & StatusFlags::WATCHDOG_TRIPPED, 0);
    assert_eq!(t.duty, [2000, 0, 0]);
}

#[test]
fn the_fan_build_drives_its_fan_pin_and_a_watchdog_trip_switches_it_off() {
    let _g = serial();
    let mut emu = Emulator::start_build(true);
    let mut robot = emu.robot(test_config());
    assert_eq!(
        robot.identity().features,
        smarod_hal_arduino::message::feature::FAN
    );
    assert!(robot.has_fan());
    robot.set_duties([0.0; 3]).unwrap();
    robot.set_fan(0.4).unwrap();
    hold(&mut robot, Duration::from_millis(60));
    emu.pwm();
    hold(&mut robot, Duration::from_millis(600));
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_ne!(t.flags & smarod_hal_arduino::message::status::FAN_ON, 0);
    let (springs, pump, fan) = emu.pwm_fan();
    eprintln!("measured: fan pin duty {fan:.4} for 0.4 over 0.6 s");
    // The same duty again is not sent again (the loop sets the fan every cycle).
    let before = robot.firmware_stats().unwrap().rx_frames;
    robot.set_fan(0.4).unwrap();
    // Only the second GET_STATS reached the firmware.
    assert_eq!(robot.firmware_stats().unwrap().rx_frames, before + 1);
    // 30 software-PWM periods of 20 ms: within a few loop passes of 40 %.
    assert!((fan - 0.4).abs() < 0.01, "fan {fan}");
    assert_eq!((springs, pump), ([0.0; 3], 0.0));
    assert!(matches!(
        robot.set_fan(1.5),
        Err(ArduinoError::OutOfRange { .. })
    ));
    // Silence: the watchdog switches the fan off with the rest.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
        if t.flags & StatusFlags::WATCHDOG_TRIPPED != 0 {
            assert_eq!(t.flags & smarod_hal_arduino::message::status::FAN_ON, 0);
            break;
        }
        assert!(Instant::now() < deadline, "the watchdog never tripped");
    }
    emu.pwm();
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(emu.pwm_fan().2, 0.0);
    // New duties do not bring it back (the trip forgot it); SET_FAN does.
    robot.set_duties([0.0; 3]).unwrap();
    hold(&mut robot, Duration::from_millis(100));
    emu.pwm();
    hold(&mut robot, Duration::from_millis(200));
    assert_eq!(emu.pwm_fan().2, 0.0);
    robot.set_fan(1.0).unwrap();
    hold(&mut robot, Duration::from_millis(60));
    emu.pwm();
    hold(&mut robot, Duration::from_millis(200));
    assert!(emu.pwm_fan().2 > 0.99);
}

#[test]
fn without_a_fan_fitted_set_fan_accepts_only_off() {
    let _g = serial();
    let emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    assert!(!robot.has_fan());
    robot.set_fan(0.0).unwrap();
    let e = robot.set_fan(0.5).unwrap_err();
    assert!(e.to_string().contains("no fan"), "{e}");
    // Sent raw, the firmware refuses it too.
    assert!(matches!(
        robot.request(Request::SetFan(5000)),
        Err(ArduinoError::Nack {
            code: NackCode::OutOfRange,
            ..
        })
    ));
}

#[test]
fn heat_limit_switches_a_spring_off() {
    let _g = serial();
    let emu = Emulator::start();
    let mut cfg = test_config();
    cfg.firmware = Some(FirmwareConfig {
        max_heat_ms: 300,
        ..FirmwareConfig::default()
    });
    let mut robot = emu.robot(cfg);
    robot.set_duties([0.8, 0.3, 0.0]).unwrap();
    hold(&mut robot, Duration::from_millis(600));
    let m = robot.read().unwrap();
    assert!(m.status.contains(StatusFlags::HEAT_LIMIT));
    let t = robot.latest_telemetry().unwrap();
    assert_eq!(
        t.duty,
        [0, 3000, 0],
        "spring 1 above the 50 % threshold is off, 2 is not"
    );
    assert_eq!(t.channel_faults & 0x70, 0x10);
    // Commanding a duty below the threshold re-arms the spring.
    robot.set_duties([0.2, 0.3, 0.0]).unwrap();
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_eq!(t.duty, [2000, 3000, 0]);
    assert_eq!(t.flags & StatusFlags::HEAT_LIMIT, 0);
}

#[test]
fn stalled_load_cell_is_a_sensor_fault() {
    let _g = serial();
    let mut emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    hold(&mut robot, Duration::from_millis(100));
    assert!(
        !robot
            .read()
            .unwrap()
            .status
            .contains(StatusFlags::SENSOR_FAULT)
    );
    assert_eq!(emu.cmd("hxstall 1 1"), "ok");
    hold(&mut robot, Duration::from_millis(400));
    let m = robot.read().unwrap();
    assert!(m.status.contains(StatusFlags::SENSOR_FAULT));
    assert_eq!(
        robot.latest_telemetry().unwrap().channel_faults & 0x07,
        0b010
    );
    // A tare of the stalled cell is refused with a sensor fault.
    let e = robot.tare().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::SensorFault);
}

fn wire(req: Request, seq: u8) -> Vec<u8> {
    let mut p = [0u8; MAX_PAYLOAD];
    let n = req.encode(seq, &mut p);
    let mut w = [0u8; MAX_WIRE];
    let len = frame::encode(&p[..n], &mut w).unwrap();
    w[..len].to_vec()
}

#[test]
fn garbage_on_the_line_is_counted_and_survived() {
    let _g = serial();
    let emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    let before = robot.firmware_stats().unwrap();
    let mut rng = 0x1234_5678_u32;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 17;
        rng ^= rng << 5;
        rng
    };
    let good = wire(Request::SetDuties([1000, 2000, 3000]), 201);
    let mut expected_bad = 0u32;
    // 40 frames with one bit flipped (in the body, not the delimiter).
    for _ in 0..40 {
        let mut f = good.clone();
        let i = (next() as usize) % (f.len() - 1);
        f[i] ^= 1 << (next() % 8);
        if f[i] == 0 {
            f[i] = 0x55; // a flip that made a delimiter would split the frame: keep one frame
        }
        robot.write_raw(&f).unwrap();
        expected_bad += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    // 20 truncated frames (cut before their end, then a delimiter).
    for k in 0..20 {
        let cut = 1 + k % (good.len() - 2);
        let mut f = good[..cut].to_vec();
        f.push(0);
        robot.write_raw(&f).unwrap();
        expected_bad += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    // 10 oversized frames.
    for _ in 0..10 {
        let mut f: Vec<u8> = (0..100).map(|_| (next() % 255 + 1) as u8).collect();
        f.push(0);
        robot.write_raw(&f).unwrap();
        expected_bad += 1;
        std::thread::sleep(Duration::from_millis(10));
    }
    // 2000 random bytes (zeros included), in bursts.
    for _ in 0..20 {
        let f: Vec<u8> = (0..100).map(|_| next() as u8).collect();
        robot.write_raw(&f).unwrap();
        std::thread::sleep(Duration::from_millis(12));
    }
    robot.write_raw(&[0]).unwrap();
    // Intact frames the firmware must refuse with the right code.
    // An intact frame of an unknown protocol version (seq 200, far from the robot's own).
    let mut p = [0u8; MAX_PAYLOAD];
    let n = Request::Hello.encode(200, &mut p);
    p[0] = 7;
    let mut w = [0u8; MAX_WIRE];
    let len = frame::encode(&p[..n], &mut w).unwrap();
    let bad_version = w[..len].to_vec();
    robot.write_raw(&bad_version).unwrap();
    // Still alive, and every malformed frame was counted.
    std::thread::sleep(Duration::from_millis(200));
    let h = robot.hello().unwrap();
    assert_eq!(h.protocol_version, 1);
    let after = robot.firmware_stats().unwrap();
    let counted = after.rx_errors() - before.rx_errors();
    eprintln!(
        "measured: {expected_bad} malformed frames + 2000 random bytes -> {counted} counted: {after:?}; host {:?}",
        robot.counters()
    );
    assert!(
        counted >= expected_bad,
        "firmware counted {counted} bad frames, {expected_bad} were sent (+ random bytes): {after:?}"
    );
    assert!(after.rx_crc - before.rx_crc >= 30, "{after:?}");
    assert!(after.rx_oversize - before.rx_oversize >= 10, "{after:?}");
    assert!(after.rx_rejected > before.rx_rejected, "{after:?}");
    assert_eq!(
        after.rx_overflow, 0,
        "the receive buffer overflowed: {after:?}"
    );
    // The host saw the NACKs and resynchronised: a request right after the garbage works.
    assert!(robot.counters().nacks > 0);
    let e = robot
        .request(Request::SetDuties([20_000, 0, 0]))
        .unwrap_err();
    assert!(
        matches!(
            e,
            ArduinoError::Nack {
                code: NackCode::OutOfRange,
                ..
            }
        ),
        "{e}"
    );
    robot.set_duties([0.1, 0.1, 0.1]).unwrap();
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_eq!(t.duty, [1000; 3]);
}

#[test]
fn reopening_the_port_after_it_closed_works() {
    let _g = serial();
    let emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    robot.set_duties([0.1, 0.0, 0.0]).unwrap();
    drop(robot);
    let mut robot = emu.robot(test_config());
    robot.set_duties([0.2, 0.0, 0.0]).unwrap();
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_eq!(t.duty[0], 2000);
}

#[test]
fn robot_reconnects_after_the_port_goes_away() {
    let _g = serial();
    let mut emu = Emulator::start();
    // A stable name for a changing device, as udev's /dev/serial/by-id links are.
    let link = std::env::temp_dir().join(format!("smarod-emulator-{}", std::process::id()));
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&emu.pty, &link).unwrap();
    let mut robot = ArduinoRobot::open(link.to_str().unwrap(), test_config()).unwrap();
    robot.set_duties([0.1, 0.0, 0.0]).unwrap();
    // The device goes away and comes back under a new pty.
    let line = emu.cmd("hangup");
    let new_pty = line.strip_prefix("pty ").unwrap().to_string();
    let mut saw_link_lost = false;
    for _ in 0..20 {
        match robot.read() {
            Err(e) if e.kind() == ErrorKind::LinkLost => {
                saw_link_lost = true;
                break;
            }
            _ => std::thread::sleep(Duration::from_millis(20)),
        }
    }
    assert!(saw_link_lost, "the host never noticed the port going away");
    std::fs::remove_file(&link).unwrap();
    std::os::unix::fs::symlink(&new_pty, &link).unwrap();
    robot.set_duties([0.3, 0.0, 0.0]).unwrap();
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_eq!(t.duty[0], 3000);
    assert_eq!(robot.counters().reconnects, 1);
    let _ = std::fs::remove_file(&link);
}

#[test]
fn a_tare_stays_in_ram_when_another_cell_is_calibrated() {
    let _g = serial();
    let mut emu = Emulator::start();
    emu.set_counts([40_000, 50_000, 60_000]);
    let mut robot = emu.robot(test_config());
    hold(&mut robot, Duration::from_millis(200));
    robot.tare().unwrap();
    assert_eq!(robot.calibration(0).unwrap().source, 2);
    let c1 = Calibration {
        offset_counts: -300,
        scale_un_per_count: 2.0,
    };
    robot.set_calibration(1, c1).unwrap();
    // Still tared in RAM ...
    let r0 = robot.calibration(0).unwrap();
    assert_eq!((r0.source, r0.calibration.offset_counts), (2, 40_000));
    // ... but not in EEPROM: after a reset cell 0 is back on the default, cell 1 stored.
    assert_eq!(emu.cmd("reset"), "ok");
    std::thread::sleep(Duration::from_millis(300));
    let h = robot.hello().unwrap();
    assert_eq!(h.calibration_stored, 0b010);
    let r0 = robot.calibration(0).unwrap();
    assert_eq!((r0.source, r0.calibration.offset_counts), (0, 0), "{r0:?}");
    let r2 = robot.calibration(2).unwrap();
    assert_eq!((r2.source, r2.calibration.offset_counts), (0, 0), "{r2:?}");
    let r1 = robot.calibration(1).unwrap();
    assert_eq!((r1.source, r1.calibration), (1, c1));
}

/// Silence until the firmware reports a watchdog trip (telemetry only, nothing sent), for at
/// most 1 s of the firmware's clock (which lags the wall clock on a loaded machine).
fn wait_for_trip(robot: &mut ArduinoRobot) {
    let start = robot
        .next_telemetry(Duration::from_secs(5))
        .unwrap()
        .timestamp_us;
    loop {
        let t = robot.next_telemetry(Duration::from_secs(5)).unwrap();
        if t.flags & StatusFlags::WATCHDOG_TRIPPED != 0 {
            return;
        }
        assert!(
            t.timestamp_us.wrapping_sub(start) < 1_000_000,
            "the watchdog never tripped in 1 s of firmware time"
        );
    }
}

const PUMP_ON_FLAG: u16 = 1 << 8;

#[test]
fn after_a_watchdog_trip_the_pump_waits_for_set_pump_and_set_duties() {
    let _g = serial();
    let mut emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    robot.set_duties([0.3, 0.0, 0.0]).unwrap();
    robot.set_pump(true).unwrap();
    hold(&mut robot, Duration::from_millis(100));
    wait_for_trip(&mut robot);
    // New duties bring the springs back, not the pump: the trip forgot it.
    robot.set_duties([0.3, 0.0, 0.0]).unwrap();
    hold(&mut robot, Duration::from_millis(60));
    emu.pwm();
    hold(&mut robot, Duration::from_millis(100));
    let (d, pump) = emu.pwm();
    assert!(
        (d[0] - 0.3).abs() < 0.01 && pump == 0.0,
        "{d:?} pump {pump}"
    );
    // A SET_PUMP during a trip is acknowledged and held until the next SET_DUTIES.
    wait_for_trip(&mut robot);
    robot.set_pump(true).unwrap();
    emu.pwm();
    std::thread::sleep(Duration::from_millis(100));
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    let (_, pump) = emu.pwm();
    assert_eq!(pump, 0.0);
    assert_eq!(t.flags & PUMP_ON_FLAG, 0);
    robot.set_duties([0.1, 0.0, 0.0]).unwrap();
    hold(&mut robot, Duration::from_millis(60));
    emu.pwm();
    hold(&mut robot, Duration::from_millis(100));
    let (_, pump) = emu.pwm();
    assert!(pump > 0.99, "pump {pump}");
    let t = robot.next_telemetry(Duration::from_secs(1)).unwrap();
    assert_ne!(t.flags & PUMP_ON_FLAG, 0);
}

#[test]
fn thirty_hellos_back_to_back_get_thirty_answers() {
    let _g = serial();
    let emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    let before = robot.firmware_stats().unwrap();
    let mut burst = Vec::new();
    for seq in 100..130u8 {
        burst.extend(wire(Request::Hello, seq));
    }
    robot.write_raw(&burst).unwrap();
    let mut seqs = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(3);
    while seqs.len() < 30 && Instant::now() < deadline {
        if let Some((seq, r)) = robot.next_answer(Duration::from_millis(100)).unwrap() {
            if matches!(r, smarod_hal_arduino::message::Response::Hello(_)) {
                seqs.push(seq);
            }
        }
    }
    eprintln!("measured: 30 HELLOs in one write -> {} answers", seqs.len());
    assert_eq!(seqs, (100..130u8).collect::<Vec<_>>());
    let after = robot.firmware_stats().unwrap();
    assert_eq!(after.rx_overflow, before.rx_overflow);
}

#[test]
fn the_watchdog_does_not_trip_before_the_first_command() {
    let _g = serial();
    let emu = Emulator::start();
    let mut robot = emu.robot(test_config());
    let first = robot.next_telemetry(Duration::from_secs(2)).unwrap();
    let mut last = first;
    // 600 ms of firmware time after boot with nothing commanded (a hello only).
    while last.timestamp_us.wrapping_sub(first.timestamp_us) < 600_000 {
        last = robot.next_telemetry(Duration::from_secs(1)).unwrap();
        assert_eq!(
            last.flags & StatusFlags::WATCHDOG_TRIPPED,
            0,
            "tripped at {} us",
            last.timestamp_us
        );
    }
    // The first command arms it.
    robot.set_pump(false).unwrap();
    wait_for_trip(&mut robot);
}

#[test]
fn the_keep_alive_serves_the_link_while_the_host_waits_elsewhere() {
    let _g = serial();
    let mut emu = Emulator::start();
    let mut robot = emu.robot(ArduinoConfig {
        keep_alive: true,
        ..test_config()
    });
    assert!(robot.keep_alive_running());
    robot.set_duties([0.4, 0.0, 0.3]).unwrap();
    robot.set_pump(true).unwrap();
    let t0 = robot.next_telemetry(Duration::from_secs(2)).unwrap();
    emu.pwm();
    // An operator prompt: the host does nothing with the robot for 1.2 s of the firmware's
    // clock (more wall time when simavr runs slower than real time); it only looks at the
    // latest telemetry, which the keep-alive thread keeps reading.
    let wall = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(50));
        let t = robot.latest_telemetry().unwrap();
        if t.timestamp_us.wrapping_sub(t0.timestamp_us) >= 1_200_000 {
            break;
        }
        assert!(
            wall.elapsed() < Duration::from_secs(30),
            "the telemetry stopped at {} us",
            t.timestamp_us
        );
    }
    let (duty, pump) = emu.pwm();
    let m = robot.read().unwrap();
    let t = robot.latest_telemetry().unwrap();
    let counters = robot.counters();
    eprintln!(
        "measured: after 1.2 s away (firmware clock; {:.2} s wall) duties {duty:?} pump \
         {pump:.2}, {} keep-alive heartbeats",
        wall.elapsed().as_secs_f64(),
        counters.keep_alive_heartbeats,
    );
    assert!((duty[0] - 0.4).abs() < 0.01 && duty[1] < 0.01 && (duty[2] - 0.3).abs() < 0.01);
    assert!(pump > 0.99, "pump duty {pump}");
    assert!(!m.status.contains(StatusFlags::WATCHDOG_TRIPPED));
    assert_eq!(t.duty, [4000, 0, 3000]);
    assert_eq!(counters.watchdog_trips, 0);
    assert!(counters.keep_alive_heartbeats > 0);
    // The telemetry stayed fresh: read() found a frame under telemetry_timeout old.
    assert!(counters.telemetry > 0);
    // Requests still get their own answers while the thread sends heartbeats.
    for _ in 0..20 {
        let s = robot.firmware_stats().unwrap();
        assert_eq!(s.rx_errors(), 0);
        robot.hello().unwrap();
    }
    drop(robot);
    // Drop switched the outputs off and stopped the thread.
    emu.pwm();
    std::thread::sleep(Duration::from_millis(100));
    let (off, pump) = emu.pwm();
    assert_eq!(off, [0.0; 3]);
    assert_eq!(pump, 0.0);
}

#[test]
fn a_trip_the_firmware_cleared_still_reaches_the_next_read() {
    let _g = serial();
    let emu = Emulator::start();
    // Heartbeats too rare for the 250 ms watchdog (even when simavr runs at a third of real
    // time): it trips while the keep-alive runs.
    let mut robot = emu.robot(ArduinoConfig {
        keep_alive: true,
        heartbeat_interval: Duration::from_secs(3),
        ..test_config()
    });
    robot.set_duties([0.3, 0.0, 0.0]).unwrap();
    let _ = robot.read().unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    while robot.counters().watchdog_trips == 0 {
        assert!(Instant::now() < deadline, "the watchdog never tripped");
        std::thread::sleep(Duration::from_millis(20));
    }
    // The keep-alive's heartbeat (one within 3 s) did not clear the trip ...
    std::thread::sleep(Duration::from_millis(3500));
    assert!(robot.counters().keep_alive_heartbeats > 0);
    let t = robot.latest_telemetry().unwrap();
    assert_ne!(t.flags & StatusFlags::WATCHDOG_TRIPPED, 0);
    assert_eq!(t.duty, [0; 3]);
    // ... the caller's SET_DUTIES does, in the firmware; the host still reports it once.
    robot.set_duties([0.3, 0.0, 0.0]).unwrap();
    let fresh = robot.next_telemetry(Duration::from_secs(2)).unwrap();
    assert_eq!(fresh.flags & StatusFlags::WATCHDOG_TRIPPED, 0);
    assert!(
        robot
            .read()
            .unwrap()
            .status
            .contains(StatusFlags::WATCHDOG_TRIPPED)
    );
    assert!(
        !robot
            .read()
            .unwrap()
            .status
            .contains(StatusFlags::WATCHDOG_TRIPPED)
    );
}
