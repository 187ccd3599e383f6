//! The JSON schemas (encoding `jsonschema`) registered for each topic.
//!
//! The rispa schemas are ours (JSON Schema draft 2020-12). The Foxglove ones
//! have the shape of Foxglove's published `foxglove.SceneUpdate` and
//! `foxglove.Log` JSON schemas: the same properties, types, enumerations and
//! bounds (the field lists are transcribed; the descriptions are ours).

use serde_json::{json, Value};

use crate::messages::Topic;

/// The JSON Schema dialect of the rispa schemas.
const DRAFT_2020_12: &str = "https://json-schema.org/draft/2020-12/schema";

/// The schema of `topic` as a JSON value.
pub fn schema(topic: Topic) -> Value {
    match topic {
        Topic::Reference => reference(),
        Topic::Command => command(),
        Topic::State | Topic::Truth => state(),
        Topic::Sensors => sensors(),
        Topic::Scene => scene_update(),
        Topic::Log => log(),
    }
}

/// The schema of `topic` as the bytes stored in the file's schema record.
pub fn schema_bytes(topic: Topic) -> Vec<u8> {
    // Serializing a `Value` cannot fail: its keys are strings and it holds no
    // non-finite numbers.
    serde_json::to_vec(&schema(topic)).unwrap_or_default()
}

fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

fn boolean(description: &str) -> Value {
    json!({"type": "boolean", "description": description})
}

fn string(description: &str) -> Value {
    json!({"type": "string", "description": description})
}

fn array(items: Value, description: &str) -> Value {
    json!({"type": "array", "items": items, "description": description})
}

fn per_spa_numbers(description: &str) -> Value {
    array(json!({"type": "number"}), description)
}

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
        },
        "description": description
    })
}

fn duration(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
        },
        "description": description
    })
}

fn xyz(title: &str, description: &str, what: &str) -> Value {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": {
            "x": number(&format!("x {what}")),
            "y": number(&format!("y {what}")),
            "z": number(&format!("z {what}"))
        }
    })
}

fn vector3(description: &str) -> Value {
    xyz("foxglove.Vector3", description, "component")
}

fn point3(description: &str) -> Value {
    xyz("foxglove.Point3", description, "coordinate")
}

fn quaternion() -> Value {
    json!({
        "title": "foxglove.Quaternion",
        "description": "Orientation as a unit quaternion",
        "type": "object",
        "properties": {
            "x": number("x of the vector part"),
            "y": number("y of the vector part"),
            "z": number("z of the vector part"),
            "w": number("scalar part")
        }
    })
}

fn pose(description: &str) -> Value {
    json!({
        "title": "foxglove.Pose",
        "description": description,
        "type": "object",
        "properties": {
            "position": vector3("Position (m)"),
            "orientation": quaternion()
        }
    })
}

fn color(description: &str) -> Value {
    json!({
        "title": "foxglove.Color",
        "description": description,
        "type": "object",
        "properties": {
            "r": number("Red, 0 to 1"),
            "g": number("Green, 0 to 1"),
            "b": number("Blue, 0 to 1"),
            "a": number("Opacity, 0 to 1")
        }
    })
}

fn indices() -> Value {
    array(
        json!({"type": "integer", "minimum": 0}),
        "Indices into points and colors; empty means all points in order",
    )
}

fn enumeration(title: &str, description: &str, cases: &[(&str, u8, &str)]) -> Value {
    let one_of: Vec<Value> = cases
        .iter()
        .map(|(name, value, text)| json!({"title": name, "const": value, "description": text}))
        .collect();
    json!({"title": title, "description": description, "oneOf": one_of})
}

fn object(title: &str, description: &str, properties: Value) -> Value {
    json!({"title": title, "description": description, "type": "object", "properties": properties})
}

fn arrow() -> Value {
    object(
        "foxglove.ArrowPrimitive",
        "An arrow",
        json!({
            "pose": pose("Tail position; identity orientation points along +x"),
            "shaft_length": number("Shaft length (m)"),
            "shaft_diameter": number("Shaft diameter (m)"),
            "head_length": number("Head length (m)"),
            "head_diameter": number("Head diameter (m)"),
            "color": color("Colour of the arrow")
        }),
    )
}

fn cube() -> Value {
    object(
        "foxglove.CubePrimitive",
        "A box",
        json!({
            "pose": pose("Centre and orientation"),
            "size": vector3("Edge lengths (m)"),
            "color": color("Colour of the box")
        }),
    )
}

fn sphere() -> Value {
    object(
        "foxglove.SpherePrimitive",
        "A sphere or ellipsoid",
        json!({
            "pose": pose("Centre and orientation"),
            "size": vector3("Diameter along each axis (m)"),
            "color": color("Colour of the sphere")
        }),
    )
}

fn cylinder() -> Value {
    object(
        "foxglove.CylinderPrimitive",
        "A cylinder or truncated cone",
        json!({
            "pose": pose("Centre and orientation; the flat faces are normal to z"),
            "size": vector3("Bounding box (m)"),
            "bottom_scale": number("Bottom face diameter over the bounding box's, 0 to 1"),
            "top_scale": number("Top face diameter over the bounding box's, 0 to 1"),
            "color": color("Colour of the cylinder")
        }),
    )
}

fn line() -> Value {
    object(
        "foxglove.LinePrimitive",
        "Points joined by lines",
        json!({
            "type": enumeration(
                "foxglove.LineType",
                "How the points are joined",
                &[
                    ("LINE_STRIP", 0, "Connected segments 0-1, 1-2, ..."),
                    ("LINE_LOOP", 1, "Closed polygon 0-1, ..., (n-1)-0"),
                    ("LINE_LIST", 2, "Separate segments 0-1, 2-3, ..."),
                ],
            ),
            "pose": pose("Origin of the points"),
            "thickness": number("Line thickness"),
            "scale_invariant": boolean("Thickness in screen pixels (true) or metres (false)"),
            "points": array(point3("A point (m)"), "Points along the line"),
            "color": color("Colour of the whole line, when colors is empty"),
            "colors": array(color("A colour"), "Per-point colours"),
            "indices": indices()
        }),
    )
}

fn triangles() -> Value {
    object(
        "foxglove.TriangleListPrimitive",
        "Triangles, three points each",
        json!({
            "pose": pose("Origin of the points"),
            "points": array(point3("A vertex (m)"), "Vertices, three per triangle"),
            "color": color("Colour of the whole surface, when colors is empty"),
            "colors": array(color("A colour"), "Per-vertex colours"),
            "indices": indices()
        }),
    )
}

fn text() -> Value {
    object(
        "foxglove.TextPrimitive",
        "A text label",
        json!({
            "pose": pose("Centre of the text box and its orientation"),
            "billboard": boolean("Always face the camera"),
            "font_size": number("Height of one line of text"),
            "scale_invariant": boolean("Font size in screen pixels (true) or metres (false)"),
            "color": color("Colour of the text"),
            "text": string("Text")
        }),
    )
}

fn model() -> Value {
    object(
        "foxglove.ModelPrimitive",
        "A 3D model from a URL or embedded data",
        json!({
            "pose": pose("Origin of the model"),
            "scale": vector3("Scale factor along each axis"),
            "color": color("Colour used when override_color is true"),
            "override_color": boolean("Use color instead of the model's materials"),
            "url": string("URL of the model file"),
            "media_type": string("Media type of data, e.g. model/gltf-binary"),
            "data": {"type": "string", "contentEncoding": "base64", "description": "Embedded model"}
        }),
    )
}

fn scene_entity() -> Value {
    object(
        "foxglove.SceneEntity",
        "A visual element of the scene, made of primitives in one frame",
        json!({
            "timestamp": time("Timestamp of the entity"),
            "frame_id": string("Frame of reference"),
            "id": string("Identifier; a later entity with the same id replaces this one"),
            "lifetime": duration("Time after which the entity disappears; zero means until replaced"),
            "frame_locked": boolean("Follow frame_id as it moves (true) or stay in the fixed frame (false)"),
            "metadata": array(
                object(
                    "foxglove.KeyValuePair",
                    "A key and its value",
                    json!({"key": string("Key"), "value": string("Value")}),
                ),
                "Extra key/value pairs, unique keys",
            ),
            "arrows": array(arrow(), "Arrow primitives"),
            "cubes": array(cube(), "Cube primitives"),
            "spheres": array(sphere(), "Sphere primitives"),
            "cylinders": array(cylinder(), "Cylinder primitives"),
            "lines": array(line(), "Line primitives"),
            "triangles": array(triangles(), "Triangle list primitives"),
            "texts": array(text(), "Text primitives"),
            "models": array(model(), "Model primitives")
        }),
    )
}

fn scene_update() -> Value {
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        "Removes entities published earlier",
        json!({
            "timestamp": time("Only matching entities earlier than this are removed"),
            "type": enumeration(
                "foxglove.SceneEntityDeletionType",
                "What to remove",
                &[
                    ("MATCHING_ID", 0, "The entity on the topic with the given id"),
                    ("ALL", 1, "Every entity on the topic"),
                ],
            ),
            "id": string("The id to match when type is MATCHING_ID")
        }),
    );
    let mut value = object(
        "foxglove.SceneUpdate",
        "An update of the entities of a 3D scene",
        json!({
            "deletions": array(deletion, "Entities to remove"),
            "entities": array(scene_entity(), "Entities to add or replace")
        }),
    );
    value["$comment"] =
        json!("Shape of Foxglove's published foxglove.SceneUpdate JSON schema; written by rispa");
    value
}

fn log() -> Value {
    let mut value = object(
        "foxglove.Log",
        "A log message",
        json!({
            "timestamp": time("Timestamp of the message"),
            "level": enumeration(
                "foxglove.LogLevel",
                "Log level",
                &[
                    ("UNKNOWN", 0, "Unknown"),
                    ("DEBUG", 1, "Debug"),
                    ("INFO", 2, "Information"),
                    ("WARNING", 3, "Warning"),
                    ("ERROR", 4, "Error"),
                    ("FATAL", 5, "Fatal"),
                ],
            ),
            "message": string("Log message"),
            "name": string("Process or logger name"),
            "file": string("Source file"),
            "line": {"type": "integer", "minimum": 0, "description": "Line in the file"}
        }),
    );
    value["$comment"] =
        json!("Shape of Foxglove's published foxglove.Log JSON schema; written by rispa");
    value
}

fn repeat() -> Value {
    json!({"type": "integer", "minimum": 0, "description": "Repeat index (0-based), in rig recordings"})
}

fn phase() -> Value {
    json!({
        "type": "string",
        "enum": ["rest", "settle", "trajectory", "release"],
        "description": "Part of the repeat, in rig recordings: the vented rest, the settle at the start pressure, the trajectory, or the release after the run (the valves to 0 kPa, the vent and its check)"
    })
}

fn rispa(title: &str, description: &str, properties: Value, required: &[&str]) -> Value {
    json!({
        "$schema": DRAFT_2020_12,
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required
    })
}

fn reference() -> Value {
    rispa(
        "rispa.Reference",
        "Desired occlusion and displacement per SPA",
        json!({
            "timestamp": time("Time of the sample"),
            "occlusion": per_spa_numbers("Desired occlusion ratio per SPA, 0 (relaxed) to 1 (closed)"),
            "displacement_mm": per_spa_numbers("Desired radial inward tip displacement per SPA (mm)"),
            "repeat": repeat(),
            "phase": phase()
        }),
        &["timestamp", "occlusion", "displacement_mm"],
    )
}

fn command() -> Value {
    rispa(
        "rispa.Command",
        "Gauge pressure command per SPA",
        json!({
            "timestamp": time("Time of the sample"),
            "pressure_kpa": per_spa_numbers("Pressure command per SPA (kPa)"),
            "repeat": repeat(),
            "phase": phase()
        }),
        &["timestamp", "pressure_kpa"],
    )
}

fn state() -> Value {
    rispa(
        "rispa.State",
        "State of each SPA: displacement, velocity, occlusion and applied pressure",
        json!({
            "timestamp": time("Time of the sample"),
            "occlusion": per_spa_numbers("Occlusion ratio per SPA, 0 (relaxed) to 1 (closed)"),
            "displacement_mm": per_spa_numbers("Radial inward tip displacement per SPA (mm)"),
            "velocity_mm_s": per_spa_numbers("Radial inward tip velocity per SPA (mm/s)"),
            "pressure_kpa": per_spa_numbers("Applied pressure per SPA, after the clamp to the valve range (kPa)"),
            "clamped": array(json!({"type": "boolean"}), "Whether each SPA's command was clamped"),
            "repeat": repeat(),
            "phase": phase()
        }),
        &[
            "timestamp",
            "occlusion",
            "displacement_mm",
            "velocity_mm_s",
            "pressure_kpa",
            "clamped",
        ],
    )
}

fn sensors() -> Value {
    rispa(
        "rispa.Sensors",
        "Raw and calibrated readings per sensor, and valve pressure feedback",
        json!({
            "timestamp": time("Time of the reading"),
            "counts": array(json!({"type": "integer", "minimum": 0}), "Raw range-sensor reading per SPA (counts)"),
            "occlusion": per_spa_numbers("Calibrated occlusion estimate per SPA, 0 to 1"),
            "pressure_kpa": per_spa_numbers("Valve pressure feedback per SPA (kPa)"),
            "valid": array(json!({"type": "boolean"}), "False where a sensor gave no reading; absent means all valid"),
            "repeat": repeat(),
            "phase": phase()
        }),
        &["timestamp", "counts", "occlusion", "pressure_kpa"],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foxglove::{Log, LogLevel, Timestamp};
    use crate::messages::{Command, Reference, Sensors, Stamped, State};
    use crate::scene::{ring_scene, RingGeometry};

    /// Fails unless `instance` validates against `schema` (a draft 2020-12 validator).
    fn assert_valid(schema: &Value, instance: &Value) {
        jsonschema::meta::validate(schema).expect("the schema itself is valid JSON Schema");
        let validator = jsonschema::validator_for(schema).expect("schema compiles");
        let errors: Vec<String> = validator
            .iter_errors(instance)
            .map(|e| format!("{} at {}", e, e.instance_path()))
            .collect();
        assert!(errors.is_empty(), "{errors:#?}");
    }

    /// Fails unless every property the schema declares is present in the instance, recursively
    /// (only the `required` ones where the schema has that list).
    ///
    /// Foxglove's schemas list no `required`, yet Foxglove's panels read every
    /// field, so a complete message is the stricter check.
    fn assert_complete(schema: &Value, instance: &Value, at: &str) {
        if let (Some(properties), Some(object)) = (
            schema.get("properties").and_then(Value::as_object),
            instance.as_object(),
        ) {
            let required = schema.get("required").and_then(Value::as_array);
            for (key, sub_schema) in properties {
                let optional = required.is_some_and(|r| !r.contains(&json!(key)));
                match object.get(key) {
                    Some(value) => assert_complete(sub_schema, value, &format!("{at}.{key}")),
                    None if optional => {}
                    None => panic!("{at}.{key} is missing"),
                }
            }
        }
        if let (Some(items), Some(array)) = (schema.get("items"), instance.as_array()) {
            for (i, item) in array.iter().enumerate() {
                assert_complete(items, item, &format!("{at}[{i}]"));
            }
        }
    }

    fn five_spa_scene() -> Value {
        let angles = (0..5)
            .map(|i| std::f64::consts::TAU * i as f64 / 5.0)
            .collect();
        let ring = RingGeometry::new(0.025, 0.026, angles).unwrap();
        let scene = ring_scene(
            &ring,
            &[0.02, 0.02, 0.02, 0.02, 0.025],
            Timestamp {
                sec: 1_700_000_000,
                nsec: 50_000_000,
            },
        )
        .unwrap();
        serde_json::to_value(scene).unwrap()
    }

    #[test]
    fn the_ring_scene_validates_and_is_complete() {
        let schema = schema(Topic::Scene);
        let scene = five_spa_scene();
        assert_valid(&schema, &scene);
        assert_complete(&schema, &scene, "scene");
        // Every array a primitive can hold is there, even when empty.
        let spa = &scene["entities"][2];
        for field in [
            "arrows",
            "cubes",
            "lines",
            "triangles",
            "models",
            "metadata",
        ] {
            assert!(spa[field].is_array(), "{field}");
        }
    }

    #[test]
    fn the_rig_scene_validates_and_is_complete() {
        let angles = (0..5)
            .map(|i| std::f64::consts::TAU * i as f64 / 5.0)
            .collect();
        let ring = RingGeometry::new(0.025, 0.026, angles).unwrap();
        let scene = crate::scene::rig_scene(
            &ring,
            &[0.01, 0.012, 0.011, 0.01, 0.009],
            Some(&[0.0105; 5]),
            Some(&[0.01; 5]),
            Timestamp { sec: 3, nsec: 4 },
        )
        .unwrap();
        let scene = serde_json::to_value(scene).unwrap();
        assert_valid(&schema(Topic::Scene), &scene);
        assert_complete(&schema(Topic::Scene), &scene, "scene");
    }

    #[test]
    fn the_scene_schema_catches_what_foxglove_would_refuse() {
        let schema = schema(Topic::Scene);
        let mut scene = five_spa_scene();
        scene["entities"][7]["lines"][0]["type"] = json!(7);
        assert!(!jsonschema::is_valid(&schema, &scene));
        let mut scene = five_spa_scene();
        scene["entities"][0]["timestamp"]["nsec"] = json!(1_000_000_000);
        assert!(!jsonschema::is_valid(&schema, &scene));
        let mut scene = five_spa_scene();
        scene["entities"][2]["spheres"][0]["pose"]["position"]["x"] = json!("far");
        assert!(!jsonschema::is_valid(&schema, &scene));
    }

    #[test]
    fn log_lines_validate_at_every_level() {
        let schema = schema(Topic::Log);
        for level in [
            LogLevel::Unknown,
            LogLevel::Debug,
            LogLevel::Info,
            LogLevel::Warning,
            LogLevel::Error,
            LogLevel::Fatal,
        ] {
            let log = serde_json::to_value(Log {
                timestamp: Timestamp { sec: 1, nsec: 2 },
                level,
                message: "SPA 2 clamped at 140 kPa".into(),
                name: "rispa.clamp.spa2".into(),
                file: "src/control.rs".into(),
                line: 42,
            })
            .unwrap();
            assert_valid(&schema, &log);
            assert_complete(&schema, &log, "log");
        }
        let mut bad = serde_json::to_value(Log::default()).unwrap();
        bad["level"] = json!(6);
        assert!(!jsonschema::is_valid(&schema, &bad));
    }

    #[test]
    fn rispa_messages_validate_and_missing_fields_do_not() {
        let timestamp = Timestamp { sec: 5, nsec: 6 };
        let reference = serde_json::to_value(Stamped {
            timestamp,
            data: Reference {
                occlusion: vec![0.8, 0.8],
                displacement_mm: vec![20.0, 20.0],
                repeat: Some(3),
                phase: None,
            },
        })
        .unwrap();
        assert_valid(&schema(Topic::Reference), &reference);
        let command = serde_json::to_value(Stamped {
            timestamp,
            data: Command {
                pressure_kpa: vec![80.0, 140.0],
                repeat: None,
                phase: None,
            },
        })
        .unwrap();
        assert_valid(&schema(Topic::Command), &command);
        let state = serde_json::to_value(Stamped {
            timestamp,
            data: State {
                occlusion: vec![0.1],
                displacement_mm: vec![2.5],
                velocity_mm_s: vec![-1.0],
                pressure_kpa: vec![-80.0],
                clamped: vec![true],
                repeat: None,
                phase: None,
            },
        })
        .unwrap();
        assert_valid(&schema(Topic::State), &state);
        assert_complete(&schema(Topic::State), &state, "state");
        let sensors = serde_json::to_value(Stamped {
            timestamp,
            data: Sensors {
                counts: vec![2400, 65535],
                occlusion: vec![0.3, 0.31],
                pressure_kpa: vec![10.0, 11.0],
                valid: Some(vec![true, false]),
                repeat: Some(0),
                phase: None,
            },
        })
        .unwrap();
        assert_valid(&schema(Topic::Sensors), &sensors);
        let mut no_pressure = command.clone();
        no_pressure.as_object_mut().unwrap().remove("pressure_kpa");
        assert!(!jsonschema::is_valid(&schema(Topic::Command), &no_pressure));
        let mut negative_counts = sensors.clone();
        negative_counts["counts"][0] = json!(-1);
        assert!(!jsonschema::is_valid(
            &schema(Topic::Sensors),
            &negative_counts
        ));
    }

    #[test]
    fn every_schema_is_titled_with_its_schema_name() {
        for topic in Topic::ALL {
            let value = schema(topic);
            assert_eq!(value["title"], topic.schema_name(), "{topic:?}");
            let bytes = schema_bytes(topic);
            let parsed: Value = serde_json::from_slice(&bytes).unwrap();
            assert_eq!(parsed, value);
        }
    }

    #[test]
    fn scene_entity_lists_foxglove_primitives() {
        let value = schema(Topic::Scene);
        let entity = &value["properties"]["entities"]["items"]["properties"];
        for field in [
            "timestamp",
            "frame_id",
            "id",
            "lifetime",
            "frame_locked",
            "metadata",
            "arrows",
            "cubes",
            "spheres",
            "cylinders",
            "lines",
            "triangles",
            "texts",
            "models",
        ] {
            assert!(entity.get(field).is_some(), "missing {field}");
        }
        let line = &entity["lines"]["items"]["properties"];
        assert_eq!(line["type"]["oneOf"][1]["const"], 1);
        assert_eq!(line["type"]["oneOf"][1]["title"], "LINE_LOOP");
    }
}
