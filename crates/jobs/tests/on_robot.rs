//! `task pick-and-place` on the robot (`smarod_jobs::OnRobot`), run on the simulated plant seen
//! as the robot is: no tip tracker, nobody measuring the body, the obstacles in the room from
//! the start, an operator's hands for the masses. The scene's robot has a robot file, so the
//! task runs the shakedown instead of identifying it; the place it reports is the model's
//! estimate from the tensions, checked here against where the plant's tip really was.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::{Arc, Mutex, MutexGuard};

use smarod_controller::{Hardware, Measurement};
use smarod_cosserat::Robot;
use smarod_estimation::RobotFile;
use smarod_jobs::scene::Scene;
use smarod_jobs::{OnRobot, PickWeighing, PlaceOptions, PlaceTask, plant_obstacles};
use smarod_sim_plant::{PlantError, SimPlant};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// The plant as the robot's link shows it: tensions and flags, no tracked tip.
struct Blind(Arc<Mutex<SimPlant>>);

impl Blind {
    fn lock(&self) -> MutexGuard<'_, SimPlant> {
        self.0.lock().unwrap()
    }
}

impl Hardware for Blind {
    type Error = PlantError;

    fn read(&mut self) -> Result<Measurement, PlantError> {
        let mut m = self.lock().read()?;
        m.tracked_tip_m = None;
        Ok(m)
    }

    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), PlantError> {
        self.lock().set_duties(duties)
    }

    fn set_pump(&mut self, on: bool) -> Result<(), PlantError> {
        self.lock().set_pump(on)
    }

    fn tare(&mut self) -> Result<(), PlantError> {
        self.lock().tare()
    }

    fn now_s(&self) -> f64 {
        self.lock().now_s()
    }

    fn wait_until(&mut self, time_s: f64) -> Result<(), PlantError> {
        self.lock().wait_until(time_s)
    }

    fn wait_watching(
        &mut self,
        time_s: f64,
        watch: &mut dyn FnMut(&Measurement) -> bool,
    ) -> Result<(), PlantError> {
        self.lock().wait_watching(time_s, watch)
    }
}

#[test]
fn on_the_robot_the_task_places_by_the_models_estimate_with_the_operators_masses() {
    let dir = tempfile::tempdir().unwrap();
    // A robot file: the nominal robot (the task does not identify a robot that has one).
    let file = dir.path().join("robot.toml");
    std::fs::write(
        &file,
        RobotFile::from_robot(&Robot::paper(), None).to_toml(),
    )
    .unwrap();
    let text = std::fs::read_to_string(format!("{ROOT}/docs/scenes/fig11a.toml")).unwrap();
    let text = text.replacen(
        "simulator = { seed = 0 }",
        &format!(
            "simulator = {{ seed = 0 }}\nrobot_file = {:?}",
            file.display()
        ),
        1,
    );
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let scene = Scene::load(&path).unwrap();
    let options = PlaceOptions {
        weighing: PickWeighing {
            scale: None,
            warm_up_s: 60.0,
        },
        ..PlaceOptions::default()
    };
    let task = PlaceTask::check(&scene, &options).unwrap();
    // The room: its obstacles are there from the start.
    let mut plant = task.plant().unwrap();
    plant
        .set_obstacles(plant_obstacles(&scene.obstacles_in_base(0).unwrap()))
        .unwrap();
    let plant = Arc::new(Mutex::new(plant));
    let hands = plant.clone();
    let mut asked = Vec::new();
    let mut robot = OnRobot {
        hardware: Blind(plant.clone()),
        operator: |kg: f64| {
            asked.push(kg);
            hands
                .lock()
                .unwrap()
                .set_load_kg(kg)
                .map_err(|e| e.to_string())
        },
    };
    let out = task.run(&mut robot, &mut Default::default()).unwrap();
    drop(robot);
    let p = plant.lock().unwrap();
    let phases: Vec<&str> = out.phases.iter().map(|p| p.name).collect();
    assert_eq!(
        phases,
        [
            "check",
            "shakedown",
            "rest",
            "approach",
            "rest",
            "grip_and_weigh",
            "plan",
            "carry"
        ]
    );
    // The operator put the weighing's masses on and took them off: the 100 g first loading,
    // then each calibration mass twice (5 ... 100 g, then back down), each followed by a 0;
    // never a 0 for the ball, which the pump holds and lets go.
    let scale_g = [5.0, 10.0, 20.0, 35.0, 50.0, 70.0, 100.0];
    let mut expected = vec![0.1, 0.0];
    for pass in 0..2 {
        let mut masses = scale_g.to_vec();
        if pass == 1 {
            masses.reverse();
        }
        for g in masses {
            // Each grasp: on for the conditioning, off, on for the record, off.
            expected.extend([g * 1e-3, 0.0, g * 1e-3, 0.0]);
        }
    }
    assert_eq!(asked.len(), expected.len(), "{asked:?}");
    for (a, e) in asked.iter().zip(&expected) {
        assert!((a - e).abs() < 1e-12, "{asked:?}");
    }
    // Nobody measured the body: no clearance, no collision known, no plant record.
    assert!(!out.observed);
    assert_eq!(out.min_clearance_mm, None);
    assert!(out.collisions.is_empty());
    assert_eq!(out.plant_rod, None);
    assert_eq!(out.json()["observed"], false);
    // The place is the model's estimate: within 5 mm of where the plant's tip was (the
    // nominal robot, not identified), and the ball weighed within ±5 g from the tensions.
    let true_mm = scene.to_world_mm(0, p.state().tip_m);
    let off_mm = (out.placed_at_mm[0] - true_mm[0]).hypot(out.placed_at_mm[1] - true_mm[1]);
    assert!(
        off_mm <= 5.0,
        "{off_mm} mm: {:?} {true_mm:?}",
        out.placed_at_mm
    );
    assert!((out.weighed_g - 10.0).abs() <= 5.0, "{}", out.weighed_g);
    // And the ball really was let go within the task's 5 mm of the target (seed 0: the
    // estimate said 0.31 mm, the plant's tip was 2.10 mm from it, 2.23 mm from the estimate;
    // 10.21 g weighed).
    let true_error_mm = (true_mm[0] - out.target_mm[0]).hypot(true_mm[1] - out.target_mm[1]);
    assert!(true_error_mm <= 5.0, "{true_error_mm} mm");
    assert!(out.placed_error_mm <= 5.0, "{}", out.placed_error_mm);
    // The room's plant saw the body (seed 0: at least 5.29 mm from every obstacle, the
    // shakedown's unplanned bends among the walls included): no contact.
    assert!(p.collisions().is_empty(), "{:?}", p.collisions());
}
