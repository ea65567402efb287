//! The Foxglove message types `run.mcap` carries for Foxglove's 3-D panel:
//! `foxglove.FrameTransform` and `foxglove.SceneUpdate`, as Rust values that serialise to the
//! JSON encoding of Foxglove's published schemas.
//!
//! The schemas themselves are Foxglove's files, byte for byte (`foxglove/*.json` beside this
//! file, from the `foxglove/schemas` repository, `schemas/jsonschema/`, commit `dd8b4f3` of
//! 2025-02-19, MIT licence: see `foxglove/NOTICE`): Foxglove picks its built-in rendering by
//! the schema *name*, and a reader that validates against the schema it finds in the file
//! then checks against what Foxglove itself publishes, not our reading of it.
//!
//! Field names and order follow the schemas. Every property a schema lists is written, even
//! when empty (`arrows: []`): the schemas require none, but a message that has them all is
//! what Foxglove's own writers produce, and the test checks it (`tests/mcap_check.py`).

use serde::ser::{Serialize, SerializeSeq, Serializer};

/// `foxglove.FrameTransform`, JSON Schema as Foxglove publishes it.
pub const FRAME_TRANSFORM_SCHEMA: &[u8] = include_bytes!("foxglove/FrameTransform.json");

/// `foxglove.SceneUpdate`, JSON Schema as Foxglove publishes it.
pub const SCENE_UPDATE_SCHEMA: &[u8] = include_bytes!("foxglove/SceneUpdate.json");

pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";

/// `time`: nanoseconds since the Unix epoch, split as Foxglove's schemas want.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            // The remainder is below 1e9, which fits a u32.
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Duration {
    pub sec: i32,
    pub nsec: u32,
}

/// `foxglove.Vector3` (and, with the same fields, `foxglove.Point3`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

/// `foxglove.Quaternion`: `w + x i + y j + z k`, rotating vectors of the child frame into the
/// parent frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    /// At `position`, not rotated.
    pub fn at(position: [f64; 3]) -> Self {
        Self {
            position: position.into(),
            orientation: Quaternion::IDENTITY,
        }
    }
}

/// `foxglove.Color`, each channel in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    /// From 8-bit channels (the plots' palette) and an opacity.
    pub fn rgb8((r, g, b): (u8, u8, u8), a: f64) -> Self {
        // Three decimals are finer than 8 bits and keep the JSON short.
        let c = |v: u8| (f64::from(v) / 255.0 * 1000.0).round() / 1000.0;
        Self {
            r: c(r),
            g: c(g),
            b: c(b),
            a,
        }
    }
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FrameTransform<'a> {
    pub timestamp: Time,
    pub parent_frame_id: &'a str,
    pub child_frame_id: &'a str,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.SceneUpdate`: entities to add or replace (we never delete: every update
/// replaces the same ids).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SceneUpdate {
    pub deletions: NoItems,
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.SceneEntity`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    /// Zero: shown until an entity with the same id replaces it.
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: NoItems,
    pub arrows: NoItems,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: NoItems,
    pub texts: Vec<TextPrimitive>,
    pub models: NoItems,
}

impl SceneEntity {
    /// An entity with no primitives yet.
    pub fn new(timestamp: Time, frame_id: &str, id: String, frame_locked: bool) -> Self {
        Self {
            timestamp,
            frame_id: frame_id.to_owned(),
            id,
            lifetime: Duration::default(),
            frame_locked,
            metadata: NoItems,
            arrows: NoItems,
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: NoItems,
            texts: Vec::new(),
            models: NoItems,
        }
    }
}

/// An array property we never fill (deletions, metadata, arrows, triangles, models): `[]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoItems;

impl Serialize for NoItems {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_seq(Some(0))?.end()
    }
}

/// `foxglove.CubePrimitive` (`size` is the full extent along each axis).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CubePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.SpherePrimitive` (`size` is the diameter along each axis).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpherePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.CylinderPrimitive`: axis along z, `size` the bounding box.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `foxglove.LineType`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineType {
    /// 0-1, 1-2, ..., (n-1)-n.
    Strip = 0,
    /// 0-1, 2-3, ...
    List = 2,
}

impl Serialize for LineType {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        // The schema's enum is the integer constant.
        serializer.serialize_u8(*self as u8)
    }
}

/// `foxglove.LinePrimitive`, one colour for the whole line.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub kind: LineType,
    pub pose: Pose,
    /// In pixels when `scale_invariant`.
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    /// Empty: `color` applies to every point.
    pub colors: NoItems,
    /// Empty: the points in order.
    pub indices: NoItems,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    #[test]
    fn schemas_are_foxgloves() {
        for (data, name) in [
            (FRAME_TRANSFORM_SCHEMA, FRAME_TRANSFORM),
            (SCENE_UPDATE_SCHEMA, SCENE_UPDATE),
        ] {
            let schema: Value = serde_json::from_slice(data).expect("JSON");
            assert_eq!(schema["title"], name);
            assert_eq!(schema["type"], "object");
        }
    }

    #[test]
    fn time_splits_nanoseconds() {
        let t = Time::from_ns(1_700_000_000_123_456_789);
        assert_eq!((t.sec, t.nsec), (1_700_000_000, 123_456_789));
        assert_eq!(
            serde_json::to_string(&t).expect("JSON"),
            r#"{"sec":1700000000,"nsec":123456789}"#
        );
    }

    /// A message has exactly the properties of its schema, recursively.
    #[test]
    fn messages_have_the_schemas_properties() {
        fn same_keys(schema: &Value, msg: &Value, path: &str) {
            if let Some(props) = schema["properties"].as_object() {
                let obj = msg
                    .as_object()
                    .unwrap_or_else(|| panic!("{path}: an object"));
                // Both maps iterate in key order, so this compares the sets of names.
                let want: Vec<&String> = props.keys().collect();
                let got: Vec<&String> = obj.keys().collect();
                assert_eq!(got, want, "{path}");
                for (k, p) in props {
                    same_keys(p, &obj[k], &format!("{path}.{k}"));
                }
            } else if schema["type"] == "array" {
                for (n, item) in msg.as_array().into_iter().flatten().enumerate() {
                    same_keys(&schema["items"], item, &format!("{path}[{n}]"));
                }
            }
        }
        let at = Pose::at([1.0, 2.0, 3.0]);
        let grey = Color::rgb8((127, 127, 127), 1.0);
        let mut e = SceneEntity::new(Time::from_ns(5), "world", "x".into(), false);
        e.cubes.push(CubePrimitive {
            pose: at,
            size: [1.0; 3].into(),
            color: grey,
        });
        e.spheres.push(SpherePrimitive {
            pose: at,
            size: [1.0; 3].into(),
            color: grey,
        });
        e.cylinders.push(CylinderPrimitive {
            pose: at,
            size: [1.0; 3].into(),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: grey,
        });
        e.lines.push(LinePrimitive {
            kind: LineType::List,
            pose: at,
            thickness: 1.0,
            scale_invariant: true,
            points: vec![[0.0; 3].into(), [1.0; 3].into()],
            color: grey,
            colors: NoItems,
            indices: NoItems,
        });
        e.texts.push(TextPrimitive {
            pose: at,
            billboard: true,
            font_size: 12.0,
            scale_invariant: true,
            color: grey,
            text: "x".into(),
        });
        let update = SceneUpdate {
            deletions: NoItems,
            entities: vec![e],
        };
        let transform = FrameTransform {
            timestamp: Time::from_ns(5),
            parent_frame_id: "world",
            child_frame_id: "uav1",
            translation: [1.0, 2.0, 3.0].into(),
            rotation: Quaternion::IDENTITY,
        };
        for (schema, text) in [
            (
                SCENE_UPDATE_SCHEMA,
                serde_json::to_string(&update).expect("JSON"),
            ),
            (
                FRAME_TRANSFORM_SCHEMA,
                serde_json::to_string(&transform).expect("JSON"),
            ),
        ] {
            let schema: Value = serde_json::from_slice(schema).expect("JSON");
            let msg: Value = serde_json::from_str(&text).expect("JSON");
            same_keys(&schema, &msg, schema["title"].as_str().unwrap_or("?"));
        }
    }
}
