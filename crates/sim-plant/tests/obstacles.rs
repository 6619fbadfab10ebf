//! The plant's own body check (issue #22): its true disk rod's clearance against obstacles
//! every step, a penetration recorded as a collision with time and place, and nothing changed
//! for a plant without obstacles.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_hal::Hardware;
use smarod_sim_plant::{ObstacleShape, PlantConfig, PlantObstacle, SimPlant};

/// A block 15 mm beside the straight rod on tendon 1's side (+X), from 50 mm below the base.
fn block() -> PlantObstacle {
    PlantObstacle {
        name: "block".into(),
        shape: ObstacleShape::Box {
            min_m: [0.015, -0.05, 0.05],
            max_m: [0.030, 0.05, 0.2],
        },
    }
}

#[test]
fn the_straight_rod_keeps_its_distance_and_a_bend_into_a_block_is_a_collision() {
    let mut plant = SimPlant::new(PlantConfig::default(), 0).unwrap();
    plant.set_obstacles(vec![block()]).unwrap();
    // At rest the hanging rod is straight: 15 mm to the block less the 10 mm disks.
    let c = plant.min_body_clearance().unwrap();
    assert!((c.clearance_m - 0.005).abs() < 2e-4, "{c:?}");
    assert!(plant.collisions().is_empty());
    // Heat spring 1: the rod bends toward +X, into the block (no contact mechanics: it goes on).
    plant.set_duties([0.8, 0.0, 0.0]).unwrap();
    plant.wait_until(20.0).unwrap();
    let tip = plant.state().tip_m;
    assert!(tip[0] > 0.02, "{tip:?}");
    let hits = plant.collisions();
    assert_eq!(hits.len(), 1, "{hits:?}");
    let hit = &hits[0];
    assert_eq!(hit.name, "block");
    assert!(
        hit.from_s > 0.0 && hit.from_s <= hit.until_s && hit.until_s <= 20.0 + 1e-9,
        "{hit:?}"
    );
    assert!(hit.depth_m > 0.0 && hit.point_m[0] > 0.0, "{hit:?}");
    let s = plant.state();
    assert_eq!(s.collisions, 1);
    assert!(s.min_body_clearance.unwrap().clearance_m < 0.0);
    // Cooled back the rod leaves the block: the episode ends, the record stays.
    plant.set_duties([0.0; 3]).unwrap();
    plant.wait_until(120.0).unwrap();
    assert!(plant.state().body_clearance.unwrap().clearance_m > 0.0);
    assert_eq!(plant.collisions().len(), 1);
    assert!(plant.collisions()[0].until_s < 120.0);
}

#[test]
fn a_plant_without_obstacles_reports_nothing_new_and_steps_the_same() {
    let mut a = SimPlant::new(PlantConfig::default(), 3).unwrap();
    let mut b = SimPlant::new(PlantConfig::default(), 3).unwrap();
    b.set_obstacles(vec![block()]).unwrap();
    for p in [&mut a, &mut b] {
        p.set_duties([0.5, 0.2, 0.0]).unwrap();
        p.wait_until(10.0).unwrap();
    }
    // The check only watches: the same tensions and tip with and without the block.
    assert_eq!(a.read().unwrap().tensions_n, b.read().unwrap().tensions_n);
    assert_eq!(a.state().tip_m, b.state().tip_m);
    let json = serde_json::to_string(&a.state()).unwrap();
    assert!(
        !json.contains("clearance") && !json.contains("collisions"),
        "{json}"
    );
    assert!(a.min_body_clearance().is_none() && a.collisions().is_empty());
    let json = serde_json::to_string(&b.state()).unwrap();
    assert!(json.contains("min_body_clearance"), "{json}");
    // An unusable obstacle is refused, naming the rule.
    let bad = PlantObstacle {
        name: "flat".into(),
        shape: ObstacleShape::Box {
            min_m: [0.0; 3],
            max_m: [0.01, 0.0, 0.01],
        },
    };
    let e = a.set_obstacles(vec![bad]).unwrap_err().to_string();
    assert!(e.contains("max_m must exceed min_m"), "{e}");
}

/// The gripped ball is part of the plant's body: a floor 15 mm below the hanging rod's tip
/// leaves its 10 mm tip disk 5 mm; the pump on an 8 mm ball (its bottom 16 mm below the tip)
/// puts it 1 mm into the floor, a collision; the pump off, the ball is gone from the body.
#[test]
fn a_gripped_ball_under_the_cup_is_part_of_the_body() {
    let mut plant = SimPlant::new(PlantConfig::default(), 0).unwrap();
    plant.set_pump_object_kg(0.0).unwrap();
    plant.set_pump_object_radius_m(0.008).unwrap();
    let floor = PlantObstacle {
        name: "floor".into(),
        shape: ObstacleShape::HalfSpace {
            point_m: [0.0, 0.0, 0.135],
            normal: [0.0, 0.0, -1.0],
        },
    };
    plant.set_obstacles(vec![floor]).unwrap();
    let c = plant.min_body_clearance().unwrap();
    assert!((c.clearance_m - 0.005).abs() < 2e-4, "{c:?}");
    // The pump on with nothing under it (0 kg): no ball.
    plant.set_pump(true).unwrap();
    plant.wait_until(0.5).unwrap();
    assert!(plant.collisions().is_empty());
    // A 10 g ball gripped: it hangs 16 mm below the tip (the rod sags a little under it too).
    plant.set_pump_object_kg(0.010).unwrap();
    plant.wait_until(1.0).unwrap();
    let now = plant.state().body_clearance.unwrap();
    assert!(
        now.clearance_m < -0.0008 && now.clearance_m > -0.0015,
        "{now:?}"
    );
    assert_eq!(plant.collisions().len(), 1);
    plant.set_pump(false).unwrap();
    plant.wait_until(1.5).unwrap();
    assert!(plant.state().body_clearance.unwrap().clearance_m > 0.004);
    assert!(plant.set_pump_object_radius_m(f64::NAN).is_err());
}
