//! The link, the operator and the faults through the twin (the firmware in simavr on the
//! simulated plant): a host waiting at a prompt keeps the firmware's outputs on, the plant's
//! faults reach the firmware, and a host that is really gone (USB pulled) has every output off
//! within the firmware's 250 ms. The twin builds the firmware and the harness with make
//! (scripts/install-firmware-deps installs them). One twin at a time: simavr runs in real
//! time on a 2-core machine.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use smarod_controller::{Hardware, StatusFlags};
use smarod_hal_arduino::{ArduinoConfig, ArduinoRobot};
use smarod_sim_plant::{PlantConfig, SimPlant};
use smarod_twin::{OutputEdge, Twin, TwinConfig};

fn serial() -> MutexGuard<'static, ()> {
    static M: Mutex<()> = Mutex::new(());
    M.lock().unwrap_or_else(|e| e.into_inner())
}

/// Generous timeouts: simavr runs slower than real time on a loaded machine.
fn host_config(keep_alive: bool) -> ArduinoConfig {
    ArduinoConfig {
        response_timeout: Duration::from_millis(1500),
        telemetry_timeout: Duration::from_millis(1500),
        boot_timeout: Duration::from_secs(5),
        keep_alive,
        ..ArduinoConfig::default()
    }
}

fn plant(toml: &str) -> SimPlant {
    SimPlant::new(PlantConfig::from_toml(toml).unwrap(), 3).unwrap()
}

/// Waits `d` of the emulator's clock (the firmware's time), feeding the watchdog.
fn hold(robot: &mut ArduinoRobot, d: f64) {
    let t = robot.now_s() + d;
    robot.wait_until(t).unwrap();
}

/// A prompt of `prompt_s` (wall time) while the springs heat: the watchdog trips the host
/// saw, the duties the firmware applies after the prompt (telemetry, parts per 10 000), and
/// the pins' edges.
fn prompt(keep_alive: bool, prompt_s: f64) -> (u64, [u16; 3], Vec<OutputEdge>) {
    let twin = Twin::start(plant(""), &TwinConfig::default()).unwrap();
    let mut robot = ArduinoRobot::open(&twin.pty(), host_config(keep_alive)).unwrap();
    robot.set_duties([0.5, 0.1, 0.1]).unwrap();
    hold(&mut robot, 0.5);
    // The operator places 20 g and presses Enter after prompt_s: the host waits at the prompt.
    twin.place_load_kg(0.02, prompt_s).unwrap();
    let m = robot.read().unwrap();
    let duties = robot.latest_telemetry().unwrap().duty;
    let trips = robot.counters().watchdog_trips;
    assert_eq!(
        m.status.contains(StatusFlags::WATCHDOG_TRIPPED),
        trips > 0,
        "read() reports the trip the counters saw"
    );
    let edges = twin.output_edges();
    drop(robot);
    twin.stop().unwrap();
    (trips, duties, edges)
}

#[test]
fn a_prompt_cuts_the_heating_without_the_keep_alive_and_not_with_it() {
    let _g = serial();
    // The old host (heartbeats only inside wait_until): the firmware trips during the prompt.
    let (trips, duties, edges) = prompt(false, 3.0);
    eprintln!(
        "measured: no keep-alive, 3 s prompt: {trips} trip(s), duties {duties:?} at Enter, edges {edges:?}"
    );
    assert_eq!(trips, 1);
    assert_eq!(duties, [0; 3]);
    assert!(edges.iter().any(|e| !e.on));
    // With the keep-alive: the duties stay, no trip, the pins never went off.
    let (trips, duties, edges) = prompt(true, 3.0);
    eprintln!(
        "measured: keep-alive, 3 s prompt: {trips} trip(s), duties {duties:?} at Enter, edges {edges:?}"
    );
    assert_eq!(trips, 0);
    assert_eq!(duties, [5000, 1000, 1000]);
    assert!(edges.iter().all(|e| e.on), "{edges:?}");
}

#[test]
fn an_unplugged_cell_is_the_firmwares_sensor_fault_and_a_stalled_one_repeats_its_counts() {
    let _g = serial();
    let twin = Twin::start(
        plant(
            "[[faults]]\nkind = \"cell-unplugged\"\nspring = 2\nat_s = 1.5\n\n\
             [[faults]]\nkind = \"cell-stall\"\nspring = 3\nat_s = 1.5\n",
        ),
        &TwinConfig::default(),
    )
    .unwrap();
    let mut robot = ArduinoRobot::open(&twin.pty(), host_config(true)).unwrap();
    robot.set_duties([0.3, 0.3, 0.3]).unwrap();
    let mut detected = None;
    let mut stalled_counts = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        let t = robot.next_telemetry(Duration::from_secs(2)).unwrap();
        let at_s = f64::from(t.timestamp_us) * 1e-6;
        if at_s > 1.6 {
            stalled_counts.push(t.raw_counts[2]);
        }
        if detected.is_none() && t.flags & StatusFlags::SENSOR_FAULT != 0 {
            assert_eq!(t.channel_faults & 0b111, 0b010, "only cell 2 is faulty");
            detected = Some(at_s);
        }
        if at_s > 3.0 {
            break;
        }
        robot.set_duties([0.3, 0.3, 0.3]).unwrap();
    }
    let applied = twin.applied_faults();
    drop(robot);
    twin.stop().unwrap();
    let detected = detected.expect("the firmware never reported the unplugged cell");
    let unplugged = applied
        .iter()
        .find(|f| f.fault.kind.as_str() == "cell-unplugged")
        .unwrap();
    eprintln!(
        "measured: cell 2 unplugged at {:.3} s (applied at {:.3} s), firmware SENSOR_FAULT in telemetry at {detected:.3} s: {:.0} ms",
        unplugged.fault.at_s,
        unplugged.applied_at_s,
        (detected - unplugged.fault.at_s) * 1e3
    );
    // Applied at the first twin tick past the onset (ticks are 10 ms of wall time).
    assert!(unplugged.applied_at_s - unplugged.fault.at_s < 0.05);
    assert!(detected > unplugged.fault.at_s);
    assert!(detected - unplugged.fault.at_s < 0.3, "{detected}");
    // The stalled cell hands out one value, without noise (the firmware reads it).
    assert!(stalled_counts.len() > 20);
    assert!(
        stalled_counts.iter().all(|&c| c == stalled_counts[0]),
        "{stalled_counts:?}"
    );
}

#[test]
fn a_pulled_usb_link_has_every_output_off_within_the_watchdog() {
    let _g = serial();
    let config = TwinConfig {
        hangup_at_s: Some(2.0),
        ..TwinConfig::default()
    };
    let twin = Twin::start(plant(""), &config).unwrap();
    let mut robot = ArduinoRobot::open(&twin.pty(), host_config(true)).unwrap();
    robot.set_duties([0.5, 0.2, 0.2]).unwrap();
    robot.set_pump(true).unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    let err = loop {
        assert!(Instant::now() < deadline, "the link was never pulled");
        if let Err(e) = robot.read() {
            break e;
        }
        let t = robot.now_s() + 0.02;
        if let Err(e) = robot.wait_until(t) {
            break e;
        }
    };
    // Let the firmware trip and the twin record it.
    let wait = Instant::now() + Duration::from_secs(20);
    while twin.status().outputs_on && Instant::now() < wait {
        std::thread::sleep(Duration::from_millis(50));
    }
    let hangup_at = twin.status().hangup_at_s.unwrap();
    let off = twin.outputs_off_after(hangup_at).unwrap();
    drop(robot);
    twin.stop().unwrap();
    eprintln!(
        "measured: USB pulled at {hangup_at:.3} s (emulator), host error {err}, every output off at {off:.3} s: {:.0} ms",
        (off - hangup_at) * 1e3
    );
    assert!(off > hangup_at);
    // The firmware's watchdog counts 250 ms from the last byte it received, and at the pull
    // the emulated UART may still hold bytes the host wrote before it: simavr's receive FIFO
    // (64 entries) drains at 117 647 baud, 10 bits a byte, 5.4 ms when full (a host on a
    // loaded machine writes its frames in bursts; 252 ms measured so, docs/faults.md).
    let fifo_s = 64.0 * 10.0 / 117_647.0;
    assert!(
        off - hangup_at <= 0.25 + fifo_s,
        "{:.1} ms after the pull (watchdog 250 ms + a full UART FIFO {:.1} ms)",
        (off - hangup_at) * 1e3,
        fifo_s * 1e3
    );
}

#[test]
fn twin_weigh_refuses_a_list_of_loads_and_a_stray_operator_time() {
    let smarod = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_smarod"))
            .args(args)
            .output()
            .unwrap()
    };
    let out = smarod(&["weigh", "--backend", "twin", "--load-g", "20,95"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("20,95") && err.contains("one load per run"),
        "{err}"
    );
    let out = smarod(&["weigh", "--operator-s", "5"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--operator-s 5") && err.contains("--backend twin"),
        "{err}"
    );
    let out = smarod(&["weigh", "--backend", "twin", "--operator-s", "-1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("-1") && err.contains("0..=600"), "{err}");
    // Pulling the twin's link needs the twin.
    for cmd in [&["track", "--trajectory", "circle"][..], &["weigh"][..]] {
        let mut args = cmd.to_vec();
        args.extend(["--twin-hangup-at-s", "3"]);
        let out = smarod(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd:?}: {err}");
        assert!(
            err.contains("--twin-hangup-at-s 3") && err.contains("--backend twin"),
            "{err}"
        );
    }
}

/// `kill -SIG pid`.
fn signal(sig: &str, pid: u32) {
    let ok = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} {pid}");
}

#[test]
fn a_host_stopped_with_sigstop_has_the_outputs_off_within_250_ms_and_reports_the_trip() {
    let _g = serial();
    let twin = Twin::start(plant(""), &TwinConfig::default()).unwrap();
    let host = std::process::Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args([
            "track",
            "--port",
            &twin.pty(),
            "--trajectory",
            "circle",
            "--calibrate",
            "off",
            "--shakedown",
            "off",
            "--no-log",
            "--seed",
            "1",
            "--json",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Into the run: the springs have been heating for 2 s of the emulator's clock.
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        assert!(
            Instant::now() < deadline,
            "the host never switched the heating on"
        );
        let on_since = twin
            .output_edges()
            .iter()
            .rev()
            .find(|e| e.on)
            .map(|e| e.at_s);
        if on_since.is_some_and(|t| twin.status().emulator_time_s > t + 2.0) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // The emulator's clock just before the stop: the measured delay is an upper bound.
    let before = twin.emulator_time_s().unwrap();
    signal("-STOP", host.id());
    let stopped = Instant::now();
    // And just after it: the stop came between the two.
    let after = twin.emulator_time_s().unwrap();
    // 1 s stopped, and long enough for the firmware's clock to pass 0.6 s after the stop
    // when simavr runs slower than real time.
    while stopped.elapsed() < Duration::from_secs(1) || twin.status().emulator_time_s < before + 0.6
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let off = twin.outputs_off_after(before);
    let stop_s = stopped.elapsed().as_secs_f64();
    signal("-CONT", host.id());
    let out = host.wait_with_output().unwrap();
    let edges = twin.output_edges();
    twin.stop().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let off = off.unwrap_or_else(|| panic!("the outputs stayed on during the stop: {edges:?}"));
    eprintln!(
        "measured: host stopped between {before:.4} and {after:.4} s (emulator) for {stop_s:.2} s wall, every output off at {off:.4} s: {:.1} to {:.1} ms after the stop; host exit {:?}, stderr {err:?}",
        (off - after) * 1e3,
        (off - before) * 1e3,
        out.status.code()
    );
    // Against the earliest the stop can have been: the bound holds whatever the tick. The
    // firmware counts its 250 ms from the last byte it received, and bytes the host wrote just
    // before the stop may still be in the emulated UART's receive FIFO, as at a pulled link
    // (below): 252.5 ms measured so in a full suite run (session 13), 251 ms once before.
    let fifo_s = 64.0 * 10.0 / 117_647.0;
    assert!(
        off - before <= 0.25 + fifo_s,
        "{:.1} ms (watchdog 250 ms + a full UART FIFO {:.1} ms)",
        (off - before) * 1e3,
        fifo_s * 1e3
    );
    // The host's side (the lead's contract): exit 1, one stderr line naming the trip, and the
    // run's JSON with status "fault" and the trip in `faults`.
    assert_eq!(out.status.code(), Some(1), "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("fault: watchdog-trip"))
        .collect();
    assert_eq!(lines.len(), 1, "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "fault", "{v}");
    assert_eq!(v["faults"][0]["kind"], "watchdog-trip", "{v}");
}

/// `track --backend twin`: what the firmware's pins did is in the run's JSON (`twin`), and
/// through it a stalled cell and a pulled USB link each have every output off within 300 ms
/// of the onset (the twin bar), exit 1, one line, the log finished with the fault.
#[test]
fn track_through_the_twin_stops_on_a_stalled_cell_and_a_pulled_link_within_300_ms() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("stall.toml");
    std::fs::write(
        &cfg,
        "[[faults]]\nkind = \"cell-stall\"\nspring = 2\nat_s = 12.0\n",
    )
    .unwrap();
    let cfg = cfg.display().to_string();
    for (extra, named) in [
        (vec!["--plant-config", cfg.as_str()], "cell-frozen"),
        (vec!["--twin-hangup-at-s", "12"], "link-lost"),
    ] {
        let log = dir.path().join(format!("{named}.mcap"));
        let log_s = log.display().to_string();
        let mut args = vec![
            "track",
            "--trajectory",
            "heart",
            "--calibrate",
            "off",
            "--shakedown",
            "off",
            "--backend",
            "twin",
            "--seed",
            "1",
            "--log",
            &log_s,
            "--json",
        ];
        args.extend(extra);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_smarod"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{named}: {err}");
        let last = err
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("");
        assert!(last.starts_with(&format!("fault: {named}")), "{err}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["status"], "fault", "{v}");
        let twin = &v["twin"];
        let onset = if named == "link-lost" {
            twin["hangup_at_s"].as_f64().expect("hangup_at_s")
        } else {
            twin["applied_faults"][0]["applied_at_s"]
                .as_f64()
                .expect("applied")
        };
        let off = twin["output_edges"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["on"] == false && e["at_s"].as_f64().unwrap() >= onset)
            .and_then(|e| e["at_s"].as_f64())
            .unwrap_or_else(|| panic!("{named}: the pins stayed on: {twin}"));
        eprintln!(
            "measured: {named} at {onset:.3} s (emulator), every output off at {off:.3} s: {:.0} ms",
            (off - onset) * 1e3
        );
        assert!(off - onset <= 0.3, "{named}: {:.0} ms", (off - onset) * 1e3);
        let data = smarod_controller::log::read_log(&log).unwrap();
        assert!(data.complete, "{named}: the log is not finished");
        assert_eq!(data.metadata["outcome"]["status"], "fault", "{named}");
        assert!(
            data.counts.get("/faults").copied().unwrap_or(0) >= 1,
            "{named}"
        );
    }
}

/// The shortest honest weighing: one load, its scale from two masses in two passes (measured
/// on the simulated plant, which the twin is behind the firmware), no shakedown; each grasp
/// still holds its mass CONDITION_S (100 s). A warm-up of 60 s (about five thermal time
/// constants): after 1 s the springs are still warming at their held duties, and the operator's
/// 5 s between the two recordings of a grasp add 5 s of that drift (−0.17 g on average over six
/// twin pairs, −0.46 g at worst). The plant has no drafts: one grasp's 5 s recording moves by
/// up to a gram from one twin run to the next with them, instant placement or not, and the
/// test is about what the operator's time does. Fixed duties: the bend search would add four
/// minutes of real time to each twin before the warm-up's 60 s, and it is not what is tested.
fn weigh_args(plant: &str, scale: &str, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = [
        "weigh",
        "--seed",
        "3",
        "--load-g",
        "35",
        "--scale-g",
        "20,50",
        "--scale-passes",
        "2",
        "--shakedown-g",
        "0",
        "--warm-up-s",
        "60",
        "--duties",
        "0.5,0.1,0.1",
        "--settle-s",
        "10",
        "--record-s",
        "5",
        "--tensions-only",
        "--json",
        "--plant-config",
        plant,
        "--scale-file",
        scale,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

fn weigh_json(args: &[String]) -> serde_json::Value {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn weighing_through_the_twin_with_a_5_s_operator_matches_instant_placement() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let toml = String::from_utf8(
        std::process::Command::new(env!("CARGO_BIN_EXE_smarod"))
            .arg("plant-config")
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    assert!(toml.contains("draft_rms = 0.03"));
    let plant = dir.path().join("still.toml");
    std::fs::write(&plant, toml.replace("draft_rms = 0.03", "draft_rms = 0.0")).unwrap();
    let plant = plant.display().to_string();
    let scale = dir.path().join("scale.json").display().to_string();
    // The scale, measured on the simulated plant (seconds), then reused through the twin.
    let sim = weigh_json(&weigh_args(&plant, &scale, &[]));
    assert_eq!(sim["scale"]["reused"], false, "{sim}");
    // Both at once: each twin runs in real time.
    let instant = {
        let a = weigh_args(&plant, &scale, &["--backend", "twin"]);
        std::thread::spawn(move || weigh_json(&a))
    };
    let operator = {
        let a = weigh_args(&plant, &scale, &["--backend", "twin", "--operator-s", "5"]);
        std::thread::spawn(move || weigh_json(&a))
    };
    let (a, b) = (instant.join().unwrap(), operator.join().unwrap());
    let ga = a["estimated_load_g"].as_f64().unwrap();
    let gb = b["estimated_load_g"].as_f64().unwrap();
    eprintln!(
        "measured: 35 g through the twin, instant {ga:.3} g, operator 5 s {gb:.3} g, difference {:+.3} g (simulator {:.3} g); heartbeats {} / {}",
        gb - ga,
        sim["estimated_load_g"],
        a["twin"]["keep_alive_heartbeats"],
        b["twin"]["keep_alive_heartbeats"]
    );
    assert_eq!(b["twin"]["operator_s"], 5.0);
    for v in [&a, &b] {
        assert_eq!(v["scale"]["reused"], true, "{v}");
        // Through every prompt the firmware kept the heating on: no watchdog trip, no heat
        // limit, the pins never off during the run.
        assert_eq!(v["twin"]["watchdog_trips"], 0, "{}", v["twin"]);
        assert_eq!(v["twin"]["outputs_off_during_run"], 0, "{}", v["twin"]);
        assert_eq!(v["faults"], serde_json::json!([]), "{v}");
    }
    assert!(b["twin"]["keep_alive_heartbeats"].as_u64().unwrap() > 0);
    assert!((gb - ga).abs() <= 0.5, "instant {ga} g, operator {gb} g");
}
