//! The world around a scene task's robot, on the simulated plant behind its hardware: what no
//! robot command does and the world does instead. The obstacles stand in the room, the object
//! lies under the cup, an operator puts a calibration mass on the tip, an outside observer sees
//! the robot's body against the obstacles and where the object fell, and an external tracker
//! sees the tip (the identification's camera).
//!
//! A task runs on a [`SceneWorld`]: a hardware and the room it stands in. On the simulator the
//! room is the simulated plant ([`ScenePlant`]), either the hardware itself ([`SimPlant`],
//! stepped directly) or behind it ([`PlantBehind`]: the twin, the firmware in the emulator on
//! the plant, spoken to over its pseudo-terminal as the robot is over USB). On the robot
//! ([`OnRobot`]) the room is real: the obstacles are there already, an operator puts the
//! masses on, and nobody beside it measures the body or the drop. The controller never reads
//! the plant through this: only the task's setting of the world and its scoring do.

use std::sync::{Arc, Mutex, MutexGuard};

use smarod_controller::plan::{Obstacle, Shape};
use smarod_controller::{Hardware, Measurement};
use smarod_sim_plant::{Collision, ObstacleShape, PlantObstacle, SimPlant};

use crate::JobResult;

/// The obstacles as the plant takes them (its own shapes).
pub fn plant_obstacles(obstacles: &[Obstacle]) -> Vec<PlantObstacle> {
    obstacles
        .iter()
        .map(|o| PlantObstacle {
            name: o.name.clone(),
            shape: match o.shape {
                Shape::Box { min_m, max_m } => ObstacleShape::Box { min_m, max_m },
                Shape::Cylinder { a_m, b_m, radius_m } => {
                    ObstacleShape::Cylinder { a_m, b_m, radius_m }
                }
                Shape::HalfSpace { point_m, normal } => {
                    ObstacleShape::HalfSpace { point_m, normal }
                }
            },
        })
        .collect()
}

/// The plant's record of its body against the obstacles: the smallest clearance (mm, the
/// obstacle's name, when) and the collisions.
pub(crate) type BodyRecord = (Option<(f64, String, f64)>, Vec<Collision>);

/// Robot's body record from its plant.
pub(crate) fn body_record(plant: &SimPlant, obstacles: &[Obstacle]) -> BodyRecord {
    let min = plant.min_body_clearance().map(|c| {
        (
            c.clearance_m * 1e3,
            obstacles
                .get(c.obstacle)
                .map_or_else(String::new, |o| o.name.clone()),
            c.time_s,
        )
    });
    (min, plant.collisions().to_vec())
}

/// What an observer beside the robot saw at the end of a task (the simulator only).
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    /// The true tip, base frame, m.
    pub tip_m: [f64; 3],
    /// The plant's record of its body against the obstacles.
    pub body: BodyRecord,
    /// The plant's rod solves.
    pub plant_rod: crate::PlantRod,
}

/// A hardware in its room: what a scene task does to the world, and what it can see of it.
pub trait SceneWorld: Hardware {
    /// The scene's obstacles are in the room from now on (the plant checks its body against
    /// them; a real room has them already).
    fn place_obstacles(&mut self, obstacles: &[Obstacle]) -> JobResult<()>;
    /// An operator puts `kg` on the tip (0: takes it off).
    fn put_mass_kg(&mut self, kg: f64) -> Result<(), String>;
    /// What an observer saw: the true tip and body (`None` on the robot: nobody measures it).
    fn observed(&mut self, obstacles: &[Obstacle]) -> Option<Observed>;
}

impl<T: ScenePlant> SceneWorld for T {
    fn place_obstacles(&mut self, obstacles: &[Obstacle]) -> JobResult<()> {
        self.plant()
            .set_obstacles(plant_obstacles(obstacles))
            .map_err(crate::plant::plant_error)
    }

    fn put_mass_kg(&mut self, kg: f64) -> Result<(), String> {
        self.plant().set_load_kg(kg).map_err(|e| e.to_string())
    }

    fn observed(&mut self, obstacles: &[Obstacle]) -> Option<Observed> {
        let plant = self.plant();
        Some(Observed {
            tip_m: plant.state().tip_m,
            body: body_record(&plant, obstacles),
            plant_rod: crate::PlantRod::of(&plant),
        })
    }
}

/// The robot in a real room: the obstacles are there, `operator(kg)` asks someone to put `kg`
/// on the tip (0: take it off) and returns when it is done, and nobody measures the body.
pub struct OnRobot<H, F> {
    /// The robot's link.
    pub hardware: H,
    /// The operator's hands.
    pub operator: F,
}

impl<H: std::fmt::Debug, F> std::fmt::Debug for OnRobot<H, F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnRobot")
            .field("hardware", &self.hardware)
            .finish_non_exhaustive()
    }
}

impl<H: Hardware, F: FnMut(f64) -> Result<(), String>> SceneWorld for OnRobot<H, F> {
    fn place_obstacles(&mut self, _obstacles: &[Obstacle]) -> JobResult<()> {
        Ok(())
    }

    fn put_mass_kg(&mut self, kg: f64) -> Result<(), String> {
        (self.operator)(kg)
    }

    fn observed(&mut self, _obstacles: &[Obstacle]) -> Option<Observed> {
        None
    }
}

/// Every call of a wrapper goes to its link.
macro_rules! delegate_hardware {
    ($field:ident) => {
        fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), Self::Error> {
            self.$field.set_duties(duties)
        }

        fn set_pump(&mut self, on: bool) -> Result<(), Self::Error> {
            self.$field.set_pump(on)
        }

        fn tare(&mut self) -> Result<(), Self::Error> {
            self.$field.tare()
        }

        fn now_s(&self) -> f64 {
            self.$field.now_s()
        }

        fn wait_until(&mut self, time_s: f64) -> Result<(), Self::Error> {
            self.$field.wait_until(time_s)
        }

        fn has_fan(&self) -> bool {
            self.$field.has_fan()
        }

        fn set_fan(&mut self, duty: f64) -> Result<(), Self::Error> {
            self.$field.set_fan(duty)
        }

        fn outputs_off(&mut self) -> Result<(), Self::Error> {
            self.$field.outputs_off()
        }

        fn wait_watching(
            &mut self,
            time_s: f64,
            watch: &mut dyn FnMut(&Measurement) -> bool,
        ) -> Result<(), Self::Error> {
            self.$field.wait_watching(time_s, watch)
        }
    };
}

impl<H: Hardware, F> Hardware for OnRobot<H, F> {
    type Error = H::Error;

    fn read(&mut self) -> Result<Measurement, H::Error> {
        self.hardware.read()
    }

    delegate_hardware!(hardware);
}

/// A hardware with the simulated plant behind it: the world of a scene task.
pub trait ScenePlant: Hardware {
    /// The simulated plant behind the hardware (never for the controller to read: the task's
    /// world and its scoring only).
    fn plant(&mut self) -> PlantRef<'_>;
}

/// The plant of a [`ScenePlant`]: the hardware itself, or the one behind it, locked while
/// held.
#[derive(Debug)]
pub enum PlantRef<'a> {
    /// The hardware is the plant.
    Direct(&'a mut SimPlant),
    /// The plant behind the hardware, held from the thread that runs it.
    Locked(MutexGuard<'a, SimPlant>),
}

impl std::ops::Deref for PlantRef<'_> {
    type Target = SimPlant;

    fn deref(&self) -> &SimPlant {
        match self {
            PlantRef::Direct(p) => p,
            PlantRef::Locked(p) => p,
        }
    }
}

impl std::ops::DerefMut for PlantRef<'_> {
    fn deref_mut(&mut self) -> &mut SimPlant {
        match self {
            PlantRef::Direct(p) => p,
            PlantRef::Locked(p) => p,
        }
    }
}

impl ScenePlant for SimPlant {
    fn plant(&mut self) -> PlantRef<'_> {
        PlantRef::Direct(self)
    }
}

/// A hardware (the twin's link) with the simulated plant it drives behind it, shared with the
/// thread that runs it. Reads add the plant's tip tracker (its noise and its rate: a reading
/// per read, as the plant's own), as an external tracker beside the robot would: the
/// firmware knows nothing of a tip.
#[derive(Debug)]
pub struct PlantBehind<H> {
    /// The link to the firmware.
    pub hardware: H,
    /// The plant the firmware's pins heat (`smarod_twin::Twin::plant`).
    pub plant: Arc<Mutex<SimPlant>>,
}

impl<H> PlantBehind<H> {
    fn lock(&self) -> MutexGuard<'_, SimPlant> {
        self.plant.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl<H: Hardware> Hardware for PlantBehind<H> {
    type Error = H::Error;

    fn read(&mut self) -> Result<Measurement, H::Error> {
        let mut m = self.hardware.read()?;
        // The plant's own reading draws its tracker's noise; its cells are the firmware's.
        m.tracked_tip_m = Hardware::read(&mut *self.lock())
            .ok()
            .and_then(|p| p.tracked_tip_m);
        Ok(m)
    }

    delegate_hardware!(hardware);
}

impl<H: Hardware> ScenePlant for PlantBehind<H> {
    fn plant(&mut self) -> PlantRef<'_> {
        PlantRef::Locked(self.lock())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use smarod_sim_plant::PlantConfig;

    /// The link's readings keep their own tensions and time; the tip is the plant's tracker's,
    /// where a link without a tracker had none; the world's settings reach the plant behind.
    #[test]
    fn the_plant_behind_adds_its_tracker_and_takes_the_worlds_settings() {
        let mut cold = PlantConfig::default();
        cold.tracker.enabled = false;
        let mut link = SimPlant::new(cold, 3).unwrap();
        link.set_duties([0.4, 0.0, 0.0]).unwrap();
        link.wait_until(5.0).unwrap();
        let alone = link.read().unwrap();
        assert!(alone.tracked_tip_m.is_none());
        let mut bent = SimPlant::new(PlantConfig::default(), 4).unwrap();
        bent.set_duties([0.0, 0.6, 0.0]).unwrap();
        bent.wait_until(20.0).unwrap();
        let true_tip = bent.state().tip_m;
        let mut hw = PlantBehind {
            hardware: link,
            plant: Arc::new(Mutex::new(bent)),
        };
        let m = hw.read().unwrap();
        assert_eq!(m.tensions_n, alone.tensions_n);
        assert_eq!(m.time_s, alone.time_s);
        let tip = m.tracked_tip_m.unwrap();
        let off = (0..3)
            .map(|i| (tip[i] - true_tip[i]).abs())
            .fold(0.0, f64::max);
        // The default tracker's noise is well under a millimetre.
        assert!(off < 1e-3, "{tip:?} against {true_tip:?}");
        // The bend is the plant's, not the link's: spring 2 pulled its tip off the axis.
        assert!(true_tip[0].hypot(true_tip[1]) > 5e-3, "{true_tip:?}");
        hw.plant().set_load_kg(0.01).unwrap();
        assert_eq!(hw.plant.lock().unwrap().state().load_kg, 0.01);
    }
}
