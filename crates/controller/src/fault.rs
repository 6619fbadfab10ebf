//! Faults: every status flag the firmware reports acted on, and broken parts seen in the
//! physics of what the robot reports.
//!
//! [`Supervised`] wraps any [`Hardware`] and watches every reading and every command that
//! passes through it. A fault that must end the run switches every output off at once (in the
//! same call that saw it), is kept as a [`Fault`] (what, which spring, when it was seen, when
//! the outputs went off, what the job did) and turns this and every later call into
//! [`SupervisedError::Fault`], whose [`HardwareError::kind`] is [`ErrorKind::Fault`]. The
//! tracking loop ends such a run with a report whose status is `fault`; the other routines
//! return the error, and the job reads [`Supervised::faults`] to report them.
//!
//! # What is detected, and from what
//!
//! Every threshold is the run's own: the cells' noise `σ` is estimated from the readings
//! (the median absolute second difference of the last [`NOISE_WINDOW`] readings), and each
//! spring's lowest tension is the lowest it read in this run. The margin of a test is
//! `max(MARGIN_FLOOR_N, 8 σ)`.
//!
//! | kind | from | rule |
//! |---|---|---|
//! | `sensor-fault` | firmware flag `SENSOR_FAULT` (the cell did not answer, or saturated) | stop at once |
//! | `watchdog-trip` | firmware flag `WATCHDOG_TRIPPED` (the host was silent) | stop, or re-arm when the job redoes what the trip spoiled ([`WatchdogRule`]) |
//! | `heat-limit` | firmware flag `HEAT_LIMIT` (a spring heated too long and was cut) | reported; the [`MonitorConfig::heat_limit_stops_after`]th trip stops |
//! | `over-tension` | a reading above the springs' rated force ([`MonitorConfig::max_tension_n`]) plus the margin | stop in the same cycle |
//! | `negative-tension` | a reading more negative than a slack tendon can read (four margins below what a tendon pulling nothing reads: 0 N, moved by every tare) | stop |
//! | `cell-frozen` | a reading that repeats exactly for three times the cell's usual run of equal readings and at least [`FROZEN_MIN_RUN`] readings (a live cell's noise changes it almost every sample) while another cell's changed (a stale frame repeats all three) | stop |
//! | `slack-tendon` | a step down of more than two margins within 0.2 s to below the spring's lowest reading and to about what a tendon pulling nothing reads (within two margins or a quarter of its lowest of it) | stop |
//! | `no-heat-response` | a spring warming (its duty [`WARMING_DUTY`] above its duty filtered with every one of [`THERMAL_TAUS_S`]: a first-order thermal lag of any time constant in that span) whose tension falls steadily over [`WARMING_FALL_WINDOW_S`] by [`WARMING_FALL_MARGINS`] margins plus [`COUPLING`] of the other springs' mean fall | stop |
//! | `no-heat-response` | with the shakedown's cooling curves given ([`Supervised::with_passive_cooling`]): a spring whose duty stayed at least [`PassiveCooling::lowest_duty`] of its tension over [`PASSIVE_FALL_WINDOW_S`] and whose tension fell steadily by at least [`PASSIVE_FALL_FRACTION`] of what the spring falls from that tension in that time with its heater off (less [`COUPLING`] of the other springs' mean fall), where that passive fall is at least [`PASSIVE_FALL_MIN_MARGINS`] margins | stop |
//! | `no-heat-response` | a spring at [`ALL_DUTY`] whose tension falls by one and a half margins over [`FALL_WINDOW_S`] (no healthy spring cools at full heat) | stop |
//! | `no-heat-response` | a spring commanded at least [`HEAT_DUTY`] for as long as [`FIRST_HEAT_DUTY_S`] of duty takes (the heat a cold spring needs to start pulling) whose tension stayed within a margin of its lowest | stop |
//! | `no-heat-response` | a spring held at one duty of at least [`STEADY_DUTY`] for [`SETTLE_S`] whose tension falls steadily (a margin in each half of [`STEADY_FALL_WINDOW_S`]) | stop |
//!
//! A fault on one spring carries the moments the loop raised that spring's duty before it was
//! seen; once the onset is known (the simulator's injected faults), [`Fault::set_onset`] finds
//! from them when the loop first asked the spring for more ([`Fault::asked_at_s`]): a broken
//! part of a spring idle at the onset can show itself only from then on.
//!
//! `OVERRUN` and `DUTY_CAPPED` are counted ([`FaultCounters`]), not faults.

use std::collections::VecDeque;

use serde::Serialize;
use smarod_cosserat::MAX_TENSION_N;
use smarod_hal::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};

/// Readings kept per cell for the noise estimate.
pub const NOISE_WINDOW: usize = 64;
/// The smallest margin of a physical test, N: below it the cells' own noise and the tare's
/// error would set off the tests on a healthy robot whatever the noise estimate says.
pub const MARGIN_FLOOR_N: f64 = 0.05;
/// A spring held at one duty of at least this much for [`SETTLE_S`] has settled: a steady
/// fall of its tension over [`STEADY_FALL_WINDOW_S`] (a margin in each half) says the heat stopped.
pub const STEADY_DUTY: f64 = 0.3;
/// The window of a steady fall at one duty, s: 0.1 N in it is 0.05 N/s, below the slowest
/// cooling the shakedown measures (0.12 N/s at 35 °C).
pub const STEADY_FALL_WINDOW_S: f64 = 2.0;
/// How long a spring must have been held at one duty before a steady fall counts, s (about
/// two of the springs' thermal time constants: 11 s in the shakedown's cooling curves).
pub const SETTLE_S: f64 = 25.0;
/// A spring commanded at least this duty is "under full heat".
pub const HEAT_DUTY: f64 = 0.8;
/// A spring at [`ALL_DUTY`] whose tension falls by one and a half margins over this long is
/// not being heated, s.
pub const FALL_WINDOW_S: f64 = 1.5;
/// At this duty or more no healthy spring can cool, whatever it had before (it is never
/// hotter than full heat keeps it).
pub const ALL_DUTY: f64 = 0.98;
/// How much heat a spring at its coldest gets before it is called broken, duty-seconds: the
/// window is as long as this much duty takes (4.5 s at 100 %, 5.6 s at 80 %). A spring at
/// its lowest tension is below its transformation, perhaps as cold as the room, whatever it
/// pulled before, so the window is the one a cold spring needs. A healthy spring lifts from
/// cold by a margin (0.05 N) after 2.0 s at full duty at 22 °C, 2.8 s at 15 °C and 3.3 s at
/// 10 °C (4.2 s at 80 % and 10 °C); a heater at half its power needs 4.4 s at 22 °C, and can
/// never pull much more than 3.5 N (60 s at full duty on the default plant); one at a quarter
/// needs 10.3 s and never pulls more than 0.9 N: it cannot do the robot's work, and is called
/// dead at its first heating.
pub const FIRST_HEAT_DUTY_S: f64 = 4.5;
/// The longest first-heat window [`FIRST_HEAT_DUTY_S`] can take (all of it at [`HEAT_DUTY`]), s.
const FIRST_HEAT_WINDOW_MAX_S: f64 = FIRST_HEAT_DUTY_S / HEAT_DUTY;
/// A cell whose noise estimate is below this, N, is taken as noise-free (a simulation
/// artefact): a repeated reading then says nothing, and the frozen-cell test stays off.
pub const NOISE_FREE_N: f64 = 1e-4;
/// Distinct value changes a cell must have shown before the frozen-cell test arms.
pub const FROZEN_ARM_CHANGES: usize = 32;
/// The fewest equal readings in a row that make a cell frozen, whatever its usual run. A live
/// cell's conversion equals the one before it about once in 7,000 pairs at 2,000 counts rms,
/// and three in a row about once in 4 × 10⁷ readings: a weighing reads its three cells about
/// 10⁶ times, and with three the simulator's seed 1 stopped at 14,748 s of a `weigh --load-g
/// 95,7,61,0,100,20,50,33,80` ("read exactly 0.3864 N 3 times in a row"). Four in a row come
/// about once in 3 × 10¹¹; at the tracking's 50 Hz the fourth is 60 ms after the freeze.
pub const FROZEN_MIN_RUN: usize = 4;
/// The thermal time constants the heat test spans, s. A spring's temperature follows its duty
/// through a first-order lag (`C T' = P u - h (T - T_a)`), so it rises while the duty is above
/// the duty filtered with the spring's own time constant; a duty above the filtered duty for
/// every one of these warms a spring whose time constant lies anywhere between 2 s and 64 s
/// (the shakedown's cooling curves give about 11 s), whatever the plant, without knowing it.
pub const THERMAL_TAUS_S: [f64; 6] = [2.0, 4.0, 8.0, 16.0, 32.0, 64.0];
/// How far the duty must be above every filtered duty for the spring to be warming.
pub const WARMING_DUTY: f64 = 0.02;
/// A warming spring whose tension falls steadily over this long is not being heated, s. A
/// warming SMA spring's tension rises, or stays flat inside its hysteresis; it cannot fall.
pub const WARMING_FALL_WINDOW_S: f64 = 2.0;
/// The longest stretch of warming the fall is measured over, s (a slow fall adds up).
pub const WARMING_LONGEST_S: f64 = 4.0;
/// The fall over the warming (at least [`WARMING_FALL_WINDOW_S`], at most the last
/// [`WARMING_LONGEST_S`]) that makes it a fault, in margins (12.5 mN at the margin's floor:
/// about 5.6 σ of the difference of two ten-reading means of the default cells' 5 mN).
pub const WARMING_FALL_MARGINS: f64 = 0.25;
/// The largest fraction of the other springs' mean fall that the rod's coupling passes on
/// to a spring's tension (0.1 measured in the task's identification, where two springs
/// relaxed by 0.31 N and the third, warming, fell 0.03 N).
pub const COUPLING: f64 = 0.25;
/// A duty this much above its lowest since the last raise is a raise (the loop asking the
/// spring for more tension).
pub const RAISE_DUTY: f64 = 0.02;
/// How long the raises of a spring's duty are kept, s.
pub const RAISES_KEPT_S: f64 = 120.0;
/// The fraction of its passive fall (heater off, from the same tension over the same time, as
/// the shakedown measured it) at which a heated spring is not being heated. An open heater
/// leaves the spring on its passive cooling (the matrix's open heaters in `sense` reach half of
/// it 1.8–3.2 s after the onset); a healthy spring under duty `u` cools, by the first-order
/// thermal lag, at most `1 − u / u_hold` of it ([`PassiveCooling::hold_duty`] at its tension), so at
/// most half of it at [`PassiveCooling::lowest_duty`] or more; the SMA's hysteresis makes it
/// cool less (see docs/faults.md for what the clean `sense` runs showed).
pub const PASSIVE_FALL_FRACTION: f64 = 0.5;
/// The window over which the fall is compared with the passive fall, s (from 2.1–2.8 N the
/// default plant's springs fall 0.29–0.40 N in it with the heater off: many margins).
pub const PASSIVE_FALL_WINDOW_S: f64 = 2.0;
/// The passive fall over the window must be at least this many margins for the test to judge
/// (near the warm floor a spring cools too little to tell from the noise).
pub const PASSIVE_FALL_MIN_MARGINS: f64 = 4.0;
/// The readings of this long at each end of the window are averaged, s.
const PASSIVE_FALL_MEAN_S: f64 = 0.2;

/// The passive-cooling test on spring `i` over `recent` ((time, tensions, applied duties),
/// oldest first, the last [`PASSIVE_FALL_WINDOW_S`]): what it saw, when the spring's tension
/// fell as an unheated spring's does (see the module docs).
fn passive_fall(
    recent: &VecDeque<(f64, [f64; 3], [f64; 3])>,
    cooling: &PassiveCooling,
    i: usize,
    margin: f64,
) -> Option<String> {
    let (t_first, t_last) = (recent.front()?.0, recent.back()?.0);
    if t_last - t_first < PASSIVE_FALL_WINDOW_S - 0.05 {
        return None;
    }
    // Mean time and tensions of the readings within `PASSIVE_FALL_MEAN_S` of either end.
    let mean = |at_start: bool| {
        let picked: Vec<&(f64, [f64; 3], [f64; 3])> = recent
            .iter()
            .filter(|r| {
                if at_start {
                    r.0 <= t_first + PASSIVE_FALL_MEAN_S
                } else {
                    r.0 >= t_last - PASSIVE_FALL_MEAN_S
                }
            })
            .collect();
        let n = picked.len() as f64;
        let t = picked.iter().map(|r| r.0).sum::<f64>() / n;
        let f = [0, 1, 2].map(|j| picked.iter().map(|r| r.1[j]).sum::<f64>() / n);
        (picked.len(), t, f)
    };
    let (n0, t0, f0) = mean(true);
    let (n1, t1, f1) = mean(false);
    if n0 < 5 || n1 < 5 || recent.len() < 3 * n0.max(n1) {
        return None;
    }
    let hold = cooling.hold_duty(f0[i])?;
    let lowest_duty = (1.0 - PASSIVE_FALL_FRACTION) * hold;
    if recent.iter().any(|r| r.2[i] < lowest_duty) {
        return None;
    }
    let passive = cooling.fall_n(f0[i], t1 - t0)?;
    if passive < PASSIVE_FALL_MIN_MARGINS * margin {
        return None;
    }
    let others_fall = (0..3)
        .filter(|&j| j != i)
        .map(|j| f0[j] - f1[j])
        .sum::<f64>()
        / 2.0;
    let fall = f0[i] - f1[i] - COUPLING * others_fall.max(0.0);
    if fall < PASSIVE_FALL_FRACTION * passive {
        return None;
    }
    // A steady fall, not one step (a load taken off): some of it in each half, no one
    // reading-to-reading drop of half of it.
    let t_mid = 0.5 * (t_first + t_last);
    let mid_readings: Vec<f64> = recent
        .iter()
        .filter(|r| (r.0 - t_mid).abs() <= 0.5 * PASSIVE_FALL_MEAN_S)
        .map(|r| r.1[i])
        .collect();
    if mid_readings.is_empty() {
        return None;
    }
    let mid = mid_readings.iter().sum::<f64>() / mid_readings.len() as f64;
    let total = f0[i] - f1[i];
    let largest_drop = recent
        .iter()
        .zip(recent.iter().skip(1))
        .map(|(a, b)| a.1[i] - b.1[i])
        .fold(0.0, f64::max);
    if !(mid < f0[i] - 0.25 * total && f1[i] < mid - 0.25 * total && largest_drop < 0.5 * total) {
        return None;
    }
    let duty_min = recent.iter().map(|r| r.2[i]).fold(f64::INFINITY, f64::min);
    Some(format!(
        "spring {} at duty {:.0} % or more (it holds its tension at about {:.0} %) cools like an unheated one: tension {:.3} -> {mid:.3} -> {:.3} N in {:.1} s, {:.0} % of the {:.3} N its shakedown fell from there with the heater off; it does not answer heat (an open heater)",
        i + 1,
        duty_min * 100.0,
        hold * 100.0,
        f0[i],
        f1[i],
        t1 - t0,
        100.0 * fall / passive,
        passive
    ))
}

/// Why a spring's shakedown cannot be used for the passive-cooling test.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("spring {spring}'s shakedown: {reason}")]
pub struct CoolingError {
    /// The spring, 1–3.
    pub spring: usize,
    /// What is wrong with its measurement.
    pub reason: String,
}

/// The half-width of the span over which a curve's slope is read, s.
const CURVE_SLOPE_HALF_S: f64 = 1.0;

/// A monotone curve (time s, tension N), times increasing: non-increasing for a cooling,
/// non-decreasing for a heating.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct Curve {
    points: Vec<(f64, f64)>,
    falling: bool,
}

impl Curve {
    /// `points` made monotone in the direction `falling` (each point at most,
    /// or at least, every one before it); `None` with fewer than two points or no change.
    fn new(points: &[(f64, f64)], falling: bool) -> Option<Self> {
        let mut out: Vec<(f64, f64)> = Vec::with_capacity(points.len());
        for &(t, f) in points {
            let f = match out.last() {
                Some(l) if falling => l.1.min(f),
                Some(l) => l.1.max(f),
                None => f,
            };
            out.push((t, f));
        }
        let (first, last) = (out.first()?, out.last()?);
        let change = if falling {
            first.1 - last.1
        } else {
            last.1 - first.1
        };
        (out.len() >= 2 && change > 0.0).then_some(Self {
            points: out,
            falling,
        })
    }

    /// The tension at `t_s` (linear between points, held beyond the ends).
    fn value_at(&self, t_s: f64) -> f64 {
        let p = &self.points;
        match p.iter().position(|q| q.0 >= t_s) {
            Some(0) => p[0].1,
            Some(j) => {
                let ((ta, fa), (tb, fb)) = (p[j - 1], p[j]);
                fa + (fb - fa) * (t_s - ta) / (tb - ta)
            }
            None => p[p.len() - 1].1,
        }
    }

    /// The first time the curve reads `f_n`; `None` outside its range.
    fn time_at(&self, f_n: f64) -> Option<f64> {
        let p = &self.points;
        let (first, last) = (p.first()?, p.last()?);
        let (lo, hi) = if self.falling {
            (last.1, first.1)
        } else {
            (first.1, last.1)
        };
        if !(f_n.is_finite() && (lo..=hi).contains(&f_n)) {
            return None;
        }
        let past = |v: f64| if self.falling { v <= f_n } else { v >= f_n };
        let k = p.iter().position(|q| past(q.1))?;
        if k == 0 {
            return Some(first.0);
        }
        let ((ta, fa), (tb, fb)) = (p[k - 1], p[k]);
        Some(if fa == fb {
            tb
        } else {
            ta + (tb - ta) * (f_n - fa) / (fb - fa)
        })
    }

    /// How fast the tension changes where the curve reads `f_n`, N/s (positive: the way the
    /// curve goes), over [`CURVE_SLOPE_HALF_S`] either side (less at the ends).
    fn speed_at(&self, f_n: f64) -> Option<f64> {
        let t = self.time_at(f_n)?;
        let (t0, t1) = (self.points.first()?.0, self.points.last()?.0);
        let (a, b) = (
            (t - CURVE_SLOPE_HALF_S).max(t0),
            (t + CURVE_SLOPE_HALF_S).min(t1),
        );
        if b - a <= 0.0 {
            return None;
        }
        let d = self.value_at(b) - self.value_at(a);
        Some(if self.falling { -d } else { d } / (b - a))
    }
}

/// How one spring cools with its heater off and heats under its shakedown's duty, as its
/// shakedown measured it on the robot: the cooling curve from its peak on and the heating
/// curve, each made monotone (so the time a tension is reached is one).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PassiveCooling {
    cooling: Curve,
    heating: Curve,
    heat_duty: f64,
}

impl PassiveCooling {
    /// From spring `spring` (1–3)'s shakedown curves, (time s, tension N) each: its cooling with
    /// the heater off and its heating at `heat_duty`
    /// ([`crate::tension::SpringShakedown::passive_cooling`] reads them off a shakedown).
    pub fn from_curves(
        spring: usize,
        cooling_curve: &[(f64, f64)],
        heating_curve: &[(f64, f64)],
        heat_duty: f64,
    ) -> Result<Self, CoolingError> {
        let bad = |reason: &str| CoolingError {
            spring,
            reason: reason.to_string(),
        };
        for (name, c) in [("cooling", cooling_curve), ("heating", heating_curve)] {
            if c.iter().any(|p| !p.0.is_finite() || !p.1.is_finite()) {
                return Err(bad(&format!(
                    "its {name} curve has a value that is not finite"
                )));
            }
            if c.windows(2).any(|w| w[1].0 <= w[0].0) {
                return Err(bad(&format!("its {name} curve's times do not increase")));
            }
        }
        if !(heat_duty.is_finite() && heat_duty > 0.0 && heat_duty <= 1.0) {
            return Err(bad(&format!("its heat duty {heat_duty} is not in (0, 1]")));
        }
        let peak = cooling_curve
            .iter()
            .enumerate()
            .fold(None, |best: Option<(usize, f64)>, (k, p)| match best {
                Some((_, b)) if b >= p.1 => best,
                _ => Some((k, p.1)),
            })
            .map_or(0, |b| b.0);
        let cooling = Curve::new(&cooling_curve[peak.min(cooling_curve.len())..], true)
            .ok_or_else(|| bad("its tension did not fall after the heating"))?;
        let heating = Curve::new(heating_curve, false).ok_or_else(|| {
            bad("its tension did not rise while heating (a file written before the shakedown recorded its heating curve has none: run `smarod shakedown --write` again)")
        })?;
        Ok(Self {
            cooling,
            heating,
            heat_duty,
        })
    }

    /// The duty that holds the spring at `tension_n` against its cooling, by a first-order
    /// thermal lag on the shakedown's two curves: where they read `tension_n`, the heating
    /// (under `heat_duty`) rises at `r_h` and the cooling (heater off) falls at `r_c`, so the
    /// duty at which it does neither is `heat_duty × r_c / (r_h + r_c)`; `None` where either
    /// curve does not reach `tension_n` or does not move there.
    pub fn hold_duty(&self, tension_n: f64) -> Option<f64> {
        let (r_h, r_c) = (
            self.heating.speed_at(tension_n)?,
            self.cooling.speed_at(tension_n)?,
        );
        (r_h > 0.0 && r_c > 0.0).then(|| self.heat_duty * r_c / (r_h + r_c))
    }

    /// The lowest duty at which the test judges a spring at `tension_n`: under it a healthy
    /// spring cools at most [`PASSIVE_FALL_FRACTION`] of its passive rate,
    /// `(1 − PASSIVE_FALL_FRACTION) × hold_duty`.
    pub fn lowest_duty(&self, tension_n: f64) -> Option<f64> {
        self.hold_duty(tension_n)
            .map(|u| (1.0 - PASSIVE_FALL_FRACTION) * u)
    }

    /// How far the spring falls from `from_n` in `over_s` with its heater off, N: along its
    /// cooling curve from where the curve reads `from_n`; `None` outside the curve (above its
    /// peak, below its end, or past its end in time).
    pub fn fall_n(&self, from_n: f64, over_s: f64) -> Option<f64> {
        if !(over_s.is_finite() && over_s >= 0.0) {
            return None;
        }
        let t1 = self.cooling.time_at(from_n)? + over_s;
        let end = self.cooling.points.last()?.0;
        (t1 <= end + 1e-9).then(|| from_n - self.cooling.value_at(t1))
    }
}

/// What went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum FaultKind {
    /// The firmware flagged a load cell (it did not answer, or its reading saturated).
    SensorFault,
    /// The firmware's host-silence watchdog cut every output.
    WatchdogTrip,
    /// The firmware cut a spring that heated longer than its limit.
    HeatLimit,
    /// A tension above the springs' rated force.
    OverTension,
    /// A tension more negative than a slack tendon reads.
    NegativeTension,
    /// A cell whose reading stopped changing.
    CellFrozen,
    /// A tendon that suddenly pulls nothing (a broken spring, a snapped tendon).
    SlackTendon,
    /// A spring that does not answer heat (an open heater, a broken spring).
    NoHeatResponse,
    /// The link to the robot is gone (the USB cable pulled, the port closed).
    LinkLost,
    /// The simulated plant failed (its rod solve did not converge).
    PlantFailure,
}

impl FaultKind {
    /// The name in reports and logs (`sensor-fault`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::SensorFault => "sensor-fault",
            FaultKind::WatchdogTrip => "watchdog-trip",
            FaultKind::HeatLimit => "heat-limit",
            FaultKind::OverTension => "over-tension",
            FaultKind::NegativeTension => "negative-tension",
            FaultKind::CellFrozen => "cell-frozen",
            FaultKind::SlackTendon => "slack-tendon",
            FaultKind::NoHeatResponse => "no-heat-response",
            FaultKind::LinkLost => "link-lost",
            FaultKind::PlantFailure => "plant-failure",
        }
    }

    /// Whether the part is a load cell (its number is the cell's) or a spring.
    fn part(self) -> &'static str {
        match self {
            FaultKind::SensorFault | FaultKind::CellFrozen | FaultKind::NegativeTension => "cell",
            _ => "spring",
        }
    }
}

impl std::fmt::Display for FaultKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One fault, as the run's JSON (`faults`) and the log's `/faults` channel carry it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fault {
    /// What went wrong.
    pub kind: FaultKind,
    /// The spring (or its cell), 1–3; `None` when the fault is not one spring's.
    pub spring: Option<usize>,
    /// The onset, s (the hardware's clock), where it is known: the simulator knows an
    /// injected fault's; the robot does not.
    pub at_s: Option<f64>,
    /// When it was seen, s (the hardware's clock).
    pub detected_at_s: f64,
    /// When every output was off, s; `None` for a fault the run went on with.
    pub outputs_off_at_s: Option<f64>,
    /// What the job did about it (`stopped`, `reported`, `recording redone`, ...).
    pub action: String,
    /// What was seen, with the numbers.
    pub detail: String,
    /// The first moment at or after the onset that the loop raised this spring's duty (asked
    /// it for more tension), s, where the onset is known: a broken part of a spring that is
    /// idle at the onset can show itself only from then on.
    pub asked_at_s: Option<f64>,
    /// When the loop raised this spring's duty in the [`RAISES_KEPT_S`] before the fault was
    /// seen, s (what [`Fault::asked_at_s`] is found from once the onset is known).
    #[serde(skip)]
    pub duty_raises_s: Vec<f64>,
}

impl Fault {
    /// Fills in the onset, and from it [`Fault::asked_at_s`].
    pub fn set_onset(&mut self, at_s: Option<f64>) {
        self.at_s = at_s;
        self.asked_at_s =
            at_s.and_then(|a| self.duty_raises_s.iter().find(|&&r| r >= a - 1e-9).copied());
    }
}

impl Fault {
    /// The one line a fault exit prints: what, where, when, and what was done.
    pub fn line(&self) -> String {
        let part = match self.spring {
            Some(s) => format!(" on {} {s}", self.kind.part()),
            None => String::new(),
        };
        let off = match self.outputs_off_at_s {
            Some(t) => format!("; outputs off at {t:.3} s"),
            None => String::new(),
        };
        let onset = match self.at_s {
            Some(t) => format!(" (onset {t:.3} s)"),
            None => String::new(),
        };
        format!(
            "fault: {}{part} at {:.3} s{onset}: {}{off}; {}",
            self.kind, self.detected_at_s, self.detail, self.action
        )
    }
}

/// What the supervisor does when the firmware's watchdog tripped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum WatchdogRule {
    /// End the run (tracking, the shakedown, a task carrying an object).
    #[default]
    Stop,
    /// Note it, send the duties and the pump state again and go on: for a job that redoes
    /// whatever the trip spoiled (a weighing discards a recording with a trip in it, see
    /// [`Supervised::watchdog_trips`]).
    Rearm,
}

/// How the supervisor judges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MonitorConfig {
    /// The springs' rated force, N (the paper's SMA springs: 7 N, a robot specification).
    pub max_tension_n: f64,
    /// What a watchdog trip does.
    pub watchdog: WatchdogRule,
    /// The heat-limit trip that stops the run (the first ones are reported): 2.
    pub heat_limit_stops_after: u32,
    /// Whether the physical tests run (off only for routines that drive the springs past
    /// what the tests assume; none does today).
    pub physics: bool,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        Self {
            max_tension_n: MAX_TENSION_N,
            watchdog: WatchdogRule::Stop,
            heat_limit_stops_after: 2,
            physics: true,
        }
    }
}

/// Flags counted, not acted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct FaultCounters {
    /// Readings flagged `OVERRUN` (the firmware missed a telemetry slot).
    pub overruns: u64,
    /// Readings flagged `DUTY_CAPPED` (a duty above the firmware's cap was limited).
    pub duty_capped: u64,
    /// Heat-limit trips (rising edges of `HEAT_LIMIT`).
    pub heat_limit_trips: u64,
    /// Watchdog trips (rising edges of `WATCHDOG_TRIPPED`).
    pub watchdog_trips: u64,
}

/// A fault that ended the run, as an error: found in any error's source chain by
/// [`fault_in`], whatever wrappers the hardware error went through.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", .0.line())]
pub struct FaultStop(pub Box<Fault>);

/// The fault in `error` or its sources, if a supervisor ended the run with one.
pub fn fault_in<'e>(error: &'e (dyn std::error::Error + 'static)) -> Option<&'e Fault> {
    let mut cur: Option<&(dyn std::error::Error + 'static)> = Some(error);
    while let Some(e) = cur {
        if let Some(f) = e.downcast_ref::<FaultStop>() {
            return Some(&f.0);
        }
        cur = e.source();
    }
    None
}

/// The error of a [`Supervised`] hardware.
#[derive(Debug, thiserror::Error)]
pub enum SupervisedError<E: HardwareError> {
    /// The backend failed.
    #[error(transparent)]
    Hardware(E),
    /// A fault ended the run; every output is off.
    #[error("{0}")]
    Fault(#[source] FaultStop),
}

impl<E: HardwareError> HardwareError for SupervisedError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            SupervisedError::Hardware(e) => e.kind(),
            SupervisedError::Fault(_) => ErrorKind::Fault,
        }
    }
}

/// Drops the entries of `q` older than `from_s` (by the time `at` reads off each).
fn keep_since<T>(q: &mut VecDeque<T>, from_s: f64, at: impl Fn(&T) -> f64) {
    while q.front().is_some_and(|e| at(e) < from_s - 1e-9) {
        q.pop_front();
    }
}

/// How long the newest [`FIRST_HEAT_DUTY_S`] duty-seconds of `history` ((time s, tension N,
/// duty) under heat, oldest first) took up to `now_s`, s; infinite while it holds less.
fn first_heat_window_s(history: &VecDeque<(f64, f64, f64)>, now_s: f64) -> f64 {
    let mut heat = 0.0;
    let mut until = now_s;
    for &(t, _, duty) in history.iter().rev() {
        heat += duty * (until - t);
        until = t;
        if heat >= FIRST_HEAT_DUTY_S - 1e-9 {
            return now_s - t;
        }
    }
    f64::INFINITY
}

/// What the supervisor knows of one spring and its cell.
#[derive(Debug, Clone, Default)]
struct Channel {
    readings: VecDeque<(f64, f64)>,
    lowest_n: Option<f64>,
    last_value: Option<f64>,
    last_time_s: f64,
    /// How many times each cell had changed when the present value was first read.
    changes_at_value: [usize; 3],
    run_len: usize,
    /// When the present value was first read, s.
    value_since_s: f64,
    /// The last runs of equal readings: how many, and the time from the first of them to the
    /// next value, s.
    runs: VecDeque<(usize, f64)>,
    changes: usize,
    heat_since_s: Option<f64>,
    steady_since_s: Option<(f64, f64)>,
    steady_history: VecDeque<(f64, f64)>,
    zero_n: f64,
    tare_from_n: Option<f64>,
    heat_history: VecDeque<(f64, f64, f64)>,
    /// The duty filtered with each of [`THERMAL_TAUS_S`] (a temperature proxy), and when.
    thermal: Option<(f64, [f64; THERMAL_TAUS_S.len()])>,
    /// Readings since the spring began warming (time, tension), and the start.
    warming: VecDeque<(f64, [f64; 3])>,
    warming_since_s: Option<f64>,
}

/// The reading noise of a load cell, N rms, from consecutive `readings_n` of it: the median of
/// their absolute second differences (a slow tension change cancels; a second difference of
/// white noise has σ·√6, and the median absolute value of a normal is 0.6745 σ). `None` with
/// fewer than 8 readings.
pub fn reading_noise_n(readings_n: &[f64]) -> Option<f64> {
    if readings_n.len() < 8 {
        return None;
    }
    let mut d: Vec<f64> = readings_n
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .collect();
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2] / 0.6745 / 6f64.sqrt())
}

impl Channel {
    fn noise_n(&self) -> f64 {
        let v: Vec<f64> = self.readings.iter().map(|&(_, x)| x).collect();
        reading_noise_n(&v).unwrap_or(0.0)
    }

    fn margin_n(&self) -> f64 {
        MARGIN_FLOOR_N.max(8.0 * self.noise_n())
    }

    fn mean_of(&self, from_end: usize, count: usize) -> Option<f64> {
        let n = self.readings.len();
        if n < from_end + count {
            return None;
        }
        let s: f64 = self
            .readings
            .iter()
            .skip(n - from_end - count)
            .take(count)
            .map(|&(_, x)| x)
            .sum();
        Some(s / count as f64)
    }

    /// Forgets the levels (after a tare the zero moved); the noise and the runs stay. The
    /// first reading after the tare moves the zero by the jump it shows.
    fn rebase(&mut self) {
        self.tare_from_n = self.mean_of(0, 3.min(self.readings.len()).max(1));
        self.readings.clear();
        self.lowest_n = None;
        self.heat_since_s = None;
        self.heat_history.clear();
        self.warming.clear();
        self.warming_since_s = None;
    }

    /// Advances the temperature proxies to `t` under `duty` (held since the last sample) and
    /// says whether the spring is warming: its duty above every one of them.
    fn warm(&mut self, t: f64, duty: f64) -> bool {
        let (t0, mut th) = self.thermal.unwrap_or((t, [duty; THERMAL_TAUS_S.len()]));
        let dt = (t - t0).max(0.0);
        for (x, tau) in th.iter_mut().zip(THERMAL_TAUS_S) {
            *x += (duty - *x) * (1.0 - (-dt / tau).exp());
        }
        self.thermal = Some((t, th));
        th.iter().all(|&x| duty >= x + WARMING_DUTY)
    }
}

/// What the supervisor knows, apart from the hardware (so a wait can judge every step the
/// hardware shows it while the hardware is busy waiting).
#[derive(Debug)]
struct Watch {
    config: MonitorConfig,
    channels: [Channel; 3],
    faults: Vec<Fault>,
    counters: FaultCounters,
    stopped: Option<usize>,
    last_flags: StatusFlags,
    duties: [f64; 3],
    pump_on: bool,
    fan_duty: f64,
    last_read_s: Option<f64>,
    /// A stop was decided: the outputs go off at the next chance (at once, in the call).
    off_pending: bool,
    /// A watchdog trip to re-arm: the duties, the pump and the fan sent again.
    rearm_pending: bool,
    /// When each spring's duty was raised (see [`RAISE_DUTY`]), and its lowest since.
    raises: [VecDeque<f64>; 3],
    raise_floor: [f64; 3],
    /// Each spring's passive cooling, when the job gave the shakedown's curves.
    cooling: Option<[PassiveCooling; 3]>,
    /// The last readings for the passive-cooling test: (time, tensions, applied duties).
    recent: VecDeque<(f64, [f64; 3], [f64; 3])>,
}

/// A [`Hardware`] that acts on every flag and watches the physics (see the module docs).
#[derive(Debug)]
pub struct Supervised<H: Hardware> {
    hw: H,
    w: Watch,
}

impl<H: Hardware> Supervised<H> {
    /// Supervises `hw` with `config`.
    pub fn new(hw: H, config: MonitorConfig) -> Self {
        Self {
            hw,
            w: Watch {
                config,
                channels: Default::default(),
                faults: Vec::new(),
                counters: FaultCounters::default(),
                stopped: None,
                last_flags: StatusFlags::default(),
                duties: [0.0; 3],
                pump_on: false,
                fan_duty: 0.0,
                last_read_s: None,
                off_pending: false,
                rearm_pending: false,
                raises: Default::default(),
                raise_floor: [0.0; 3],
                cooling: None,
                recent: VecDeque::new(),
            },
        }
    }

    /// Turns on the passive-cooling test (see the module docs) with each spring's cooling as
    /// its shakedown measured it on this robot.
    pub fn with_passive_cooling(mut self, cooling: [PassiveCooling; 3]) -> Self {
        self.w.cooling = Some(cooling);
        self
    }

    /// The wrapped hardware.
    pub fn inner(&mut self) -> &mut H {
        &mut self.hw
    }

    /// The wrapped hardware, shared.
    pub fn inner_ref(&self) -> &H {
        &self.hw
    }

    /// Gives the hardware back.
    pub fn into_inner(self) -> H {
        self.hw
    }

    /// Every fault seen so far, in order.
    pub fn faults(&self) -> &[Fault] {
        &self.w.faults
    }

    /// Mutable faults, for the job to fill in the onset it knows or its action.
    pub fn faults_mut(&mut self) -> &mut [Fault] {
        &mut self.w.faults
    }

    /// The fault that ended the run, if one did.
    pub fn stopping_fault(&self) -> Option<&Fault> {
        self.w.stopped.and_then(|i| self.w.faults.get(i))
    }

    /// Each load cell's reading noise over its last [`NOISE_WINDOW`] readings, N rms (0 before
    /// 8 readings): the run's own estimate, which its thresholds scale with.
    pub fn noise_n(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.w.channels[i].noise_n())
    }

    /// The counted flags.
    pub fn counters(&self) -> FaultCounters {
        self.w.counters
    }

    /// Watchdog trips so far (a weighing compares it before and after a recording).
    pub fn watchdog_trips(&self) -> u64 {
        self.w.counters.watchdog_trips
    }

    /// Sets the watchdog rule from now on (a task that grips an object stops on a trip).
    pub fn set_watchdog_rule(&mut self, rule: WatchdogRule) {
        self.w.config.watchdog = rule;
    }

    /// Records a fault the job saw itself (the link lost, the plant failed) and switches
    /// every output off; returns the error to end the run with.
    pub fn fail(
        &mut self,
        kind: FaultKind,
        spring: Option<usize>,
        detail: String,
    ) -> SupervisedError<H::Error> {
        let now = self.hw.now_s();
        let r = self.w.stop(kind, spring, now, detail);
        match self.settle(Err(r)) {
            Err(e) => e,
            Ok(()) => SupervisedError::Fault(FaultStop(Box::new(
                self.w.faults[self.w.faults.len() - 1].clone(),
            ))),
        }
    }

    fn latched(&self) -> Result<(), SupervisedError<H::Error>> {
        match self.stopping_fault() {
            Some(f) => Err(SupervisedError::Fault(FaultStop(Box::new(f.clone())))),
            None => Ok(()),
        }
    }

    /// Carries out what the watch decided: every output off for a stop (its time written
    /// into the fault), the duties and pump sent again for a re-arm; the stop as the error.
    fn settle(&mut self, verdict: Result<(), FaultStop>) -> Result<(), SupervisedError<H::Error>> {
        if self.w.off_pending {
            self.w.off_pending = false;
            // Outputs off first, whatever happens to the bookkeeping. The link may be what
            // failed; the firmware's watchdog then switches off.
            let off = self.hw.outputs_off();
            let now = self.hw.now_s();
            if let Some(i) = self.w.stopped {
                let f = &mut self.w.faults[i];
                if off.is_ok() {
                    f.outputs_off_at_s = Some(now.max(f.detected_at_s));
                }
                if let Some(t) = f.outputs_off_at_s {
                    if f.action.starts_with("stopped; the gripped object dropped") {
                        f.action = format!("stopped; the gripped object dropped at {t:.3} s");
                    }
                }
            }
        }
        if self.w.rearm_pending {
            self.w.rearm_pending = false;
            let (pump, duties) = (self.w.pump_on, self.w.duties);
            self.hw.set_pump(pump).map_err(SupervisedError::Hardware)?;
            if self.hw.has_fan() {
                let fan = self.w.fan_duty;
                self.hw.set_fan(fan).map_err(SupervisedError::Hardware)?;
            }
            self.hw
                .set_duties(duties)
                .map_err(SupervisedError::Hardware)?;
        }
        match verdict {
            Ok(()) => Ok(()),
            Err(_) => self.latched(),
        }
    }
}

impl Watch {
    fn stop(
        &mut self,
        kind: FaultKind,
        spring: Option<usize>,
        detected_at_s: f64,
        detail: String,
    ) -> FaultStop {
        self.duties = [0.0; 3];
        let action = if self.pump_on {
            // The cup lets go when the pump stops.
            format!("stopped; the gripped object dropped at {detected_at_s:.3} s")
        } else {
            "stopped".to_string()
        };
        self.pump_on = false;
        let fault = Fault {
            kind,
            spring,
            at_s: None,
            detected_at_s,
            outputs_off_at_s: None,
            action,
            detail,
            asked_at_s: None,
            duty_raises_s: spring
                .and_then(|sp| self.raises.get(sp - 1))
                .map(|r| r.iter().copied().collect())
                .unwrap_or_default(),
        };
        self.faults.push(fault.clone());
        self.stopped = Some(self.faults.len() - 1);
        self.off_pending = true;
        FaultStop(Box::new(fault))
    }

    fn report(
        &mut self,
        kind: FaultKind,
        spring: Option<usize>,
        at_s: f64,
        detail: String,
        action: &str,
    ) {
        self.faults.push(Fault {
            kind,
            spring,
            at_s: None,
            detected_at_s: at_s,
            outputs_off_at_s: None,
            action: action.to_string(),
            detail,
            asked_at_s: None,
            duty_raises_s: spring
                .and_then(|sp| self.raises.get(sp - 1))
                .map(|r| r.iter().copied().collect())
                .unwrap_or_default(),
        });
    }

    fn check(&mut self, m: &Measurement) -> Result<(), FaultStop> {
        let t = m.time_s;
        let flags = m.status;
        let cells = flags.faulty_channels();
        let first_faulty = cells.iter().position(|&c| c).map(|i| i + 1);
        // Flags first: what the firmware knows beats what we infer.
        if flags.contains(StatusFlags::SENSOR_FAULT) {
            let which = match first_faulty {
                Some(c) => format!("the firmware flags load cell {c} (no reading, or saturated)"),
                None => "the firmware flags a load cell (no reading, or saturated)".to_string(),
            };
            return Err(self.stop(FaultKind::SensorFault, first_faulty, t, which));
        }
        let rising = |f: u16| flags.contains(f) && !self.last_flags.contains(f);
        let watchdog_edge = rising(StatusFlags::WATCHDOG_TRIPPED);
        let heat_edge = rising(StatusFlags::HEAT_LIMIT);
        if flags.contains(StatusFlags::OVERRUN) {
            self.counters.overruns += 1;
        }
        if flags.contains(StatusFlags::DUTY_CAPPED) {
            self.counters.duty_capped += 1;
        }
        self.last_flags = flags;
        if watchdog_edge {
            self.counters.watchdog_trips += 1;
            let detail = "the firmware's host-silence watchdog cut every output".to_string();
            match self.config.watchdog {
                WatchdogRule::Stop => {
                    return Err(self.stop(FaultKind::WatchdogTrip, None, t, detail));
                }
                WatchdogRule::Rearm => {
                    self.report(
                        FaultKind::WatchdogTrip,
                        None,
                        t,
                        detail,
                        "re-armed; the recording it spoiled is redone",
                    );
                    self.rearm_pending = true;
                }
            }
        }
        if heat_edge {
            self.counters.heat_limit_trips += 1;
            let spring = first_faulty;
            let detail = format!(
                "the firmware cut {} after its longest continuous heating",
                spring.map_or("a spring".to_string(), |s| format!("spring {s}"))
            );
            if self.counters.heat_limit_trips >= u64::from(self.config.heat_limit_stops_after) {
                let detail = format!("{detail} (trip {})", self.counters.heat_limit_trips);
                return Err(self.stop(FaultKind::HeatLimit, spring, t, detail));
            }
            self.report(
                FaultKind::HeatLimit,
                spring,
                t,
                detail,
                "reported; the run goes on",
            );
        }
        if self.config.physics {
            self.check_physics(m)?;
        }
        Ok(())
    }

    fn check_physics(&mut self, m: &Measurement) -> Result<(), FaultStop> {
        let t = m.time_s;
        let new_sample = self.last_read_s.is_none_or(|last| t > last);
        self.last_read_s = Some(t);
        if !new_sample {
            return Ok(());
        }
        let heat_limited = m.status.contains(StatusFlags::HEAT_LIMIT);
        let capped = m.status.contains(StatusFlags::DUTY_CAPPED);
        // How often each cell's value changed, before this reading: a cell frozen while another
        // went on changing is frozen alone (a stale frame from the link or the firmware freezes
        // all three, and is the firmware's stale flag's to call).
        let changes = self.channels.each_ref().map(|c| c.changes);
        if self.cooling.is_some() {
            let cut = m.status.contains(StatusFlags::WATCHDOG_TRIPPED) || heat_limited || capped;
            let applied = if cut { [0.0; 3] } else { self.duties };
            self.recent.push_back((t, m.tensions_n, applied));
            keep_since(&mut self.recent, t - PASSIVE_FALL_WINDOW_S, |e| e.0);
        }
        for i in 0..3 {
            let x = m.tensions_n[i];
            let max_n = self.config.max_tension_n;
            let ch = &mut self.channels[i];
            let margin = ch.margin_n();
            // Over the rated force: in this cycle.
            if x > max_n + margin {
                let d = format!(
                    "{x:.3} N is above the springs' rated {max_n:.1} N (+{margin:.3} N margin)"
                );
                return Err(self.stop(FaultKind::OverTension, Some(i + 1), t, d));
            }
            // Frozen: equal readings in a row, longer than the cell's usual runs.
            if ch.last_value == Some(x) {
                ch.run_len += 1;
            } else {
                if ch.last_value.is_some() {
                    ch.changes += 1;
                    ch.runs.push_back((ch.run_len, t - ch.value_since_s));
                    if ch.runs.len() > 32 {
                        ch.runs.pop_front();
                    }
                }
                ch.run_len = 1;
                ch.value_since_s = t;
                ch.last_value = Some(x);
                ch.changes_at_value = changes;
            }
            ch.last_time_s = t;
            let noise = ch.noise_n();
            if ch.changes >= FROZEN_ARM_CHANGES && noise >= NOISE_FREE_N && !ch.runs.is_empty() {
                let n = ch.runs.len() as f64;
                let usual = ch.runs.iter().map(|r| r.0).sum::<usize>() as f64 / n;
                let usual_s = ch.runs.iter().map(|r| r.1).sum::<f64>() / n;
                let limit = ((3.0 * usual).ceil() as usize).max(FROZEN_MIN_RUN);
                // Over as long as that many readings usually take: readings that come faster
                // than the cell converts (a short step at the end of a wait) repeat its last
                // conversion without saying anything.
                let long_enough = t - ch.value_since_s >= 0.9 * (limit - 1) as f64 * usual_s;
                // Another cell went on changing meanwhile (twice at least: a late update of
                // every cell changes the others once, at its end).
                let others_changed = (0..3)
                    .filter(|&j| j != i)
                    .any(|j| changes[j] >= ch.changes_at_value[j] + 2);
                if ch.run_len >= limit && long_enough && others_changed {
                    let d = format!(
                        "load cell {} read exactly {x:.4} N {} times in a row (its noise of {:.1} mN changes it every {usual:.1} readings)",
                        i + 1,
                        ch.run_len,
                        noise * 1e3
                    );
                    return Err(self.stop(FaultKind::CellFrozen, Some(i + 1), t, d));
                }
            }
            if let Some(before_tare) = ch.tare_from_n.take() {
                ch.zero_n -= before_tare - x;
            }
            ch.readings.push_back((t, x));
            if ch.readings.len() > NOISE_WINDOW {
                ch.readings.pop_front();
            }
            // The lowest level so far (a mean of five, ten readings back: a sudden drop is
            // compared with what came before it).
            if let Some(level) = ch.mean_of(10, 5) {
                ch.lowest_n = Some(ch.lowest_n.map_or(level, |l: f64| l.min(level)));
            }
            let (Some(now), Some(before), Some(lowest)) =
                (ch.mean_of(0, 3), ch.mean_of(5, 5), ch.lowest_n)
            else {
                continue;
            };
            // What a tendon pulling nothing reads: 0 N, moved by the tares since the start.
            let zero = ch.zero_n;
            // Negative beyond what a slack tendon reads.
            if now < zero - 4.0 * margin {
                let d = format!(
                    "{now:.3} N: a tendon cannot push (a slack one reads {zero:.3} N, margin {:.3} N)",
                    4.0 * margin
                );
                return Err(self.stop(FaultKind::NegativeTension, Some(i + 1), t, d));
            }
            // A sudden drop to about what a tendon pulling nothing reads, below anything the
            // spring read: it pulls nothing any more.
            let slack_below = zero + (0.25 * (lowest - zero)).max(2.0 * margin);
            if now < slack_below && now < lowest - margin && now < before - 2.0 * margin {
                let d = format!(
                    "tension fell from {before:.3} N to {now:.3} N within 0.2 s, below its lowest {lowest:.3} N to about what a slack tendon reads ({zero:.3} N): a broken spring or a snapped tendon"
                );
                return Err(self.stop(FaultKind::SlackTendon, Some(i + 1), t, d));
            }
            // Warming (its duty above every temperature proxy) and cooling steadily: the heat
            // does not arrive. The firmware's cuts (a watchdog trip, the heat limit, a capped
            // duty) leave it without the heat that was commanded.
            let cut = m.status.contains(StatusFlags::WATCHDOG_TRIPPED) || heat_limited || capped;
            let applied = if cut { 0.0 } else { self.duties[i] };
            let warming = ch.warm(t, applied) && !cut;
            if warming {
                let since = *ch.warming_since_s.get_or_insert(t);
                ch.warming.push_back((t, m.tensions_n));
                keep_since(&mut ch.warming, t - WARMING_LONGEST_S, |e| e.0);
                let n = ch.warming.len();
                if t - since >= WARMING_FALL_WINDOW_S && n >= 30 {
                    let w = &ch.warming;
                    let mean = |from: usize, j: usize| {
                        w.range(from..from + 10).map(|r| r.1[j]).sum::<f64>() / 10.0
                    };
                    let (first, mid, last) = (mean(0, i), mean(n / 2 - 5, i), mean(n - 10, i));
                    let fall = first - last;
                    // The others relaxing shorten this tendon's path (the rod straightens),
                    // so a fall of theirs pulls this one down too, by a fraction of theirs.
                    let others_fall = (0..3)
                        .filter(|&j| j != i)
                        .map(|j| mean(0, j) - mean(n - 10, j))
                        .sum::<f64>()
                        / 2.0;
                    let largest_drop = w
                        .iter()
                        .zip(w.iter().skip(1))
                        .map(|(a, b)| a.1[i] - b.1[i])
                        .fold(0.0, f64::max);
                    if fall > WARMING_FALL_MARGINS * margin + COUPLING * others_fall.max(0.0)
                        && mid < first - 0.25 * fall
                        && last < mid - 0.25 * fall
                        && largest_drop < 0.5 * fall
                    {
                        let d = format!(
                            "spring {} warming (duty raised to {:.0} %, above what it had for {:.1} s) is cooling: tension {first:.3} -> {mid:.3} -> {last:.3} N in {:.1} s; it does not answer heat (an open heater)",
                            i + 1,
                            applied * 100.0,
                            t - since,
                            t - w.front().map_or(t, |r| r.0)
                        );
                        return Err(self.stop(FaultKind::NoHeatResponse, Some(i + 1), t, d));
                    }
                }
            } else {
                ch.warming_since_s = None;
                ch.warming.clear();
            }
            // Heated at a duty that holds it, and cooling as fast as its shakedown showed it
            // cooling with the heater off (the rule needs the shakedown's curves).
            if let Some(cooling) = self.cooling.as_ref().map(|c| &c[i])
                && let Some(d) = passive_fall(&self.recent, cooling, i, margin)
            {
                return Err(self.stop(FaultKind::NoHeatResponse, Some(i + 1), t, d));
            }
            // Held at one duty long enough to have settled, and cooling steadily: the heat
            // does not arrive (a healthy spring at a constant duty settles within a few of its
            // thermal time constants; a load put on or taken off is a step, not a steady fall).
            let duty = self.duties[i];
            match ch.steady_since_s {
                Some((_, d)) if (d - duty).abs() <= 0.01 => {}
                _ => {
                    ch.steady_since_s = Some((t, duty));
                    ch.steady_history.clear();
                }
            }
            ch.steady_history.push_back((t, x));
            keep_since(&mut ch.steady_history, t - STEADY_FALL_WINDOW_S, |e| e.0);
            if let Some((since, d)) = ch.steady_since_s {
                let h: Vec<f64> = ch.steady_history.iter().map(|&(_, v)| v).collect();
                let n = h.len();
                if d >= STEADY_DUTY && t - since >= SETTLE_S && !heat_limited && !capped && n >= 15
                {
                    let mean = |from: usize| h[from..from + 5].iter().sum::<f64>() / 5.0;
                    let (first, mid, last) = (mean(0), mean(n / 2 - 2), mean(n - 5));
                    // A steady fall: spread over the window, not one step (a load put on or
                    // taken off).
                    let largest_drop = h.windows(2).map(|w| w[0] - w[1]).fold(0.0, f64::max);
                    if mid < first - margin
                        && last < mid - margin
                        && largest_drop < 0.5 * (first - last)
                    {
                        let d = format!(
                            "spring {} held at {:.0} % duty for {:.0} s is cooling: tension {first:.3} -> {mid:.3} -> {last:.3} N in {STEADY_FALL_WINDOW_S:.1} s; it does not answer heat (an open heater)",
                            i + 1,
                            d * 100.0,
                            t - since
                        );
                        return Err(self.stop(FaultKind::NoHeatResponse, Some(i + 1), t, d));
                    }
                }
            }
            // Under full heat and not answering.
            let duty = self.duties[i];
            if duty >= HEAT_DUTY && !heat_limited && !capped {
                let since = *ch.heat_since_s.get_or_insert(t);
                ch.heat_history.push_back((t, now, duty));
                keep_since(&mut ch.heat_history, t - FIRST_HEAT_WINDOW_MAX_S, |e| e.0);
                // At full heat a healthy spring cannot cool (it is never hotter than full heat
                // keeps it): a fall over the last FALL_WINDOW_S says the heat does not arrive.
                let recent: Vec<(f64, f64, f64)> = ch
                    .heat_history
                    .iter()
                    .copied()
                    .filter(|h| h.0 >= t - FALL_WINDOW_S - 1e-9)
                    .collect();
                let min_recent = recent.iter().map(|h| h.2).fold(1.0, f64::min);
                let fell_from = (t - since >= FALL_WINDOW_S)
                    .then(|| recent.first().copied())
                    .flatten()
                    .filter(|_| min_recent >= ALL_DUTY)
                    .map(|h| h.1)
                    .filter(|&start_n| now < start_n - 1.5 * margin);
                // Under heat for the whole window and still at its coldest.
                let start_n = ch.heat_history.front().map_or(now, |h| h.1);
                // At its coldest: the time a cold spring's heat takes to start it pulling.
                let window_s = first_heat_window_s(&ch.heat_history, t);
                let start_n = ch
                    .heat_history
                    .iter()
                    .find(|h| h.0 >= t - window_s - 1e-9)
                    .map_or(start_n, |h| h.1);
                let dead = t - since >= window_s
                    && now < lowest + margin
                    && (now - start_n).abs() < margin;
                if fell_from.is_some() || dead {
                    let from = fell_from.unwrap_or(start_n);
                    let d = format!(
                        "spring {} under {:.0} % duty for {:.1} s: tension {from:.3} -> {now:.3} N (lowest {lowest:.3} N); it does not answer heat (an open heater, a broken spring or tendon)",
                        i + 1,
                        duty * 100.0,
                        t - since
                    );
                    return Err(self.stop(FaultKind::NoHeatResponse, Some(i + 1), t, d));
                }
            } else {
                ch.heat_since_s = None;
                ch.heat_history.clear();
            }
        }
        Ok(())
    }
}

impl<H: Hardware> Supervised<H> {
    /// A backend error as the supervisor's: a lost link is a fault (the firmware's watchdog
    /// switches the outputs off after its silence time); anything else passes through.
    fn pass<T>(&mut self, r: Result<T, H::Error>) -> Result<T, SupervisedError<H::Error>> {
        match r {
            Ok(v) => Ok(v),
            Err(e) if e.kind() == ErrorKind::LinkLost => {
                let now = self.hw.now_s();
                let stop = self.w.stop(
                    FaultKind::LinkLost,
                    None,
                    now,
                    format!(
                        "the link to the robot is gone ({e}); the firmware's watchdog switches every output off"
                    ),
                );
                match self.settle(Err(stop)) {
                    Err(stopped) => Err(stopped),
                    Ok(()) => Err(SupervisedError::Hardware(e)),
                }
            }
            Err(e) => Err(SupervisedError::Hardware(e)),
        }
    }
}

impl<H: Hardware> Hardware for Supervised<H> {
    type Error = SupervisedError<H::Error>;

    fn read(&mut self) -> Result<Measurement, Self::Error> {
        self.latched()?;
        let r = self.hw.read();
        let m = self.pass(r)?;
        let verdict = self.w.check(&m);
        self.settle(verdict)?;
        Ok(m)
    }

    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), Self::Error> {
        self.latched()?;
        let r = self.hw.set_duties(duties);
        self.pass(r)?;
        for (i, &d) in duties.iter().enumerate() {
            if d < HEAT_DUTY {
                self.w.channels[i].heat_since_s = None;
                self.w.channels[i].heat_history.clear();
            }
        }
        let t = self.hw.now_s();
        for (i, &d) in duties.iter().enumerate() {
            let floor = &mut self.w.raise_floor[i];
            if d < *floor {
                *floor = d;
            } else if d >= *floor + RAISE_DUTY {
                *floor = d;
                let r = &mut self.w.raises[i];
                r.push_back(t);
                while r.front().is_some_and(|&x| x < t - RAISES_KEPT_S) {
                    r.pop_front();
                }
            }
        }
        self.w.duties = duties;
        Ok(())
    }

    fn set_pump(&mut self, on: bool) -> Result<(), Self::Error> {
        self.latched()?;
        let r = self.hw.set_pump(on);
        self.pass(r)?;
        self.w.pump_on = on;
        Ok(())
    }

    fn has_fan(&self) -> bool {
        self.hw.has_fan()
    }

    fn set_fan(&mut self, duty: f64) -> Result<(), Self::Error> {
        self.latched()?;
        let r = self.hw.set_fan(duty);
        self.pass(r)?;
        self.w.fan_duty = duty;
        Ok(())
    }

    fn tare(&mut self) -> Result<(), Self::Error> {
        self.latched()?;
        let r = self.hw.tare();
        self.pass(r)?;
        for ch in &mut self.w.channels {
            ch.rebase();
        }
        self.w.recent.clear();
        Ok(())
    }

    fn now_s(&self) -> f64 {
        self.hw.now_s()
    }

    /// Waits watching: every reading the hardware shows on the way is judged, so a fault in a
    /// long wait (a weighing's warm-up) ends it within a step, outputs off.
    fn wait_until(&mut self, time_s: f64) -> Result<(), Self::Error> {
        self.latched()?;
        loop {
            let Self { hw, w } = self;
            let mut verdict = Ok(());
            let r = hw.wait_watching(time_s, &mut |m: &Measurement| {
                verdict = w.check(m);
                verdict.is_ok() && !w.rearm_pending
            });
            self.pass(r)?;
            let again = self.w.rearm_pending;
            self.settle(verdict)?;
            if !again || self.hw.now_s() >= time_s - 1e-9 || time_s.is_nan() {
                return Ok(());
            }
        }
    }

    /// A link found gone here is the `link-lost` fault; after a stop, a request that cannot
    /// reach the robot any more is not an error of its own (the firmware's watchdog switches
    /// the outputs off: the fault already says so).
    fn outputs_off(&mut self) -> Result<(), Self::Error> {
        self.w.duties = [0.0; 3];
        self.w.pump_on = false;
        match self.hw.outputs_off() {
            Err(e) if e.kind() == ErrorKind::LinkLost && self.w.stopped.is_some() => Ok(()),
            r => self.pass(r),
        }
    }
}
