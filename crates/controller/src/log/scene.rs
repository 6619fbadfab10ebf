//! A task's world in the run log: the obstacles, objects and targets as one Foxglove scene
//! (`/scene/world`, written once), and the estimated body's clearance to them over time
//! (`/body/clearance`, with every backbone). A run without a scene has neither channel, so its
//! log is what it was before scenes existed.

use super::BASE_FRAME;
use crate::plan::{BodyModel, Obstacle, Shape};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// What a task puts in its run log besides the robot: the world, in the robot's base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LogScene {
    /// The obstacles (shown grey; the clearance is measured to them).
    pub obstacles: Vec<Obstacle>,
    /// The body the clearance inflates the estimated backbone by (the plans' own).
    pub body: BodyModel,
    /// The rod's length, m (the backbone's arc length).
    pub length_m: f64,
    /// Objects and targets, shown as balls.
    pub markers: Vec<SceneMarker>,
}

/// A ball in the scene: an object where it lies, or a target where one must end.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMarker {
    /// Its name (the entity's id).
    pub name: String,
    /// A target (green) rather than an object (orange).
    pub target: bool,
    /// Centre, base frame, m.
    pub centre_m: [f64; 3],
    /// Radius, m.
    pub radius_m: f64,
}

/// One `/body/clearance` message: the estimated body's smallest clearance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClearanceMsg {
    /// Plant time since the start of the run, s.
    pub time_s: f64,
    /// Clearance of the backbone inflated by the disks (and the carried ball) to the nearest
    /// obstacle, m (negative: overlapping).
    pub clearance_m: f64,
    /// That obstacle's name.
    pub obstacle: String,
}

impl LogScene {
    /// The estimated body's clearance at `time_s` (`None` without obstacles).
    pub fn clearance(&self, time_s: f64, backbone_m: &[[f64; 3]]) -> Option<ClearanceMsg> {
        let c = crate::plan::backbone_clearance(
            backbone_m,
            self.length_m,
            &self.obstacles,
            &self.body,
            None,
        );
        let o = self.obstacles.get(c.obstacle?)?;
        Some(ClearanceMsg {
            time_s,
            clearance_m: c.clearance_m,
            obstacle: o.name.clone(),
        })
    }

    /// The `foxglove.SceneUpdate` of the world, stamped `stamp`.
    pub(super) fn scene_update(&self, stamp: &Value) -> Value {
        let grey = json!({"r": 0.55, "g": 0.55, "b": 0.6, "a": 0.5});
        let entity = |id: &str, cubes: Vec<Value>, cylinders: Vec<Value>, spheres: Vec<Value>| {
            json!({
                "timestamp": stamp, "frame_id": BASE_FRAME, "id": id,
                "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
                "arrows": [], "cubes": cubes, "cylinders": cylinders, "spheres": spheres,
                "lines": [], "triangles": [], "texts": [], "models": [],
            })
        };
        let mut entities = Vec::new();
        for o in &self.obstacles {
            let id = format!("obstacle/{}", o.name);
            entities.push(match o.shape {
                Shape::Box { min_m, max_m } => {
                    let centre = std::array::from_fn(|i| 0.5 * (min_m[i] + max_m[i]));
                    let size = std::array::from_fn(|i| max_m[i] - min_m[i]);
                    entity(
                        &id,
                        vec![cube(centre, [0.0, 0.0, 1.0], size, &grey)],
                        vec![],
                        vec![],
                    )
                }
                Shape::Cylinder { a_m, b_m, radius_m } => {
                    let axis = std::array::from_fn(|i| b_m[i] - a_m[i]);
                    let centre = std::array::from_fn(|i| 0.5 * (a_m[i] + b_m[i]));
                    let d = 2.0 * radius_m;
                    let c = json!({
                        "pose": pose(centre, axis),
                        "size": xyz([d, d, norm(axis)]),
                        "bottom_scale": 1.0, "top_scale": 1.0, "color": grey,
                    });
                    entity(&id, vec![], vec![c], vec![])
                }
                Shape::HalfSpace { point_m, normal } => {
                    // A plate 0.4 m square, 2 mm thick, its free face on the plane.
                    let n = norm(normal);
                    let centre = std::array::from_fn(|i| point_m[i] - 1e-3 * normal[i] / n);
                    entity(
                        &id,
                        vec![cube(centre, normal, [0.4, 0.4, 2e-3], &grey)],
                        vec![],
                        vec![],
                    )
                }
            });
        }
        for m in &self.markers {
            let color = if m.target {
                json!({"r": 0.2, "g": 0.75, "b": 0.3, "a": 0.8})
            } else {
                json!({"r": 0.95, "g": 0.55, "b": 0.1, "a": 1.0})
            };
            let d = 2.0 * m.radius_m;
            let sphere = json!({
                "pose": pose(m.centre_m, [0.0, 0.0, 1.0]),
                "size": xyz([d, d, d]),
                "color": color,
            });
            let kind = if m.target { "target" } else { "object" };
            entities.push(entity(
                &format!("{kind}/{}", m.name),
                vec![],
                vec![],
                vec![sphere],
            ));
        }
        json!({"deletions": [], "entities": entities})
    }
}

fn xyz(v: [f64; 3]) -> Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A pose at `position` whose +Z points along `axis` (the shortest turn from +Z).
fn pose(position: [f64; 3], axis: [f64; 3]) -> Value {
    let n = norm(axis);
    let [x, y, z] = if n > 0.0 {
        [axis[0] / n, axis[1] / n, axis[2] / n]
    } else {
        [0.0, 0.0, 1.0]
    };
    // The turn from (0, 0, 1) to (x, y, z): about (−y, x, 0) by acos(z); half-angle form.
    let q = if z < -1.0 + 1e-12 {
        [1.0, 0.0, 0.0, 0.0]
    } else {
        let w = (0.5 * (1.0 + z)).sqrt();
        let s = 0.5 / w;
        [-y * s, x * s, 0.0, w]
    };
    json!({
        "position": xyz(position),
        "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
    })
}

fn cube(centre: [f64; 3], axis: [f64; 3], size: [f64; 3], color: &Value) -> Value {
    json!({"pose": pose(centre, axis), "size": xyz(size), "color": color})
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    /// The turn takes +Z onto the axis (checked by rotating (0, 0, 1) with the quaternion).
    #[test]
    fn a_pose_turns_z_onto_its_axis() {
        for axis in [
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
            [0.0, -2.0, 0.0],
            [1.0, 1.0, -1.0],
            [0.0, 0.0, -3.0],
        ] {
            let p = pose([0.0; 3], axis);
            let o = &p["orientation"];
            let (qx, qy, qz, qw) = (
                o["x"].as_f64().unwrap(),
                o["y"].as_f64().unwrap(),
                o["z"].as_f64().unwrap(),
                o["w"].as_f64().unwrap(),
            );
            // R(q)·(0, 0, 1): the third column of the rotation matrix.
            let z = [
                2.0 * (qx * qz + qw * qy),
                2.0 * (qy * qz - qw * qx),
                1.0 - 2.0 * (qx * qx + qy * qy),
            ];
            let n = norm(axis);
            for i in 0..3 {
                assert!((z[i] - axis[i] / n).abs() < 1e-12, "{axis:?}: {z:?}");
            }
        }
    }

    /// The clearance is the plan's body clearance, named by its obstacle; none without any.
    #[test]
    fn the_clearance_names_the_nearest_obstacle() {
        let backbone: Vec<[f64; 3]> = (0..=10).map(|i| [0.0, 0.0, 0.01 * f64::from(i)]).collect();
        let mut scene = LogScene {
            obstacles: vec![
                Obstacle::cuboid("far", [0.1, -0.01, 0.0], [0.12, 0.01, 0.1]),
                Obstacle::cuboid("near", [0.03, -0.01, 0.0], [0.04, 0.01, 0.1]),
            ],
            body: BodyModel::new(0.01, 0.0),
            length_m: 0.1,
            markers: vec![],
        };
        let c = scene.clearance(2.0, &backbone).unwrap();
        assert_eq!(c.obstacle, "near");
        assert!((c.clearance_m - 0.02).abs() < 1e-9, "{c:?}");
        assert_eq!(c.time_s, 2.0);
        scene.obstacles.clear();
        assert!(scene.clearance(2.0, &backbone).is_none());
    }
}
