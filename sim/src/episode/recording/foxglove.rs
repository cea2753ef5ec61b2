//! Foxglove message types as JSON (the `json` message encoding) and the JSON Schemas that
//! describe them (schema encoding `jsonschema`). Only the fields bliss writes are in the
//! schemas; the names follow Foxglove's schema reference (docs.foxglove.dev/docs/sdk/schemas).

use serde_json::{json, Value};

/// Foxglove time: seconds and nanoseconds.
pub fn time(t: f64) -> Value {
    let t = t.max(0.0);
    let sec = t.floor();
    json!({"sec": sec as u32, "nsec": ((t - sec) * 1e9).round().min(999_999_999.0) as u32})
}

pub fn vec3(x: f64, y: f64, z: f64) -> Value {
    json!({"x": x, "y": y, "z": z})
}

pub fn quat(x: f64, y: f64, z: f64, w: f64) -> Value {
    json!({"x": x, "y": y, "z": z, "w": w})
}

/// Quaternion of a rotation about z.
pub fn yaw_quat(yaw: f64) -> Value {
    quat(0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos())
}

pub fn pose(position: Value, orientation: Value) -> Value {
    json!({"position": position, "orientation": orientation})
}

pub fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

/// A scene entity with the given primitives (missing kinds are empty lists).
pub fn entity(t: f64, id: &str, primitives: &[(&str, Vec<Value>)]) -> Value {
    let mut e = json!({
        "timestamp": time(t),
        "frame_id": "world",
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": false,
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [], "triangles": [], "texts": [], "models": []
    });
    for (kind, list) in primitives {
        e[*kind] = Value::Array(list.clone());
    }
    e
}

/// Line primitive kinds.
pub const LINE_STRIP: u8 = 0;
pub const LINE_LOOP: u8 = 1;

pub fn line(kind: u8, points: Vec<Value>, thickness: f64, c: Value) -> Value {
    json!({
        "type": kind,
        "pose": pose(vec3(0.0, 0.0, 0.0), quat(0.0, 0.0, 0.0, 1.0)),
        "thickness": thickness,
        "scale_invariant": false,
        "points": points,
        "color": c,
        "colors": [],
        "indices": []
    })
}

/// Log levels.
pub const INFO: u8 = 2;
pub const WARNING: u8 = 3;

pub fn log(t: f64, level: u8, name: &str, message: String) -> Value {
    json!({"timestamp": time(t), "level": level, "message": message, "name": name, "file": "", "line": 0})
}

// ----- JSON Schemas -----

fn defs() -> Value {
    json!({
        "Time": {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
        "Duration": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
        "Vector3": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
        "Quaternion": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}},
        "Pose": {"type": "object", "properties": {"position": {"$ref": "#/$defs/Vector3"}, "orientation": {"$ref": "#/$defs/Quaternion"}}},
        "Color": {"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}}
    })
}

fn schema(title: &str, description: &str, properties: Value) -> String {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "$defs": defs(),
        "properties": properties
    })
    .to_string()
}

pub fn frame_transforms_schema() -> String {
    schema(
        "foxglove.FrameTransforms",
        "An array of FrameTransform messages",
        json!({"transforms": {"type": "array", "items": {"type": "object", "properties": {
            "timestamp": {"$ref": "#/$defs/Time"},
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": {"$ref": "#/$defs/Vector3"},
            "rotation": {"$ref": "#/$defs/Quaternion"}
        }}}}),
    )
}

pub fn pose_in_frame_schema() -> String {
    schema(
        "foxglove.PoseInFrame",
        "A timestamped pose for an object or reference frame in 3D space",
        json!({"timestamp": {"$ref": "#/$defs/Time"}, "frame_id": {"type": "string"}, "pose": {"$ref": "#/$defs/Pose"}}),
    )
}

pub fn log_schema() -> String {
    schema(
        "foxglove.Log",
        "A log message",
        json!({
            "timestamp": {"$ref": "#/$defs/Time"},
            "level": {"type": "integer", "description": "0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},
            "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"}, "line": {"type": "integer"}
        }),
    )
}

pub fn scene_update_schema() -> String {
    let pose_color = |extra: Value| {
        let mut p = json!({"pose": {"$ref": "#/$defs/Pose"}, "color": {"$ref": "#/$defs/Color"}});
        for (k, v) in extra.as_object().unwrap() {
            p[k] = v.clone();
        }
        json!({"type": "array", "items": {"type": "object", "properties": p}})
    };
    let entity = json!({"type": "object", "properties": {
        "timestamp": {"$ref": "#/$defs/Time"},
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": {"$ref": "#/$defs/Duration"},
        "frame_locked": {"type": "boolean"},
        "metadata": {"type": "array", "items": {"type": "object", "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}},
        "arrows": pose_color(json!({"shaft_length": {"type": "number"}, "shaft_diameter": {"type": "number"}, "head_length": {"type": "number"}, "head_diameter": {"type": "number"}})),
        "cubes": pose_color(json!({"size": {"$ref": "#/$defs/Vector3"}})),
        "spheres": pose_color(json!({"size": {"$ref": "#/$defs/Vector3"}})),
        "cylinders": pose_color(json!({"size": {"$ref": "#/$defs/Vector3"}, "bottom_scale": {"type": "number"}, "top_scale": {"type": "number"}})),
        "lines": pose_color(json!({"type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"}, "thickness": {"type": "number"}, "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": {"$ref": "#/$defs/Vector3"}}, "colors": {"type": "array", "items": {"$ref": "#/$defs/Color"}}, "indices": {"type": "array", "items": {"type": "integer"}}})),
        "triangles": pose_color(json!({"points": {"type": "array", "items": {"$ref": "#/$defs/Vector3"}}, "colors": {"type": "array", "items": {"$ref": "#/$defs/Color"}}, "indices": {"type": "array", "items": {"type": "integer"}}})),
        "texts": pose_color(json!({"billboard": {"type": "boolean"}, "font_size": {"type": "number"}, "scale_invariant": {"type": "boolean"}, "text": {"type": "string"}})),
        "models": {"type": "array", "items": {"type": "object"}}
    }});
    schema(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        json!({
            "deletions": {"type": "array", "items": {"type": "object", "properties": {"timestamp": {"$ref": "#/$defs/Time"}, "type": {"type": "integer"}, "id": {"type": "string"}}}},
            "entities": {"type": "array", "items": entity}
        }),
    )
}

/// bliss's own drift channel (plot it in Foxglove's Plot panel).
pub fn drift_schema() -> String {
    schema(
        "bliss.Drift",
        "Estimate-vs-truth error of the head's reference point, m",
        json!({
            "timestamp": {"$ref": "#/$defs/Time"},
            "error": {"type": "number", "description": "‖estimate − truth‖, m"},
            "error_x": {"type": "number"}, "error_y": {"type": "number"},
            "sensor_height": {"type": "number", "description": "scan sensor height above ground, m"}
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_splits_seconds_and_nanoseconds() {
        assert_eq!(time(1.25), json!({"sec": 1, "nsec": 250_000_000}));
        assert_eq!(time(-3.0), json!({"sec": 0, "nsec": 0}));
    }

    #[test]
    fn schemas_are_json_with_foxglove_titles() {
        for (s, title) in [
            (frame_transforms_schema(), "foxglove.FrameTransforms"),
            (scene_update_schema(), "foxglove.SceneUpdate"),
            (pose_in_frame_schema(), "foxglove.PoseInFrame"),
            (log_schema(), "foxglove.Log"),
        ] {
            let v: Value = serde_json::from_str(&s).unwrap();
            assert_eq!(v["title"], title);
        }
    }
}
