//! The supervisor on a fake robot: each fault is caught, with every output off in the same
//! call; a healthy robot raises none.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may unwrap

use smarod_controller::fault::{
    FaultKind, MonitorConfig, PassiveCooling, Supervised, WatchdogRule,
};
use smarod_controller::tension::{ShakedownConfig, run_shakedown};
use smarod_controller::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};

#[derive(Debug, thiserror::Error)]
#[error("fake")]
struct FakeError;

impl HardwareError for FakeError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Break {
    Frozen,
    Slack,
    HeaterOpen,
    SensorFlag,
    Over,
}

/// Three first-order springs: rest 0.2 N, +4 N at full duty, τ = 3 s, noise 5 mN; a cell
/// sample every 12.5 ms.
struct Fake {
    t: f64,
    tension: [f64; 3],
    duties: [f64; 3],
    pump: bool,
    seed: u64,
    broken: Option<(Break, usize, f64)>,
    frozen_value: Option<f64>,
    flags: u16,
    outputs_off_at: Option<f64>,
    last: [f64; 3],
    /// What each cell reads of the others' pull above rest (the rod's coupling: the others
    /// relaxing shorten this tendon's path).
    coupling: f64,
    /// Every cell hands out its last reading in this window (a stale frame from the link).
    frame_stall: Option<(f64, f64)>,
    /// Heat a cold spring takes before it pulls (its way to its transformation), duty-s; the
    /// store drains at 1 per second while the spring's duty is below 0.05.
    cold_start_duty_s: f64,
    heat_store: [f64; 3],
    /// A `Frozen` cell reads fresh again from this time on (one repeated conversion).
    freeze_until: f64,
    /// When `last` was read: in the frozen-cell tests a second read at the same time gives the
    /// same conversion (the other tests keep the noise streams they were written with).
    last_t: f64,
    /// A fan's duty, when the fake has one.
    fan: Option<f64>,
}

impl Fake {
    fn new(broken: Option<(Break, usize, f64)>) -> Self {
        Self {
            t: 0.0,
            tension: [0.2; 3],
            duties: [0.0; 3],
            pump: false,
            seed: 12345,
            broken,
            frozen_value: None,
            flags: 0,
            outputs_off_at: None,
            last: [0.2; 3],
            coupling: 0.0,
            frame_stall: None,
            cold_start_duty_s: 0.0,
            heat_store: [0.0; 3],
            freeze_until: f64::INFINITY,
            last_t: f64::NAN,
            fan: None,
        }
    }

    fn normal(&mut self) -> f64 {
        // Box-Muller on a 64-bit LCG: enough for test noise.
        let mut u = || {
            self.seed = self
                .seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }

    fn active(&self, kind: Break, i: usize) -> bool {
        self.broken
            .is_some_and(|(k, s, at)| k == kind && s == i && self.t >= at)
    }

    fn step(&mut self, dt: f64) {
        for i in 0..3 {
            let heat = if self.active(Break::HeaterOpen, i) {
                0.0
            } else {
                self.duties[i]
            };
            self.heat_store[i] = if heat < 0.05 {
                (self.heat_store[i] - dt).max(0.0)
            } else {
                self.heat_store[i] + heat * dt
            };
            let pulling = self.heat_store[i] >= self.cold_start_duty_s;
            let target = 0.2 + 4.0 * if pulling { heat } else { 0.0 };
            self.tension[i] += (target - self.tension[i]) * dt / 3.0;
        }
        self.t += dt;
    }
}

impl Hardware for Fake {
    type Error = FakeError;

    fn read(&mut self) -> Result<Measurement, FakeError> {
        if self
            .frame_stall
            .is_some_and(|(from, to)| (from..to).contains(&self.t))
        {
            return Ok(Measurement {
                time_s: self.t,
                tensions_n: self.last,
                status: StatusFlags(self.flags),
                tracked_tip_m: None,
            });
        }
        let mut out = [0.0; 3];
        if self.t == self.last_t && self.broken.is_some_and(|b| b.0 == Break::Frozen) {
            out = self.last;
        }
        for i in 0..3 {
            if self.t == self.last_t && self.broken.is_some_and(|b| b.0 == Break::Frozen) {
                break;
            }
            let noise = 0.005 * self.normal();
            let others = (0..3)
                .filter(|&j| j != i)
                .map(|j| self.tension[j] - 0.2)
                .sum::<f64>()
                / 2.0;
            let mut v = self.tension[i] + self.coupling * others + noise;
            if self.active(Break::Slack, i) {
                v = noise;
            }
            if self.active(Break::Over, i) {
                v = 9.0 + noise;
            }
            if self.active(Break::Frozen, i) && self.t < self.freeze_until {
                v = *self.frozen_value.get_or_insert(self.last[i]);
            }
            out[i] = v;
        }
        self.last = out;
        self.last_t = self.t;
        let mut status = self.flags;
        if let Some((Break::SensorFlag, s, at)) = self.broken {
            if self.t >= at {
                status |= StatusFlags::SENSOR_FAULT | StatusFlags::channel_bit(s);
            }
        }
        Ok(Measurement {
            time_s: self.t,
            tensions_n: out,
            status: StatusFlags(status),
            tracked_tip_m: None,
        })
    }

    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), FakeError> {
        self.duties = duties;
        if duties == [0.0; 3] && !self.pump && self.outputs_off_at.is_none() && self.t > 0.0 {
            self.outputs_off_at = Some(self.t);
        }
        Ok(())
    }

    fn has_fan(&self) -> bool {
        self.fan.is_some()
    }

    fn set_fan(&mut self, duty: f64) -> Result<(), FakeError> {
        self.fan = Some(duty);
        Ok(())
    }

    fn set_pump(&mut self, on: bool) -> Result<(), FakeError> {
        self.pump = on;
        Ok(())
    }

    fn tare(&mut self) -> Result<(), FakeError> {
        Ok(())
    }

    fn now_s(&self) -> f64 {
        self.t
    }

    fn wait_until(&mut self, time_s: f64) -> Result<(), FakeError> {
        while self.t < time_s - 1e-9 {
            self.step((time_s - self.t).min(0.0125));
        }
        Ok(())
    }
}

/// A 50 Hz loop asking for a slow sine on each spring (a PI on the fake); returns the time the
/// run ended and the fault, if any.
fn run(
    sup: &mut Supervised<Fake>,
    duration_s: f64,
    demand: impl Fn(f64, usize) -> f64,
) -> Option<f64> {
    let mut integral = [0.0; 3];
    let dt = 0.02;
    for k in 0..(duration_s / dt) as usize {
        let t = k as f64 * dt;
        if sup.wait_until(t).is_err() {
            return Some(t);
        }
        let m = match sup.read() {
            Ok(m) => m,
            Err(e) => {
                assert_eq!(e.kind(), ErrorKind::Fault, "{e}");
                return Some(t);
            }
        };
        let mut duties = [0.0; 3];
        for i in 0..3 {
            let want = demand(t, i);
            let err = want - m.tensions_n[i];
            integral[i] = (integral[i] + err * dt).clamp(-5.0, 5.0);
            duties[i] = (0.25 * (want - 0.2) + 2.0 * err + 0.5 * integral[i]).clamp(0.0, 1.0);
        }
        if let Err(e) = sup.set_duties(duties) {
            assert_eq!(e.kind(), ErrorKind::Fault, "{e}");
            return Some(t);
        }
    }
    None
}

fn sine(t: f64, i: usize) -> f64 {
    1.5 + (t / 27.6 * std::f64::consts::TAU + i as f64 * 2.1).sin()
}

#[test]
fn a_healthy_robot_raises_no_fault() {
    let mut sup = Supervised::new(Fake::new(None), MonitorConfig::default());
    let ended = run(&mut sup, 200.0, sine);
    assert_eq!(ended, None, "{:?}", sup.faults());
    assert!(sup.faults().is_empty());
    // Full steps up and down, and a spring asked more than it can give (held at full heat).
    let mut sup = Supervised::new(Fake::new(None), MonitorConfig::default());
    let steps = |t: f64, i: usize| match i {
        0 => {
            if (t / 20.0) as u64 % 2 == 0 {
                0.3
            } else {
                3.5
            }
        }
        1 => 6.0,
        _ => 0.5,
    };
    assert_eq!(run(&mut sup, 120.0, steps), None, "{:?}", sup.faults());
}

fn caught(broken: Break, spring: usize, at_s: f64) -> (FaultKind, usize, f64, f64) {
    let mut sup = Supervised::new(
        Fake::new(Some((broken, spring, at_s))),
        MonitorConfig::default(),
    );
    let ended = run(&mut sup, at_s + 30.0, sine);
    assert!(ended.is_some(), "{broken:?} not caught: {:?}", sup.faults());
    let f = sup.stopping_fault().cloned().expect("a stopping fault");
    let off = sup.inner_ref().outputs_off_at.expect("outputs off");
    assert_eq!(f.outputs_off_at_s, Some(f.detected_at_s));
    assert!(
        f.line().starts_with(&format!("fault: {}", f.kind)),
        "{}",
        f.line()
    );
    (
        f.kind,
        f.spring.unwrap_or(0),
        f.detected_at_s - at_s,
        off - at_s,
    )
}

#[test]
fn a_frozen_cell_is_caught_within_100_ms() {
    let (kind, spring, detected, off) = caught(Break::Frozen, 1, 20.0);
    assert_eq!((kind, spring), (FaultKind::CellFrozen, 2));
    assert!(detected <= 0.1 && off <= 0.1, "{detected} {off}");
}

/// A live cell's conversion can equal the one before it (two normal draws 2,000 counts rms
/// apart round to the same count about once in 7,000 pairs: a few times in an hour's
/// weighing), and a read that comes sooner than the cell converts (a short step at the end of
/// a wait) repeats it once more: three equal readings in 30 ms while the others changed twice.
/// That is not a frozen cell; one that stays put is, at the next reading.
#[test]
fn a_repeated_conversion_read_twice_is_not_a_frozen_cell() {
    let frozen_alone = |until: f64| {
        let mut fake = Fake::new(Some((Break::Frozen, 0, 19.995)));
        fake.freeze_until = until;
        let mut sup = Supervised::new(fake, MonitorConfig::default());
        sup.set_duties([0.3; 3]).unwrap();
        // 50 Hz reads, and one more 10 ms after the one at 20.00 s.
        let mut times: Vec<f64> = (0..1100).map(|k| k as f64 * 0.02).collect();
        times.push(20.01);
        times.sort_by(f64::total_cmp);
        for t in times {
            if sup.wait_until(t).is_err() || sup.read().is_err() {
                return sup
                    .stopping_fault()
                    .map(|f| (f.kind, f.detected_at_s, f.detail.clone()));
            }
        }
        None
    };
    assert_eq!(frozen_alone(20.015), None);
    // Frozen for good: caught within the 100 ms bar.
    let (kind, at, detail) = frozen_alone(f64::INFINITY).expect("caught");
    assert_eq!(kind, FaultKind::CellFrozen);
    assert!((20.015..=19.995 + 0.1).contains(&at), "{at}: {detail}");
}

/// Three equal conversions in a row at the cell's own pace happen to a live cell (about once
/// in 4 × 10⁷ readings at 2,000 counts rms: the simulator's seed-1 weighing stopped on one at
/// 14,748 s): not a frozen cell. The fourth is.
#[test]
fn three_equal_conversions_in_a_row_are_not_a_frozen_cell_four_are() {
    let frozen_for = |until: f64| {
        let mut fake = Fake::new(Some((Break::Frozen, 0, 20.0)));
        fake.freeze_until = until;
        let mut sup = Supervised::new(fake, MonitorConfig::default());
        sup.set_duties([0.3; 3]).unwrap();
        for k in 0..1500 {
            let t = k as f64 * 0.02;
            if sup.wait_until(t).is_err() || sup.read().is_err() {
                return sup.stopping_fault().map(|f| (f.kind, f.detected_at_s));
            }
        }
        None
    };
    // The freeze holds the reading at 20.00 s: 20.00, 20.02 and 20.04 equal.
    assert_eq!(frozen_for(20.05), None);
    // 20.00 … 20.06 equal: caught at the fourth.
    let (kind, at) = frozen_for(20.07).expect("caught");
    assert_eq!(kind, FaultKind::CellFrozen);
    assert!((at - 20.06).abs() < 1e-6, "{at}");
}

#[test]
fn the_firmwares_sensor_flag_stops_in_the_same_reading() {
    let (kind, spring, detected, off) = caught(Break::SensorFlag, 2, 15.0);
    assert_eq!((kind, spring), (FaultKind::SensorFault, 3));
    assert!(detected <= 0.02 && off <= 0.02, "{detected} {off}");
}

#[test]
fn a_tension_over_the_limit_stops_in_one_cycle() {
    let (kind, spring, detected, _) = caught(Break::Over, 0, 12.0);
    assert_eq!((kind, spring), (FaultKind::OverTension, 1));
    assert!(detected <= 0.02, "{detected}");
}

#[test]
fn a_broken_spring_is_caught_within_5_s() {
    for spring in 0..3 {
        let (kind, s, detected, off) = caught(Break::Slack, spring, 30.0 + spring as f64);
        assert_eq!((kind, s), (FaultKind::SlackTendon, spring + 1));
        assert!(detected <= 5.0 && off <= 5.0, "{detected} {off}");
    }
}

#[test]
fn an_open_heater_is_caught_within_5_s_of_being_asked_for_heat() {
    // Spring 1 asked for a step up after its heater opened (idle at the onset).
    let mut sup = Supervised::new(
        Fake::new(Some((Break::HeaterOpen, 0, 10.0))),
        MonitorConfig::default(),
    );
    let demand = |t: f64, i: usize| if i == 0 && t >= 20.0 { 3.0 } else { 0.5 };
    let ended = run(&mut sup, 60.0, demand).expect("caught");
    let f = sup.stopping_fault().expect("fault");
    assert_eq!((f.kind, f.spring), (FaultKind::NoHeatResponse, Some(1)));
    assert!(ended - 20.0 <= 5.0, "{ended}");
    // And one that opens while it is hot and asked for more (spring 2's sine rises from 14 s
    // to its peak at 25 s).
    let (kind, s, detected, _) = caught(Break::HeaterOpen, 1, 20.0);
    assert_eq!((kind, s), (FaultKind::NoHeatResponse, 2));
    assert!(detected <= 5.0, "{detected}");
}

/// A cold spring takes `cold_start_duty_s` of heat before it pulls (3.3 s at full duty: the
/// plant's at 10 °C). Spring 2 pulls 3 N from 5 s to 20 s, and the rod's coupling lifts
/// spring 1's reading by 0.21 N meanwhile (which once marked spring 1 "seen pulling", and gave
/// its first heat 3 s); spring 1 is then asked for 3 N from 30 s, cold.
fn cold_first_heat(heater_open: bool) -> (Supervised<Fake>, Option<f64>) {
    let mut fake = Fake::new(heater_open.then_some((Break::HeaterOpen, 0, 10.0)));
    fake.cold_start_duty_s = 3.3;
    fake.coupling = 0.15;
    let mut sup = Supervised::new(fake, MonitorConfig::default());
    let demand = |t: f64, i: usize| match i {
        0 if t >= 30.0 => 3.0,
        1 if (5.0..20.0).contains(&t) => 3.0,
        _ => 0.2,
    };
    let ended = run(&mut sup, 60.0, demand);
    (sup, ended)
}

#[test]
fn a_cold_spring_gets_the_heat_it_needs_to_start_pulling_and_an_open_heater_no_more() {
    let (sup, ended) = cold_first_heat(false);
    assert_eq!(ended, None, "{:?}", sup.faults());
    let (sup, ended) = cold_first_heat(true);
    let f = sup.stopping_fault().expect("fault");
    assert_eq!((f.kind, f.spring), (FaultKind::NoHeatResponse, Some(1)));
    // 4.5 s of full duty from the ask (the loop is at full duty from its first cycle).
    let ended = ended.expect("stopped");
    assert!((34.4..=35.0).contains(&ended), "{ended}: {}", f.detail);
}

#[test]
fn a_watchdog_trip_stops_or_is_re_armed_by_rule() {
    let mut fake = Fake::new(None);
    fake.flags = StatusFlags::WATCHDOG_TRIPPED;
    let mut sup = Supervised::new(fake, MonitorConfig::default());
    sup.set_pump(true).unwrap();
    let err = sup.read().unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Fault);
    let f = sup.stopping_fault().unwrap();
    assert_eq!(f.kind, FaultKind::WatchdogTrip);
    assert!(f.action.contains("object dropped"), "{}", f.action);
    assert!(!sup.inner_ref().pump);
    // Later calls stay refused.
    assert!(sup.set_duties([0.5, 0.0, 0.0]).is_err());

    let mut fake = Fake::new(None);
    fake.flags = StatusFlags::WATCHDOG_TRIPPED;
    let mut sup = Supervised::new(
        fake,
        MonitorConfig {
            watchdog: WatchdogRule::Rearm,
            ..MonitorConfig::default()
        },
    );
    sup.inner().fan = Some(0.0);
    sup.set_duties([0.4, 0.1, 0.1]).unwrap();
    sup.set_fan(0.6).unwrap();
    // The trip forgot everything: the firmware holds nothing on.
    sup.inner().duties = [0.0; 3];
    sup.inner().fan = Some(0.0);
    sup.read().unwrap();
    assert_eq!(sup.watchdog_trips(), 1);
    assert!(sup.stopping_fault().is_none());
    // Re-armed: the duties and the fan sent again.
    assert_eq!(sup.inner_ref().duties, [0.4, 0.1, 0.1]);
    assert_eq!(sup.inner_ref().fan, Some(0.6));
    // The flag held: no second trip counted until it clears and comes again.
    sup.read().unwrap();
    assert_eq!(sup.watchdog_trips(), 1);
}

#[test]
fn the_first_heat_limit_is_reported_and_the_second_stops() {
    let mut fake = Fake::new(None);
    fake.flags = StatusFlags::HEAT_LIMIT | StatusFlags::CHANNEL_FAULT_2;
    let mut sup = Supervised::new(fake, MonitorConfig::default());
    sup.read().unwrap();
    assert_eq!(sup.faults().len(), 1);
    assert_eq!(sup.faults()[0].kind, FaultKind::HeatLimit);
    assert_eq!(sup.faults()[0].spring, Some(2));
    sup.inner().flags = 0;
    sup.read().unwrap();
    sup.inner().flags = StatusFlags::HEAT_LIMIT | StatusFlags::CHANNEL_FAULT_2;
    let err = sup.read().unwrap_err();
    assert!(err.to_string().contains("heat-limit"), "{err}");
    assert_eq!(sup.counters().heat_limit_trips, 2);
}

#[test]
fn an_open_heater_at_a_constant_duty_is_caught_and_a_load_step_is_not() {
    // A weighing holds constant duties: the heater opens at 60 s.
    let mut sup = Supervised::new(
        Fake::new(Some((Break::HeaterOpen, 0, 60.0))),
        MonitorConfig::default(),
    );
    let mut ended = None;
    for k in 0..5000 {
        let t = k as f64 * 0.05;
        if sup.wait_until(t).is_err() || sup.read().is_err() {
            ended = Some(t);
            break;
        }
        sup.set_duties([0.5, 0.1, 0.1]).unwrap();
    }
    let f = sup.stopping_fault().expect("caught");
    assert_eq!((f.kind, f.spring), (FaultKind::NoHeatResponse, Some(1)));
    assert!(ended.unwrap() - 60.0 <= 5.0, "{ended:?}");
    // A healthy spring at a constant duty whose tension steps down (a load taken off) and
    // stays: no fault.
    let mut fake = Fake::new(None);
    fake.seed = 99;
    let mut sup = Supervised::new(fake, MonitorConfig::default());
    for k in 0..4000 {
        let t = k as f64 * 0.05;
        sup.wait_until(t).unwrap();
        if k == 2000 {
            sup.inner().tension[0] -= 0.4;
        }
        sup.read().unwrap();
        sup.set_duties([0.5, 0.1, 0.1]).unwrap();
    }
    assert!(sup.faults().is_empty(), "{:?}", sup.faults());
}

/// Spring 1's duty ramps up from 30 s (the loop asking more) while springs 2 and 3 are cut
/// from 70 % (or held there); returns the stopping fault and when it was seen, if any.
fn ramp_while_the_others_relax(
    coupling: f64,
    heater_open: bool,
    others_cut: bool,
) -> Option<(FaultKind, f64)> {
    let broken = heater_open.then_some((Break::HeaterOpen, 0, 30.0));
    let mut fake = Fake::new(broken);
    fake.coupling = coupling;
    let mut sup = Supervised::new(fake, MonitorConfig::default());
    for k in 0..(60.0 / 0.02) as usize {
        let t = k as f64 * 0.02;
        if sup.wait_until(t).is_err() {
            break;
        }
        if sup.read().is_err() {
            break;
        }
        let (d1, others) = if t < 30.0 {
            (0.05, 0.7)
        } else {
            let others = if others_cut { 0.0 } else { 0.7 };
            ((0.05 + 0.03 * (t - 30.0)).min(0.6), others)
        };
        if sup.set_duties([d1, others, others]).is_err() {
            break;
        }
    }
    sup.stopping_fault().map(|f| (f.kind, f.detected_at_s))
}

#[test]
fn a_warming_spring_that_cools_is_an_open_heater_but_not_when_the_others_pull_it_down() {
    // The rod's coupling pulls spring 1's reading down by 0.3 of the others' fall (the plant's
    // is about 0.1) while its own tension rises more slowly: a fall under rising heat that
    // the others explain.
    assert_eq!(ramp_while_the_others_relax(0.3, false, true), None);
    // The same with an open heater falls by more than the others explain: caught within 5 s
    // of the ramp's start...
    let (kind, at) = ramp_while_the_others_relax(0.3, true, true).expect("caught");
    assert_eq!(kind, FaultKind::NoHeatResponse);
    assert!(at - 30.0 <= 5.0, "caught at {at} s");
    // ...and so is an open heater while the others hold (with no coupling at all). (With
    // no coupling and the others relaxing fast, a fall of less than a quarter of theirs is
    // not called: the price of the allowance, in docs/faults.md.)
    let (kind, at) = ramp_while_the_others_relax(0.0, true, false).expect("caught");
    assert_eq!(kind, FaultKind::NoHeatResponse);
    assert!(at - 30.0 <= 5.0, "caught at {at} s");
}

#[test]
fn a_fault_knows_when_the_loop_asked_the_spring_for_more() {
    // Spring 1's heater opens at 10 s while it idles; the loop asks it for 3 N at 20 s.
    let mut sup = Supervised::new(
        Fake::new(Some((Break::HeaterOpen, 0, 10.0))),
        MonitorConfig::default(),
    );
    // (Pulling 2 N for its first 5 s, then asked for less than nothing, so the loop leaves
    // it at zero duty.)
    let demand = |t: f64, i: usize| match i {
        0 if t < 5.0 => 2.0,
        0 if t < 20.0 => -1.0,
        0 => 3.0,
        _ => 0.5,
    };
    run(&mut sup, 60.0, demand).expect("caught");
    let mut f = sup.stopping_fault().cloned().expect("fault");
    assert_eq!(f.asked_at_s, None, "unknown until the onset is");
    f.set_onset(Some(10.0));
    assert_eq!(f.at_s, Some(10.0));
    let asked = f.asked_at_s.expect("asked");
    assert!((19.9..20.1).contains(&asked), "asked at {asked} s");
    assert!(f.detected_at_s - asked <= 5.0, "{f:?}");
}

#[test]
fn a_stale_frame_of_all_three_cells_is_not_a_frozen_cell() {
    // For 120 ms every cell repeats its last reading (the twin's plant update late, a link
    // handing out an old frame): six equal readings of each, but no cell frozen alone.
    let mut fake = Fake::new(None);
    fake.frame_stall = Some((30.0, 30.12));
    let mut sup = Supervised::new(fake, MonitorConfig::default());
    assert_eq!(run(&mut sup, 60.0, sine), None, "{:?}", sup.faults());
    // One cell frozen for as long is one.
    let (kind, spring, detected, _) = caught(Break::Frozen, 2, 30.0);
    assert_eq!((kind, spring), (FaultKind::CellFrozen, 3));
    assert!(detected <= 0.1, "{detected}");
}

/// Each spring's passive cooling, from the shakedown run on a healthy fake (as on the robot
/// before a run), heating each spring to 4 N.
fn fake_cooling() -> [PassiveCooling; 3] {
    let config = ShakedownConfig {
        target_n: 4.0,
        ..ShakedownConfig::default()
    };
    let s = run_shakedown(&mut Fake::new(None), &config).unwrap();
    [0, 1, 2].map(|i| {
        s.springs[i]
            .passive_cooling(i + 1, config.heat_duty)
            .unwrap()
    })
}

/// Drives the springs open-loop at `duties(t)` at 50 Hz (as `smarod sense` does); returns
/// the time a fault ended the run, if one did.
fn drive(
    sup: &mut Supervised<Fake>,
    duration_s: f64,
    duties: impl Fn(f64) -> [f64; 3],
) -> Option<f64> {
    let dt = 0.02;
    for k in 0..(duration_s / dt) as usize {
        let t = k as f64 * dt;
        let step = sup
            .wait_until(t)
            .and_then(|()| sup.read())
            .and_then(|_| sup.set_duties(duties(t)));
        if let Err(e) = step {
            assert_eq!(e.kind(), ErrorKind::Fault, "{e}");
            return Some(t);
        }
    }
    None
}

/// Each spring in turn on a raised sine, 0.25–0.85, a third of a turn apart (spring 1's duty
/// falls from 0.55 at 30 s to 0.25 at 35 s).
fn script(t: f64) -> [f64; 3] {
    [0.0, 1.0, 2.0].map(|i: f64| 0.55 + 0.3 * (std::f64::consts::TAU * (t / 20.0 - i / 3.0)).sin())
}

#[test]
fn the_fakes_hold_duty_is_read_off_its_shakedown_curves() {
    // The fake's tension settles at 0.2 + 4 u: it holds 2.2 N at 0.5 (within 0.03: the
    // curves' slopes are read over 2 s of a curving exponential).
    let c = fake_cooling();
    for (f, u) in [(1.0, 0.2), (2.2, 0.5), (3.4, 0.8)] {
        let hold = c[0].hold_duty(f).unwrap();
        assert!((hold - u).abs() < 0.03, "{f} N: {hold}");
        assert!((c[0].lowest_duty(f).unwrap() - 0.5 * hold).abs() < 1e-12);
    }
    // With the heater off it falls towards 0.2 N with τ = 3 s: from 2.2 N, 2 N·(1 − e^(−2/3)).
    let fall = c[1].fall_n(2.2, 2.0).unwrap();
    assert!(
        (fall - 2.0 * (1.0 - (-2.0f64 / 3.0).exp())).abs() < 0.03,
        "{fall}"
    );
    // Outside what the shakedown measured, nothing is judged.
    assert_eq!(c[0].fall_n(4.5, 1.0), None);
    assert_eq!(c[0].hold_duty(4.5), None);
    assert_eq!(c[0].fall_n(2.2, 1000.0), None);
}

#[test]
fn an_open_heater_whose_duty_is_lowered_is_caught_by_its_passive_cooling() {
    // Spring 1's heater opens at 30 s, as the script lowers its duty.
    let broken = Some((Break::HeaterOpen, 0, 30.0));
    let mut sup = Supervised::new(Fake::new(broken), MonitorConfig::default())
        .with_passive_cooling(fake_cooling());
    let ended = drive(&mut sup, 60.0, script).expect("caught");
    let f = sup.stopping_fault().expect("fault");
    assert_eq!(
        (f.kind, f.spring),
        (FaultKind::NoHeatResponse, Some(1)),
        "{}",
        f.line()
    );
    assert!(
        f.detail.contains("cools like an unheated one"),
        "{}",
        f.line()
    );
    assert!(ended - 30.0 <= 5.0, "{}", f.line());
    // Without the shakedown's curves the same fault is not seen within 5 s.
    let mut sup = Supervised::new(Fake::new(broken), MonitorConfig::default());
    let ended = drive(&mut sup, 35.0, script);
    assert_eq!(ended, None, "{:?}", sup.faults());
}

#[test]
fn a_healthy_spring_whose_duty_is_lowered_is_not_an_open_heater() {
    let mut sup = Supervised::new(Fake::new(None), MonitorConfig::default())
        .with_passive_cooling(fake_cooling());
    assert_eq!(drive(&mut sup, 200.0, script), None, "{:?}", sup.faults());
    // Held at 0.9 (3.8 N, which 0.9 holds), then lowered to 0.55: it cools at 1 − 0.55/0.9 of
    // its passive rate, under half. Lowered to 0.3, below half of what holds it, it cools at
    // two thirds of it: not judged (nothing tells it from an open heater).
    for low in [0.55, 0.3] {
        let mut sup = Supervised::new(Fake::new(None), MonitorConfig::default())
            .with_passive_cooling(fake_cooling());
        let steps = |t: f64| [if t < 30.0 { 0.9 } else { low }, 0.3, 0.3];
        assert_eq!(
            drive(&mut sup, 60.0, steps),
            None,
            "{low}: {:?}",
            sup.faults()
        );
    }
    // The same step with the heater open at it is caught.
    let mut sup = Supervised::new(
        Fake::new(Some((Break::HeaterOpen, 0, 30.0))),
        MonitorConfig::default(),
    )
    .with_passive_cooling(fake_cooling());
    let steps = |t: f64| [if t < 30.0 { 0.9 } else { 0.55 }, 0.3, 0.3];
    let ended = drive(&mut sup, 60.0, steps).expect("caught");
    assert!(ended - 30.0 <= 5.0, "{ended}");
}
