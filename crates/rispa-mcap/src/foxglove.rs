//! The Foxglove message types rispa writes: `foxglove.SceneUpdate` and `foxglove.Log`.
//!
//! The field names and shapes follow Foxglove's published JSON schemas
//! (`schemas/jsonschema/SceneUpdate.json` and `Log.json` in foxglove/schemas),
//! so that Foxglove's 3D and Log panels read them. Foxglove fixes the names, so
//! they cannot carry units: lengths in the scene are metres, as Foxglove's 3D
//! panel expects, and colours are 0 … 1 per channel. Every field is always
//! written (empty arrays included), so a reader never meets a missing field.

use serde::{Deserialize, Serialize};

pub use crate::messages::Timestamp;

/// A signed span of time as Foxglove writes it (`duration`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Whole seconds (s).
    pub sec: i64,
    /// Nanoseconds past `sec`, 0 … 999 999 999 (ns).
    pub nsec: u32,
}

/// A vector or size in 3D (`foxglove.Vector3`), in metres for positions and sizes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x component (m, or a scale factor).
    pub x: f64,
    /// y component (m, or a scale factor).
    pub y: f64,
    /// z component (m, or a scale factor).
    pub z: f64,
}

/// A point in 3D (`foxglove.Point3`), in metres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point3 {
    /// x coordinate (m).
    pub x: f64,
    /// y coordinate (m).
    pub y: f64,
    /// z coordinate (m).
    pub z: f64,
}

/// A rotation as a unit quaternion (`foxglove.Quaternion`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x of the vector part.
    pub x: f64,
    /// y of the vector part.
    pub y: f64,
    /// z of the vector part.
    pub z: f64,
    /// Scalar part.
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity rotation.
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Quaternion {
    /// No rotation.
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// The rotation by `angle_rad` about the unit axis (`x`, `y`, `z`).
    pub fn from_axis_angle(axis: [f64; 3], angle_rad: f64) -> Self {
        let (sin, cos) = (angle_rad / 2.0).sin_cos();
        Self {
            x: axis[0] * sin,
            y: axis[1] * sin,
            z: axis[2] * sin,
            w: cos,
        }
    }

    /// The rotation `self` after `other` (Hamilton product `self · other`).
    pub fn compose(self, other: Self) -> Self {
        Self {
            w: self.w * other.w - self.x * other.x - self.y * other.y - self.z * other.z,
            x: self.w * other.x + self.x * other.w + self.y * other.z - self.z * other.y,
            y: self.w * other.y - self.x * other.z + self.y * other.w + self.z * other.x,
            z: self.w * other.z + self.x * other.y - self.y * other.x + self.z * other.w,
        }
    }

    /// `v` rotated by this (unit) quaternion.
    pub fn rotate(self, v: [f64; 3]) -> [f64; 3] {
        let p = Self {
            x: v[0],
            y: v[1],
            z: v[2],
            w: 0.0,
        };
        let conjugate = Self {
            x: -self.x,
            y: -self.y,
            z: -self.z,
            w: self.w,
        };
        let r = self.compose(p).compose(conjugate);
        [r.x, r.y, r.z]
    }
}

/// A position and orientation (`foxglove.Pose`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position (m).
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// An RGBA colour (`foxglove.Color`), each channel 0 … 1.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Color {
    /// Red (0 … 1).
    pub r: f64,
    /// Green (0 … 1).
    pub g: f64,
    /// Blue (0 … 1).
    pub b: f64,
    /// Opacity (0 … 1).
    pub a: f64,
}

/// A key and its value (`foxglove.KeyValuePair`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// An arrow whose tail is at the pose, pointing along the pose's +x (`foxglove.ArrowPrimitive`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ArrowPrimitive {
    /// Tail position and orientation.
    pub pose: Pose,
    /// Shaft length (m).
    pub shaft_length: f64,
    /// Shaft diameter (m).
    pub shaft_diameter: f64,
    /// Head length (m).
    pub head_length: f64,
    /// Head diameter (m).
    pub head_diameter: f64,
    /// Colour.
    pub color: Color,
}

/// A box (`foxglove.CubePrimitive`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Edge lengths (m).
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// A sphere or ellipsoid (`foxglove.SpherePrimitive`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SpherePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Diameters along each axis (m).
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// A cylinder or truncated cone whose axis is the pose's z (`foxglove.CylinderPrimitive`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CylinderPrimitive {
    /// Centre and orientation (the flat faces are normal to its z).
    pub pose: Pose,
    /// Bounding box (m): diameters in x and y, length in z.
    pub size: Vector3,
    /// Bottom face diameter over the bounding box's (ratio 0 … 1).
    pub bottom_scale: f64,
    /// Top face diameter over the bounding box's (ratio 0 … 1).
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// How a [`LinePrimitive`] joins its points (`foxglove.LineType`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "u8", try_from = "u8")]
pub enum LineType {
    /// 0: connected segments 0-1, 1-2, …
    #[default]
    LineStrip,
    /// 1: a closed polygon 0-1, …, (n-1)-0.
    LineLoop,
    /// 2: separate segments 0-1, 2-3, …
    LineList,
}

impl From<LineType> for u8 {
    fn from(kind: LineType) -> u8 {
        match kind {
            LineType::LineStrip => 0,
            LineType::LineLoop => 1,
            LineType::LineList => 2,
        }
    }
}

impl TryFrom<u8> for LineType {
    type Error = String;
    fn try_from(value: u8) -> Result<Self, String> {
        match value {
            0 => Ok(Self::LineStrip),
            1 => Ok(Self::LineLoop),
            2 => Ok(Self::LineList),
            other => Err(format!("unknown foxglove.LineType {other}")),
        }
    }
}

/// A polyline (`foxglove.LinePrimitive`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LinePrimitive {
    /// How the points are joined.
    #[serde(rename = "type")]
    pub kind: LineType,
    /// Origin of the points.
    pub pose: Pose,
    /// Line thickness (m, or pixels when `scale_invariant`).
    pub thickness: f64,
    /// Whether `thickness` is in screen pixels (true) or metres (false).
    pub scale_invariant: bool,
    /// The points (m).
    pub points: Vec<Point3>,
    /// Colour of the whole line (used when `colors` is empty).
    pub color: Color,
    /// Per-point colours (empty, or one per point).
    pub colors: Vec<Color>,
    /// Indices into `points` (empty: all points in order).
    pub indices: Vec<u32>,
}

/// Triangles, three points each (`foxglove.TriangleListPrimitive`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TriangleListPrimitive {
    /// Origin of the points.
    pub pose: Pose,
    /// Vertices, taken three at a time (m).
    pub points: Vec<Point3>,
    /// Colour of the whole surface (used when `colors` is empty).
    pub color: Color,
    /// Per-vertex colours (empty, or one per point).
    pub colors: Vec<Color>,
    /// Indices into `points` (empty: all points in order).
    pub indices: Vec<u32>,
}

/// A text label (`foxglove.TextPrimitive`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TextPrimitive {
    /// Centre of the text box and its orientation.
    pub pose: Pose,
    /// Whether the text always faces the camera.
    pub billboard: bool,
    /// Height of one line (m, or pixels when `scale_invariant`).
    pub font_size: f64,
    /// Whether `font_size` is in screen pixels (true) or metres (false).
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// A 3D model from a URL or embedded data (`foxglove.ModelPrimitive`); rispa draws none.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ModelPrimitive {
    /// Origin of the model.
    pub pose: Pose,
    /// Scale factor along each axis (ratio).
    pub scale: Vector3,
    /// Colour used when `override_color`.
    pub color: Color,
    /// Whether `color` replaces the model's materials.
    pub override_color: bool,
    /// Where the model file is.
    pub url: String,
    /// Media type of `data` (e.g. `model/gltf-binary`).
    pub media_type: String,
    /// The embedded model, base64-encoded.
    pub data: String,
}

/// One thing drawn in the 3D scene, made of primitives in one frame (`foxglove.SceneEntity`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SceneEntity {
    /// When.
    pub timestamp: Timestamp,
    /// Frame of reference of the primitives.
    pub frame_id: String,
    /// Identifier: a later entity with the same id on the topic replaces this one.
    pub id: String,
    /// Time after which the entity disappears (zero: until replaced).
    pub lifetime: Duration,
    /// Whether the entity follows `frame_id` as that frame moves.
    pub frame_locked: bool,
    /// Extra key/value pairs (unique keys).
    pub metadata: Vec<KeyValuePair>,
    /// Arrows.
    pub arrows: Vec<ArrowPrimitive>,
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Spheres.
    pub spheres: Vec<SpherePrimitive>,
    /// Cylinders.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangle lists.
    pub triangles: Vec<TriangleListPrimitive>,
    /// Text labels.
    pub texts: Vec<TextPrimitive>,
    /// Models.
    pub models: Vec<ModelPrimitive>,
}

/// What a [`SceneEntityDeletion`] removes (`foxglove.SceneEntityDeletionType`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "u8", try_from = "u8")]
pub enum SceneEntityDeletionType {
    /// 0: the entity with the given id.
    #[default]
    MatchingId,
    /// 1: every entity on the topic.
    All,
}

impl From<SceneEntityDeletionType> for u8 {
    fn from(kind: SceneEntityDeletionType) -> u8 {
        match kind {
            SceneEntityDeletionType::MatchingId => 0,
            SceneEntityDeletionType::All => 1,
        }
    }
}

impl TryFrom<u8> for SceneEntityDeletionType {
    type Error = String;
    fn try_from(value: u8) -> Result<Self, String> {
        match value {
            0 => Ok(Self::MatchingId),
            1 => Ok(Self::All),
            other => Err(format!("unknown foxglove.SceneEntityDeletionType {other}")),
        }
    }
}

/// Removes earlier entities (`foxglove.SceneEntityDeletion`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SceneEntityDeletion {
    /// Only matching entities earlier than this are removed.
    pub timestamp: Timestamp,
    /// What to remove.
    #[serde(rename = "type")]
    pub kind: SceneEntityDeletionType,
    /// The id to match when `kind` is [`SceneEntityDeletionType::MatchingId`].
    pub id: String,
}

/// An update of the 3D scene (`foxglove.SceneUpdate`): deletions, then new or replaced entities.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SceneUpdate {
    /// Entities to remove.
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

/// Severity of a [`Log`] message (`foxglove.LogLevel`).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(into = "u8", try_from = "u8")]
pub enum LogLevel {
    /// 0.
    #[default]
    Unknown,
    /// 1.
    Debug,
    /// 2.
    Info,
    /// 3.
    Warning,
    /// 4.
    Error,
    /// 5.
    Fatal,
}

impl From<LogLevel> for u8 {
    fn from(level: LogLevel) -> u8 {
        match level {
            LogLevel::Unknown => 0,
            LogLevel::Debug => 1,
            LogLevel::Info => 2,
            LogLevel::Warning => 3,
            LogLevel::Error => 4,
            LogLevel::Fatal => 5,
        }
    }
}

impl TryFrom<u8> for LogLevel {
    type Error = String;
    fn try_from(value: u8) -> Result<Self, String> {
        match value {
            0 => Ok(Self::Unknown),
            1 => Ok(Self::Debug),
            2 => Ok(Self::Info),
            3 => Ok(Self::Warning),
            4 => Ok(Self::Error),
            5 => Ok(Self::Fatal),
            other => Err(format!("unknown foxglove.LogLevel {other}")),
        }
    }
}

/// One log line (`foxglove.Log`), as Foxglove's Log panel shows it.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Log {
    /// When.
    pub timestamp: Timestamp,
    /// Severity.
    pub level: LogLevel,
    /// The text.
    pub message: String,
    /// Process or logger name; rispa's events use `rispa.<kind>` (see [`crate::event_log_name`]).
    pub name: String,
    /// Source file, empty when unknown.
    pub file: String,
    /// Line in `file` (0 when unknown).
    pub line: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn quaternions_rotate_like_the_right_hand_rule() {
        let quarter_z = Quaternion::from_axis_angle([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        assert!(close(quarter_z.rotate([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        let quarter_y = Quaternion::from_axis_angle([0.0, 1.0, 0.0], std::f64::consts::FRAC_PI_2);
        assert!(close(quarter_y.rotate([0.0, 0.0, 1.0]), [1.0, 0.0, 0.0]));
        // First y, then z: z goes to x, then x to y.
        let both = quarter_z.compose(quarter_y);
        assert!(close(both.rotate([0.0, 0.0, 1.0]), [0.0, 1.0, 0.0]));
    }

    #[test]
    fn enums_are_written_as_foxglove_integers() {
        assert_eq!(serde_json::to_string(&LogLevel::Warning).unwrap(), "3");
        assert_eq!(serde_json::to_string(&LineType::LineLoop).unwrap(), "1");
        let level: LogLevel = serde_json::from_str("5").unwrap();
        assert_eq!(level, LogLevel::Fatal);
        assert!(serde_json::from_str::<LogLevel>("9").is_err());
        let json = serde_json::to_value(LinePrimitive::default()).unwrap();
        assert_eq!(json["type"], 0);
        let json = serde_json::to_value(SceneEntityDeletion {
            kind: SceneEntityDeletionType::All,
            ..Default::default()
        })
        .unwrap();
        assert_eq!(json["type"], 1);
    }
}
