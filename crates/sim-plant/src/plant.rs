//! The simulated robot behind the [`Hardware`] trait: three SMA springs in series with three
//! load cells, pulling three tendons of the true rod.
//!
//! # Injected faults
//! The config's `[[faults]]` ([`FaultSpec`]) break one part of a spring's chain from plant time
//! `at_s` on (resolved to [`FAULT_ONSET_TOLERANCE_S`]; a `wait_until` step is split at the onset of a
//! fault of the physics, so it changes at the onset, not at the next 20 ms step):
//! - `cell-stall`: the cell's converter repeats its last counts exactly; nothing is flagged.
//! - `cell-unplugged`: the cell takes no more samples; its reading holds its last value, and
//!   once that sample is older than [`SENSOR_TIMEOUT_S`] a read carries `SENSOR_FAULT` and the
//!   channel's bit (the firmware's stale channel), and a tare is refused.
//! - `spring-break`: the spring's force is zero whatever its temperature (the heater still heats
//!   it); the tendon is slack, the cell reads ~0 N plus noise.
//! - `heater-open`: the spring gets no Joule power whatever the duty (it cools to ambient).
//! - `tendon-snap`: the tendon is cut between the cell and the robot: the robot gets no tension
//!   from it, the unloaded spring pulls nothing, the cell reads ~0 N plus noise.
//!
//! # Rod failures
//! When the true robot's rod solve fails the plant keeps its last shape for the step and
//! counts it ([`PlantState::rod_failures`], the longest run in
//! [`PlantState::longest_rod_failure_run`]); more than [`MAX_CONSECUTIVE_ROD_FAILURES`] in a row
//! stop the step with [`PlantError::Rod`] naming the tensions and the load.

use smarod_hal::{Hardware, Measurement, StatusFlags};

use crate::config::{FaultKind, FaultSpec, PlantConfig};
use crate::error::PlantError;
use crate::load_profile::{LoadProfile, ProfileOrigin};
use crate::loadcell::{LoadCells, SENSOR_TIMEOUT_S};
use crate::obstacles::{BodyClearance, BodyWatch, Collision, PlantObstacle};
use crate::rng::Rng;
use crate::rod::{RodSample, TendonPath};
use crate::sma::{SmaSpring, SpringSolution};

pub use crate::config::MAX_LOAD_KG;

/// Longest single `wait_until` ahead of the present time, s (a guard against absurd times).
pub const MAX_WAIT_S: f64 = 1e6;

/// Rod solves that may fail in a row (the plant keeps its last shape for each) before a step
/// fails with [`PlantError::Rod`]: a few, so a hard state is ridden out but a plant that has
/// lost its rod never runs on silently.
pub const MAX_CONSECUTIVE_ROD_FAILURES: u32 = 5;

/// An injected fault counts as begun this close before its `at_s`, s (the plant's clock adds
/// 20 ms steps in floating point; a fault at 12.5 s starts at the step that reaches 12.5 s).
pub const FAULT_ONSET_TOLERANCE_S: f64 = 1e-6;

/// The injected fault kinds active on one spring's chain (bits of [`FaultKind::bit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize)]
pub struct FaultMask(pub u8);

impl FaultMask {
    /// True when `kind` is active.
    pub fn contains(self, kind: FaultKind) -> bool {
        self.0 & kind.bit() != 0
    }

    /// True when no fault is active.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The active kinds, in the order of [`FaultKind::ALL`].
    pub fn kinds(self) -> impl Iterator<Item = FaultKind> {
        FaultKind::ALL
            .into_iter()
            .filter(move |k| self.contains(*k))
    }

    fn with(self, kind: FaultKind) -> Self {
        Self(self.0 | kind.bit())
    }
}

/// Everything the simulator knows and a real robot would not tell: for tests, logs and plots.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PlantState {
    /// Simulated time, s.
    pub time_s: f64,
    /// Spring temperatures, °C.
    pub temperatures_c: [f64; 3],
    /// Martensite fractions.
    pub fractions: [f64; 3],
    /// True spring (= tendon) forces, N.
    pub forces_n: [f64; 3],
    /// Spring stretches, m.
    pub stretches_m: [f64; 3],
    /// Tendon path lengths inside the robot, m.
    pub tendon_lengths_m: [f64; 3],
    /// True tip position, m.
    pub tip_m: [f64; 3],
    /// Applied (quantised, capped) duties.
    pub duties: [f64; 3],
    /// Carried load including a gripped object, kg.
    pub load_kg: f64,
    /// Pump state.
    pub pump_on: bool,
    /// Springs at their force limit.
    pub at_force_limit: [bool; 3],
    /// Springs at their stretch limit.
    pub at_stretch_limit: [bool; 3],
    /// Rod solves that failed (the previous shape was kept).
    pub rod_failures: u64,
    /// Rod solves so far.
    pub rod_solves: u64,
    /// Longest run of rod solves that failed in a row.
    pub longest_rod_failure_run: u32,
    /// Injected faults active on each spring's chain (cell, spring, heater, tendon).
    pub active_faults: [FaultMask; 3],
    /// With obstacles ([`SimPlant::set_obstacles`]): the body's smallest clearance now (left
    /// out of the JSON without obstacles).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body_clearance: Option<BodyClearance>,
    /// With obstacles: the smallest clearance so far.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_body_clearance: Option<BodyClearance>,
    /// With obstacles: the penetrations so far ([`SimPlant::collisions`] has each).
    #[serde(skip_serializing_if = "is_zero")]
    pub collisions: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The simulated plant.
#[derive(Debug)]
pub struct SimPlant {
    config: PlantConfig,
    springs: [SmaSpring; 3],
    rod: Box<dyn TendonPath>,
    rod_sample: RodSample,
    cells: LoadCells,
    thermal_rng: Rng,
    tracker_rng: Rng,
    drafts: [f64; 3],
    /// The fan's commanded duty and its speed (a fraction of full, lagging the duty).
    fan_duty: f64,
    fan_speed: f64,
    time_s: f64,
    duties: [f64; 3],
    duty_capped: bool,
    pump_on: bool,
    load_kg: f64,
    /// The load over time (replaces `load_kg` at every step), and where it starts.
    load_profile: Option<LoadProfile>,
    profile_origin: ProfileOrigin,
    rod_input: ([f64; 3], f64),
    rod_failures: u64,
    rod_solves: u64,
    consecutive_rod_failures: u32,
    longest_rod_failure_run: u32,
    active_faults: [FaultMask; 3],
    seed: u64,
    /// The scene's obstacles and what the body did among them (`None`: no scene).
    body: Option<BodyWatch>,
    /// Radius of the object the pump grips (a ball under the cup), m; part of the body
    /// checked against the obstacles while it is gripped.
    pump_object_radius_m: f64,
}

impl SimPlant {
    /// A plant for `config` with its noise from `seed`; the rod model is the one the
    /// configuration names (`robot.model`).
    pub fn new(config: PlantConfig, seed: u64) -> Result<Self, PlantError> {
        config.validate()?;
        let rod = crate::rod::from_config(&config.robot)?;
        Self::with_rod(config, seed, rod)
    }

    /// A plant for `config`, with its noise from `seed`, the rod answered by `rod`. The springs
    /// start cold at their mounting stretch, outputs off, time zero.
    pub fn with_rod(
        config: PlantConfig,
        seed: u64,
        rod: Box<dyn TendonPath>,
    ) -> Result<Self, PlantError> {
        config.validate()?;
        let mut rod = rod;
        let load_profile = config.robot.load_profile()?;
        let load_kg = load_profile
            .as_ref()
            .map_or(config.robot.load_kg, |p| p.mass_kg_at(0.0));
        let springs = [0, 1, 2].map(|i| {
            let mut sma = config.sma.clone();
            let sp = &config.springs;
            sma.stiffness_austenite_n_per_m *= sp.stiffness_scale[i];
            sma.stiffness_martensite_n_per_m *= sp.stiffness_scale[i];
            sma.max_force_n *= sp.max_force_scale[i];
            SmaSpring::new(&sma, &config.thermal, config.mounting.prestretch_m)
        });
        let forces = springs.each_ref().map(SmaSpring::force_n);
        let start = if config.robot.tendons_slack {
            [0.0; 3]
        } else {
            forces
        };
        let rod_sample = rod
            .solve(start, load_kg)
            .map_err(|message| PlantError::Rod {
                tensions_n: forces,
                load_kg,
                in_a_row: 1,
                message,
            })?;
        // Stream 0x10AD: the cells' creep and zero drift (own stream: the others keep their numbers).
        let mut cells =
            LoadCells::new(&config.load_cell, Rng::new(seed, 1), Rng::new(seed, 0x10AD));
        let mut stall_from_s = [f64::INFINITY; 3];
        let mut unplug_from_s = [f64::INFINITY; 3];
        for f in &config.faults {
            let onset = f.at_s - FAULT_ONSET_TOLERANCE_S;
            let i = f.index().min(2);
            match f.kind {
                FaultKind::CellStall => stall_from_s[i] = stall_from_s[i].min(onset),
                FaultKind::CellUnplugged => unplug_from_s[i] = unplug_from_s[i].min(onset),
                _ => {}
            }
        }
        cells.set_fault_onsets(stall_from_s, unplug_from_s);
        let mut plant = Self {
            springs,
            rod,
            rod_sample,
            cells,
            thermal_rng: Rng::new(seed, 2),
            tracker_rng: Rng::new(seed, 3),
            drafts: [0.0; 3],
            fan_duty: 0.0,
            fan_speed: 0.0,
            time_s: 0.0,
            duties: [0.0; 3],
            duty_capped: false,
            pump_on: false,
            load_kg,
            load_profile,
            profile_origin: ProfileOrigin::default(),
            rod_input: ([f64::NAN; 3], load_kg),
            rod_failures: 0,
            rod_solves: 0,
            consecutive_rod_failures: 0,
            longest_rod_failure_run: 0,
            active_faults: [FaultMask::default(); 3],
            seed,
            config,
            body: None,
            pump_object_radius_m: 0.0,
        };
        plant.active_faults = plant.faults_at(0.0);
        // Let the springs and the rod agree before the first reading.
        plant.solve_mechanics()?;
        let forces = plant.forces_n();
        plant.cells.sample_until(0.0, forces);
        Ok(plant)
    }

    /// The plant's configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The injected faults of the configuration, with their onsets (`at_s`).
    pub fn faults(&self) -> &[FaultSpec] {
        &self.config.faults
    }

    /// The injected faults active on each spring's chain now.
    pub fn active_faults(&self) -> [FaultMask; 3] {
        self.active_faults
    }

    /// True for a load cell that still answers (its converter delivers samples; false once
    /// it is unplugged). For a backend that feeds the counts to the firmware (the twin).
    pub fn cells_answering(&self) -> [bool; 3] {
        self.cells.answering(self.time_s)
    }

    /// The faults active at plant time `time_s`.
    fn faults_at(&self, time_s: f64) -> [FaultMask; 3] {
        let mut masks = [FaultMask::default(); 3];
        for f in &self.config.faults {
            if time_s + FAULT_ONSET_TOLERANCE_S >= f.at_s {
                let i = f.index().min(2);
                masks[i] = masks[i].with(f.kind);
            }
        }
        masks
    }

    /// The earliest onset of a fault of the physics (not of a cell, which acts per sample)
    /// more than [`FAULT_ONSET_TOLERANCE_S`] after `time_s`.
    fn next_onset_after(&self, time_s: f64) -> Option<f64> {
        self.config
            .faults
            .iter()
            .filter(|f| !matches!(f.kind, FaultKind::CellStall | FaultKind::CellUnplugged))
            .map(|f| f.at_s)
            .filter(|&t| t > time_s + FAULT_ONSET_TOLERANCE_S)
            .reduce(f64::min)
    }

    /// True spring forces, N.
    pub fn forces_n(&self) -> [f64; 3] {
        self.springs.each_ref().map(SmaSpring::force_n)
    }

    /// The full simulator state.
    pub fn state(&self) -> PlantState {
        PlantState {
            time_s: self.time_s,
            temperatures_c: self.springs.each_ref().map(SmaSpring::temperature_c),
            fractions: self.springs.each_ref().map(SmaSpring::fraction),
            forces_n: self.forces_n(),
            stretches_m: self.springs.each_ref().map(SmaSpring::stretch_m),
            tendon_lengths_m: self.rod_sample.tendon_lengths_m,
            tip_m: self.rod_sample.tip_m,
            duties: self.duties,
            load_kg: self.carried_kg(),
            pump_on: self.pump_on,
            at_force_limit: self.springs.each_ref().map(SmaSpring::at_force_limit),
            at_stretch_limit: self.springs.each_ref().map(SmaSpring::at_stretch_limit),
            rod_failures: self.rod_failures,
            rod_solves: self.rod_solves,
            longest_rod_failure_run: self.longest_rod_failure_run,
            active_faults: self.active_faults,
            body_clearance: self.body.as_ref().and_then(|b| b.now),
            min_body_clearance: self.body.as_ref().and_then(|b| b.min),
            collisions: self.body.as_ref().map_or(0, |b| b.collisions.len()),
        }
    }

    /// Gives the plant a scene's obstacles, in its own base frame: from now on, after every
    /// step's rod solve, the true body (the backbone through the disk centres, inflated by
    /// `robot.disk_radius_m`) is checked against them; every penetration is a [`Collision`]
    /// (no contact mechanics: the rod goes on as if the obstacle were not there). An empty
    /// list removes the check. The body is checked at once in its present shape.
    pub fn set_obstacles(&mut self, obstacles: Vec<PlantObstacle>) -> Result<(), PlantError> {
        for o in &obstacles {
            o.check().map_err(|rule| PlantError::BadObstacle {
                name: o.name.clone(),
                rule,
            })?;
        }
        self.body = (!obstacles.is_empty()).then(|| BodyWatch::new(obstacles));
        self.check_body();
        Ok(())
    }

    /// The penetrations of the body into the obstacles so far, in the order they began.
    pub fn collisions(&self) -> &[Collision] {
        self.body.as_ref().map_or(&[], |b| &b.collisions)
    }

    /// The body's smallest clearance over the run so far (`None` without obstacles).
    pub fn min_body_clearance(&self) -> Option<BodyClearance> {
        self.body.as_ref().and_then(|b| b.min)
    }

    /// The obstacles the body is checked against.
    pub fn obstacles(&self) -> &[PlantObstacle] {
        self.body.as_ref().map_or(&[], |b| &b.obstacles)
    }

    fn check_body(&mut self) {
        if self.body.is_none() {
            return;
        }
        // A model that does not give its backbone: the chord from the base to the tip.
        let points = self.body_points_m();
        let Some(body) = self.body.as_mut() else {
            return;
        };
        let gripped = self.pump_on && self.config.robot.pump_object_kg > 0.0;
        body.check(
            &points,
            self.config.robot.length_m,
            self.config.robot.disk_radius_m,
            if gripped {
                self.pump_object_radius_m
            } else {
                0.0
            },
            self.time_s,
        );
    }

    /// The true robot's body now: its backbone through the disk centres of the last rod solve,
    /// base plate to tip disk, base frame, m (the points the body check inflates by
    /// `robot.disk_radius_m`).
    pub fn body_points_m(&self) -> Vec<[f64; 3]> {
        let points = self.rod.backbone_m();
        if points.len() < 2 {
            vec![[0.0; 3], self.rod_sample.tip_m]
        } else {
            points
        }
    }

    /// Sets the load carried at the tip (not counting an object gripped by the pump), kg.
    pub fn set_load_kg(&mut self, load_kg: f64) -> Result<(), PlantError> {
        if !(load_kg.is_finite() && (0.0..=MAX_LOAD_KG).contains(&load_kg)) {
            return Err(PlantError::InputOutOfRange {
                name: "load_kg",
                value: load_kg,
                limit: "[0, 0.5] kg",
            });
        }
        self.load_kg = load_kg;
        Ok(())
    }

    /// Makes the carried load (not counting an object gripped by the pump) follow `profile`
    /// from [`SimPlant::load_profile_origin`] on (`None`: hold the load it has now).
    pub fn set_load_profile(&mut self, profile: Option<LoadProfile>) {
        self.load_profile = profile;
        self.apply_load_profile(self.time_s);
    }

    /// Makes the carried load follow `profile` from a start a job sets later (the start of its
    /// drawing, through the returned handle); until then the plant holds the profile's first
    /// value.
    pub fn set_load_profile_from_later_start(&mut self, profile: LoadProfile) -> ProfileOrigin {
        let origin = self.load_profile_origin();
        origin.set_s(f64::INFINITY);
        self.set_load_profile(Some(profile));
        origin
    }

    /// The plant's load profile, if it has one.
    pub fn load_profile(&self) -> Option<&LoadProfile> {
        self.load_profile.as_ref()
    }

    /// The handle on where the load profile starts (plant time, s; 0 unless set): a job sets
    /// it when its drawing starts.
    pub fn load_profile_origin(&self) -> ProfileOrigin {
        self.profile_origin.clone()
    }

    fn apply_load_profile(&mut self, time_s: f64) {
        if let Some(p) = &self.load_profile {
            self.load_kg = p.mass_kg_at(time_s - self.profile_origin.get_s());
        }
    }

    /// Sets the mass the suction cup grips when the pump is on, kg.
    pub fn set_pump_object_kg(&mut self, mass_kg: f64) -> Result<(), PlantError> {
        if !(mass_kg.is_finite() && (0.0..=MAX_LOAD_KG).contains(&mass_kg)) {
            return Err(PlantError::InputOutOfRange {
                name: "pump_object_kg",
                value: mass_kg,
                limit: "[0, 0.5] kg",
            });
        }
        self.config.robot.pump_object_kg = mass_kg;
        Ok(())
    }

    /// Sets the radius of the object the pump grips, m (a ball under the cup: part of the body
    /// checked against the obstacles while the pump holds it; 0 for none).
    pub fn set_pump_object_radius_m(&mut self, radius_m: f64) -> Result<(), PlantError> {
        if !(radius_m.is_finite() && (0.0..=0.1).contains(&radius_m)) {
            return Err(PlantError::InputOutOfRange {
                name: "pump_object_radius_m",
                value: radius_m,
                limit: "[0, 0.1] m",
            });
        }
        self.pump_object_radius_m = radius_m;
        Ok(())
    }

    /// Load at the tip now: the set load plus a gripped object, kg.
    pub fn carried_kg(&self) -> f64 {
        let object = if self.pump_on {
            self.config.robot.pump_object_kg
        } else {
            0.0
        };
        (self.load_kg + object).min(MAX_LOAD_KG)
    }

    fn stretch_for(&self, lengths_m: [f64; 3], i: usize) -> f64 {
        self.config.mounting.prestretch_m + lengths_m[i] - self.rod.straight_length_m()
    }

    /// Tensions entering the robot at the base holes: the spring forces (friction acts at
    /// the holes, inside the rod model), or none when the tendons are slack.
    fn entering_tensions(&self, forces_n: [f64; 3]) -> [f64; 3] {
        if self.config.robot.tendons_slack {
            [0.0; 3]
        } else {
            forces_n
        }
    }

    /// Spring `i` at the stretch the tendon lengths give it; a broken spring or a snapped
    /// tendon pulls nothing (the spring rests at its free length at its temperature).
    fn spring_solution(&self, i: usize, lengths_m: [f64; 3]) -> SpringSolution {
        let faults = self.active_faults[i];
        if faults.contains(FaultKind::SpringBreak) || faults.contains(FaultKind::TendonSnap) {
            self.springs[i].solve_at_force(0.0)
        } else {
            self.springs[i].solve_at_stretch(self.stretch_for(lengths_m, i))
        }
    }

    /// Solves springs and rod together at the present temperatures (fixed point on the tendon
    /// lengths, warm-started from the last step), then commits the springs.
    fn solve_mechanics(&mut self) -> Result<(), PlantError> {
        let tol = self.config.solver.rod_tolerance_n;
        let load = self.carried_kg();
        let mut sample = self.rod_sample;
        let mut solutions = [0, 1, 2].map(|i| self.spring_solution(i, sample.tendon_lengths_m));
        let mut failed = None;
        for _ in 0..self.config.solver.rod_max_iterations {
            let effective = self.entering_tensions(solutions.map(|s| s.force_n));
            let same_input = load == self.rod_input.1
                && effective
                    .iter()
                    .zip(self.rod_input.0)
                    .all(|(a, b)| (a - b).abs() < 1e-9);
            let next = if same_input {
                sample
            } else {
                self.rod_solves += 1;
                match self.rod.solve(effective, load) {
                    Ok(s) => {
                        self.rod_input = (effective, load);
                        s
                    }
                    Err(message) => {
                        failed = Some((effective, load, message));
                        break;
                    }
                }
            };
            sample = next;
            let resolved = [0, 1, 2].map(|i| self.spring_solution(i, sample.tendon_lengths_m));
            let change = resolved
                .iter()
                .zip(&solutions)
                .map(|(a, b)| (a.force_n - b.force_n).abs())
                .fold(0.0, f64::max);
            solutions = resolved;
            if change < tol {
                break;
            }
        }
        if let Some((tensions_n, load_kg, message)) = failed {
            self.rod_failures += 1;
            self.consecutive_rod_failures += 1;
            self.longest_rod_failure_run = self
                .longest_rod_failure_run
                .max(self.consecutive_rod_failures);
            if self.consecutive_rod_failures > MAX_CONSECUTIVE_ROD_FAILURES {
                return Err(PlantError::Rod {
                    tensions_n,
                    load_kg,
                    in_a_row: self.consecutive_rod_failures,
                    message,
                });
            }
        } else {
            self.consecutive_rod_failures = 0;
            self.rod_sample = sample;
            self.rod.commit();
        }
        for (i, s) in solutions.iter().enumerate() {
            self.springs[i].commit(s);
        }
        Ok(())
    }

    /// Steps to `time_s` (a fault's onset inside a step ends the step there), showing each
    /// step's reading to `watch` when there is one; `watch` returning false ends the wait.
    fn advance(
        &mut self,
        time_s: f64,
        mut watch: Option<&mut dyn FnMut(&Measurement) -> bool>,
    ) -> Result<(), PlantError> {
        if !(time_s.is_finite() && time_s - self.time_s <= MAX_WAIT_S) {
            return Err(PlantError::InputOutOfRange {
                name: "time_s",
                value: time_s,
                limit: "a finite time at most 1e6 s ahead of now",
            });
        }
        let step = self.config.solver.step_s;
        while time_s - self.time_s > 1e-9 {
            let mut dt = (time_s - self.time_s).min(step);
            if let Some(onset) = self.next_onset_after(self.time_s) {
                if onset - self.time_s < dt - FAULT_ONSET_TOLERANCE_S {
                    dt = onset - self.time_s;
                }
            }
            self.step(dt)?;
            if let Some(w) = watch.as_mut() {
                if !w(&self.cells_reading()) {
                    return Ok(());
                }
            }
        }
        Ok(())
    }

    /// Advances the plant by one step of `dt_s` with the present duties.
    fn step(&mut self, dt_s: f64) -> Result<(), PlantError> {
        let t = &self.config.thermal;
        let a = dt_s / t.draft_correlation_s;
        let power_full = self.config.full_duty_power_w();
        // The heaters act over the step from its start; the mechanics at its end.
        let heater_open = self
            .active_faults
            .map(|m| m.contains(FaultKind::HeaterOpen));
        for i in 0..3 {
            let noise = self.thermal_rng.normal();
            self.drafts[i] += -a * self.drafts[i] + t.draft_rms * (2.0 * a).sqrt() * noise;
            let draft = self.drafts[i].clamp(-0.9, 0.9);
            let power = if heater_open[i] {
                0.0
            } else {
                self.duties[i] * power_full * self.config.springs.heating_scale[i]
            };
            let forced = if self.config.fan.blows_on(i) {
                self.config
                    .fan
                    .forced_over_natural(self.fan_speed * self.config.fan.air_speed_m_s)
            } else {
                0.0
            };
            self.springs[i].heat(power, dt_s, draft, forced);
        }
        if self.config.fan.present {
            // The fan's speed (a fraction of full) follows its duty over the step.
            let tau = self.config.fan.spin_up_s;
            let k = if tau > 0.0 {
                1.0 - (-dt_s / tau).exp()
            } else {
                1.0
            };
            self.fan_speed += (self.fan_duty - self.fan_speed) * k;
        }
        if !self.config.faults.is_empty() {
            self.active_faults = self.faults_at(self.time_s + dt_s);
        }
        self.apply_load_profile(self.time_s + dt_s);
        self.solve_mechanics()?;
        self.time_s += dt_s;
        self.check_body();
        let forces = self.forces_n();
        self.cells.sample_until(self.time_s, forces);
        Ok(())
    }

    /// What the cells and the flags say now (the tracker left out).
    fn cells_reading(&self) -> Measurement {
        let mut status = 0u16;
        if self.duty_capped {
            status |= StatusFlags::DUTY_CAPPED;
        }
        let stale = self.cells.stale(self.time_s);
        for (i, &saturated) in self.cells.saturated().iter().enumerate() {
            if saturated || stale[i] {
                status |= StatusFlags::SENSOR_FAULT | StatusFlags::channel_bit(i);
            }
        }
        Measurement {
            time_s: self.time_s,
            tensions_n: self.cells.tensions_n(),
            status: StatusFlags(status),
            tracked_tip_m: None,
        }
    }

    /// Raw HX711 counts of the latest samples.
    pub fn raw_counts(&self) -> [i32; 3] {
        self.cells.counts()
    }

    /// The seed its noise streams come from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The cells' latest counts without their white noise (`load_cell.noise_counts_rms`):
    /// what a converter that draws each conversion's own noise starts from (the twin).
    pub fn noiseless_counts(&self) -> [i32; 3] {
        self.cells.noiseless_counts()
    }
}

impl Hardware for SimPlant {
    type Error = PlantError;

    fn read(&mut self) -> Result<Measurement, PlantError> {
        let mut m = self.cells_reading();
        m.tracked_tip_m = if self.config.tracker.enabled {
            let sd = self.config.tracker.noise_m_rms;
            let tip = self.rod_sample.tip_m;
            Some([
                tip[0] + sd * self.tracker_rng.normal(),
                tip[1] + sd * self.tracker_rng.normal(),
                tip[2] + sd * self.tracker_rng.normal(),
            ])
        } else {
            None
        };
        Ok(m)
    }

    /// Every integration step is shown to `watch` (the cells' latest reading and the flags,
    /// no tracker: the tracker's noise stream is left as the run's own reads draw it), so the
    /// stepping and the random numbers are those of [`Hardware::wait_until`].
    fn wait_watching(
        &mut self,
        time_s: f64,
        watch: &mut dyn FnMut(&Measurement) -> bool,
    ) -> Result<(), PlantError> {
        self.advance(time_s, Some(watch))
    }

    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), PlantError> {
        for (i, &d) in duties.iter().enumerate() {
            if !(d.is_finite() && (0.0..=1.0).contains(&d)) {
                return Err(PlantError::DutyOutOfRange {
                    spring: i + 1,
                    duty: d,
                });
            }
        }
        let e = &self.config.electrical;
        let levels = f64::from(e.pwm_levels);
        self.duty_capped = duties.iter().any(|&d| d > e.duty_cap);
        self.duties = duties.map(|d| (d.min(e.duty_cap) * levels).round() / levels);
        Ok(())
    }

    fn set_pump(&mut self, on: bool) -> Result<(), PlantError> {
        self.pump_on = on;
        Ok(())
    }

    fn has_fan(&self) -> bool {
        self.config.fan.present
    }

    fn set_fan(&mut self, duty: f64) -> Result<(), PlantError> {
        if !(duty.is_finite() && (0.0..=1.0).contains(&duty)) {
            return Err(PlantError::FanDutyOutOfRange { duty });
        }
        if !self.config.fan.present && duty > 0.0 {
            return Err(PlantError::NoFan { duty });
        }
        let levels = f64::from(self.config.electrical.pwm_levels);
        self.fan_duty = (duty * levels).round() / levels;
        Ok(())
    }

    fn tare(&mut self) -> Result<(), PlantError> {
        // The firmware refuses a tare on a stale channel (NACK sensor fault).
        if let Some(i) = self.cells.stale(self.time_s).iter().position(|&s| s) {
            return Err(PlantError::CellNotAnswering {
                cell: i + 1,
                time_s: self.time_s,
                timeout_s: SENSOR_TIMEOUT_S,
            });
        }
        let forces = self.forces_n();
        self.cells.tare(forces, self.time_s);
        Ok(())
    }

    fn now_s(&self) -> f64 {
        self.time_s
    }

    fn wait_until(&mut self, time_s: f64) -> Result<(), PlantError> {
        self.advance(time_s, None)
    }
}
