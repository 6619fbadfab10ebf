//! JSON Schemas of the channels, one set for the run log and the live view (`smarod-live`). The
//! Foxglove ones describe the fields this log writes, under Foxglove's schema names, which is
//! what Foxglove keys its panels on.

use super::topics;
use serde_json::{Value, json};

fn number() -> Value {
    json!({"type": "number"})
}

fn vec3(description: &str) -> Value {
    json!({"type": "array", "items": number(), "minItems": 3, "maxItems": 3, "description": description})
}

fn object(title: &str, properties: Value, required: &[&str]) -> Value {
    json!({"title": title, "type": "object", "properties": properties, "required": required})
}

fn time_schema() -> Value {
    object(
        "time",
        json!({"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}),
        &["sec", "nsec"],
    )
}

fn xyz_schema() -> Value {
    object(
        "foxglove.Vector3",
        json!({"x": number(), "y": number(), "z": number()}),
        &["x", "y", "z"],
    )
}

fn quaternion_schema() -> Value {
    object(
        "foxglove.Quaternion",
        json!({"x": number(), "y": number(), "z": number(), "w": number()}),
        &["x", "y", "z", "w"],
    )
}

fn color_schema() -> Value {
    object(
        "foxglove.Color",
        json!({"r": number(), "g": number(), "b": number(), "a": number()}),
        &["r", "g", "b", "a"],
    )
}

fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        json!({"position": xyz_schema(), "orientation": quaternion_schema()}),
        &["position", "orientation"],
    )
}

/// The schema name and JSON Schema of a topic's messages (`topics::*`; a path topic otherwise).
pub fn schema(topic: &str) -> (&'static str, Value) {
    let time_s =
        json!({"type": "number", "description": "plant time since the start of the run, s"});
    match topic {
        topics::DESIRED_TENSIONS => (
            "smarod.Tensions",
            object(
                "smarod.Tensions",
                json!({"time_s": time_s, "tension_n": vec3("tensions of springs 1, 2, 3, N")}),
                &["time_s", "tension_n"],
            ),
        ),
        topics::MEASURED_TENSIONS => (
            "smarod.MeasuredTensions",
            object(
                "smarod.MeasuredTensions",
                json!({"time_s": time_s, "tension_n": vec3("load-cell tensions of springs 1, 2, 3, N"),
                       "status": {"type": "integer", "minimum": 0, "description": "status flag bits"}}),
                &["time_s", "tension_n", "status"],
            ),
        ),
        topics::DUTIES => (
            "smarod.Duties",
            object(
                "smarod.Duties",
                json!({"time_s": time_s, "duty": vec3("PWM duties of springs 1, 2, 3, in [0, 1]"),
                       "fan": {"type": "number", "description": "PWM duty of the fan, in [0, 1] (only with a fan)"}}),
                &["time_s", "duty"],
            ),
        ),
        topics::REFERENCE_TIP | topics::ESTIMATED_TIP | topics::TRUE_TIP => (
            "smarod.Tip",
            object(
                "smarod.Tip",
                json!({"time_s": time_s, "position_m": vec3("tip position in the base frame, m"),
                       "error_m": {"type": "number", "description": "distance to the reference tip, m"},
                       "label": {"type": "string", "description": "letter of the drawing"},
                       "lead_in": {"type": "boolean", "description": "reference held at the first point, not counted in the metrics"}}),
                &["time_s", "position_m"],
            ),
        ),
        topics::TIP_SIGMA => (
            "smarod.TipSigma",
            object(
                "smarod.TipSigma",
                json!({"time_s": time_s, "sigma_m": {"type": "number", "description": "1σ of the estimated tip, m (with the scale)"},
                       "bound_scale": {"type": "number", "description": "scale a tracker's check put on σ (1: unchecked)"}}),
                &["time_s", "sigma_m"],
            ),
        ),
        topics::LOAD | topics::TRUE_LOAD => (
            "smarod.Load",
            object(
                "smarod.Load",
                json!({"time_s": time_s, "load_kg": {"type": "number", "description": "carried mass, kg"},
                       "sigma_kg": {"type": "number", "description": "1σ of an online estimate, kg"}}),
                &["time_s", "load_kg"],
            ),
        ),
        topics::UNREACHABLE => (
            "smarod.Unreachable",
            object(
                "smarod.Unreachable",
                json!({"start_s": {"type": "number", "description": "first cycle out of reach, s"},
                       "end_s": {"type": "number", "description": "last cycle out of reach, s"},
                       "load_kg": {"type": "number", "description": "largest load the loop used in it, kg"},
                       "reference_m": {"type": "array", "items": number(), "minItems": 2, "maxItems": 2, "description": "reference XY farthest from its stand-in, m"},
                       "tracked_m": {"type": "array", "items": number(), "minItems": 2, "maxItems": 2, "description": "its stand-in, the reachable XY tracked, m"},
                       "shortfall_m": {"type": "number", "description": "their distance, m"},
                       "tension_limited": {"type": "boolean", "description": "a tension limit, not the rod's length, bounded it"}}),
                &[
                    "start_s",
                    "end_s",
                    "load_kg",
                    "reference_m",
                    "tracked_m",
                    "shortfall_m",
                    "tension_limited",
                ],
            ),
        ),
        topics::BACKBONE => scene_update_schema(false),
        topics::SCENE => scene_update_schema(true),
        topics::CLEARANCE => (
            "smarod.Clearance",
            object(
                "smarod.Clearance",
                json!({"time_s": time_s,
                       "clearance_m": {"type": "number", "description": "estimated body (backbone inflated by the disks, and the carried ball) to the nearest obstacle, m; negative: overlapping"},
                       "obstacle": {"type": "string", "description": "that obstacle's name"}}),
                &["time_s", "clearance_m", "obstacle"],
            ),
        ),
        topics::TF => (
            "foxglove.FrameTransform",
            object(
                "foxglove.FrameTransform",
                json!({"timestamp": time_schema(), "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": xyz_schema(),
                       "rotation": quaternion_schema()}),
                &[
                    "timestamp",
                    "parent_frame_id",
                    "child_frame_id",
                    "translation",
                    "rotation",
                ],
            ),
        ),
        topics::FAULTS => (
            "smarod.Fault",
            object(
                "smarod.Fault",
                json!({"time_s": time_s,
                       "kind": {"type": "string", "description": "sensor-fault, watchdog-trip, heat-limit, over-tension, negative-tension, cell-frozen, slack-tendon, no-heat-response, link-lost, plant-failure"},
                       "spring": {"type": ["integer", "null"], "description": "spring or cell 1-3"},
                       "at_s": {"type": ["number", "null"], "description": "onset, s, where known"},
                       "detected_at_s": {"type": "number", "description": "when it was seen, s"},
                       "outputs_off_at_s": {"type": ["number", "null"], "description": "when every output was off, s"},
                       "action": {"type": "string"},
                       "detail": {"type": "string"}}),
                &["time_s", "kind", "detected_at_s", "action", "detail"],
            ),
        ),
        _ => (
            "foxglove.PosesInFrame",
            object(
                "foxglove.PosesInFrame",
                json!({"timestamp": time_schema(), "frame_id": {"type": "string"},
                       "poses": {"type": "array", "items": pose_schema()}}),
                &["timestamp", "frame_id", "poses"],
            ),
        ),
    }
}

/// `foxglove.SceneUpdate`: the backbone's (a line strip and a sphere) or, with `solids`, the
/// world's as well (cubes and cylinders).
fn scene_update_schema(solids: bool) -> (&'static str, Value) {
    let line = object(
        "foxglove.LinePrimitive",
        json!({"type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
               "pose": pose_schema(), "thickness": number(), "scale_invariant": {"type": "boolean"},
               "points": {"type": "array", "items": xyz_schema()}, "color": color_schema(),
               "colors": {"type": "array", "items": color_schema()},
               "indices": {"type": "array", "items": {"type": "integer"}}}),
        &[
            "type",
            "pose",
            "thickness",
            "scale_invariant",
            "points",
            "color",
            "colors",
            "indices",
        ],
    );
    let sphere = object(
        "foxglove.SpherePrimitive",
        json!({"pose": pose_schema(), "size": xyz_schema(), "color": color_schema()}),
        &["pose", "size", "color"],
    );
    let mut properties = json!({"timestamp": time_schema(), "frame_id": {"type": "string"}, "id": {"type": "string"},
           "lifetime": time_schema(), "frame_locked": {"type": "boolean"},
           "metadata": {"type": "array"}, "arrows": {"type": "array"}, "cubes": {"type": "array"},
           "spheres": {"type": "array", "items": sphere}, "cylinders": {"type": "array"},
           "lines": {"type": "array", "items": line}, "triangles": {"type": "array"},
           "texts": {"type": "array"}, "models": {"type": "array"}});
    if solids {
        let cube = object(
            "foxglove.CubePrimitive",
            json!({"pose": pose_schema(), "size": xyz_schema(), "color": color_schema()}),
            &["pose", "size", "color"],
        );
        let cylinder = object(
            "foxglove.CylinderPrimitive",
            json!({"pose": pose_schema(), "size": xyz_schema(), "bottom_scale": number(),
                   "top_scale": number(), "color": color_schema()}),
            &["pose", "size", "bottom_scale", "top_scale", "color"],
        );
        properties["cubes"] = json!({"type": "array", "items": cube});
        properties["cylinders"] = json!({"type": "array", "items": cylinder});
    }
    let required: &[&str] = if solids {
        &["timestamp", "frame_id", "id"]
    } else {
        &["timestamp", "frame_id", "id", "lines"]
    };
    let entity = object("foxglove.SceneEntity", properties, required);
    (
        "foxglove.SceneUpdate",
        object(
            "foxglove.SceneUpdate",
            json!({"deletions": {"type": "array"}, "entities": {"type": "array", "items": entity}}),
            &["deletions", "entities"],
        ),
    )
}
