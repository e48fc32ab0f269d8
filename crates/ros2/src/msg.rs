//! The ROS 2 messages socrates publishes and reads, field for field as their `.msg` files declare
//! them (the definitions are in `schemas/`, as `ros2msg` text for MCAP).

use crate::cdr::{CdrError, CdrReader, CdrWriter};
use crate::types::RosType;

/// A value with a CDR encoding.
pub trait Cdr: Sized {
    /// The fewest bytes one value takes on the wire (bounds a sequence's count before reading).
    const MIN_BYTES: usize;
    fn write(&self, w: &mut CdrWriter);
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;
}

/// A top-level ROS 2 message: a [`Cdr`] value with a type.
pub trait RosMessage: Cdr {
    const TYPE: RosType;

    /// The serialized message, encapsulation header first.
    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write(&mut w);
        w.finish()
    }

    /// Reads a whole serialized message.
    fn from_cdr(bytes: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(bytes)?;
        let m = Self::read(&mut r)?;
        r.finish()?;
        Ok(m)
    }
}

macro_rules! primitive {
    ($t:ty, $bytes:expr, $w:ident, $r:ident) => {
        impl Cdr for $t {
            const MIN_BYTES: usize = $bytes;
            fn write(&self, w: &mut CdrWriter) {
                w.$w(*self)
            }
            fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
                r.$r()
            }
        }
    };
}
primitive!(u8, 1, u8, u8);
primitive!(i8, 1, i8, i8);
primitive!(bool, 1, bool, bool);
primitive!(i32, 4, i32, i32);
primitive!(u32, 4, u32, u32);
primitive!(f32, 4, f32, f32);
primitive!(f64, 8, f64, f64);

impl Cdr for String {
    const MIN_BYTES: usize = 5;
    fn write(&self, w: &mut CdrWriter) {
        w.string(self)
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        r.string()
    }
}

/// `T[]`: an unbounded sequence.
impl<T: Cdr> Cdr for Vec<T> {
    const MIN_BYTES: usize = 4;
    fn write(&self, w: &mut CdrWriter) {
        w.count(self.len());
        for x in self {
            x.write(w);
        }
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let n = r.count(T::MIN_BYTES)?;
        (0..n).map(|_| T::read(r)).collect()
    }
}

/// A struct whose fields are written in declaration order, as CDR does.
macro_rules! cdr_struct {
    ($(#[$m:meta])* pub struct $name:ident { $($(#[$fm:meta])* pub $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct $name { $($(#[$fm])* pub $field: $ty),* }
        impl Cdr for $name {
            const MIN_BYTES: usize = 0 $(+ <$ty as Cdr>::MIN_BYTES)*;
            fn write(&self, w: &mut CdrWriter) {
                $(self.$field.write(w);)*
            }
            fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
                // Struct expressions evaluate their fields in the order written: declaration order.
                Ok(Self { $($field: Cdr::read(r)?),* })
            }
        }
    };
}

cdr_struct! {
    /// `builtin_interfaces/Time`.
    pub struct Time { pub sec: i32, pub nanosec: u32 }
}

impl Time {
    /// From nanoseconds since an epoch (UNIX for wall clocks, the simulator's start for sim time).
    pub fn from_ns(ns: u64) -> Self {
        Self { sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX), nanosec: (ns % 1_000_000_000) as u32 }
    }
    pub fn as_ns(&self) -> u64 {
        u64::try_from(self.sec).unwrap_or(0) * 1_000_000_000 + u64::from(self.nanosec)
    }
}

cdr_struct! {
    /// `builtin_interfaces/Duration`.
    pub struct Duration { pub sec: i32, pub nanosec: u32 }
}

cdr_struct! {
    /// `std_msgs/Header`.
    pub struct Header { pub stamp: Time, pub frame_id: String }
}

impl Header {
    pub fn new(stamp_ns: u64, frame_id: &str) -> Self {
        Self { stamp: Time::from_ns(stamp_ns), frame_id: frame_id.to_owned() }
    }
}

cdr_struct! {
    /// `std_msgs/ColorRGBA`.
    pub struct ColorRgba { pub r: f32, pub g: f32, pub b: f32, pub a: f32 }
}

cdr_struct! {
    /// `geometry_msgs/Vector3`.
    pub struct Vector3 { pub x: f64, pub y: f64, pub z: f64 }
}

cdr_struct! {
    /// `geometry_msgs/Point`.
    pub struct Point { pub x: f64, pub y: f64, pub z: f64 }
}

cdr_struct! {
    /// `geometry_msgs/Quaternion`.
    pub struct Quaternion { pub x: f64, pub y: f64, pub z: f64, pub w: f64 }
}

impl Quaternion {
    /// A rotation of `yaw` radians about +z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (yaw / 2.0).sin_cos();
        Self { x: 0.0, y: 0.0, z: s, w: c }
    }
    pub fn identity() -> Self {
        Self::from_yaw(0.0)
    }
    /// The rotation's angle about +z (exact for rotations about +z only).
    pub fn yaw(&self) -> f64 {
        2.0 * self.z.atan2(self.w)
    }
}

cdr_struct! {
    /// `geometry_msgs/Pose`.
    pub struct Pose { pub position: Point, pub orientation: Quaternion }
}

cdr_struct! {
    /// `geometry_msgs/Transform`.
    pub struct Transform { pub translation: Vector3, pub rotation: Quaternion }
}

impl Transform {
    /// A planar transform: `(x, y)` and a heading.
    pub fn planar(x: f64, y: f64, yaw: f64) -> Self {
        Self { translation: Vector3 { x, y, z: 0.0 }, rotation: Quaternion::from_yaw(yaw) }
    }
}

cdr_struct! {
    /// `geometry_msgs/TransformStamped`.
    pub struct TransformStamped { pub header: Header, pub child_frame_id: String, pub transform: Transform }
}

cdr_struct! {
    /// `tf2_msgs/TFMessage`: what `/tf` and `/tf_static` carry.
    pub struct TfMessage { pub transforms: Vec<TransformStamped> }
}

cdr_struct! {
    /// `geometry_msgs/Twist`: what `/cmd_vel` carries.
    pub struct Twist { pub linear: Vector3, pub angular: Vector3 }
}

cdr_struct! {
    /// `nav_msgs/MapMetaData`.
    pub struct MapMetaData {
        pub map_load_time: Time,
        /// Metres per cell.
        pub resolution: f32,
        pub width: u32,
        pub height: u32,
        /// The pose of cell (0, 0)'s corner in the map frame.
        pub origin: Pose,
    }
}

cdr_struct! {
    /// `nav_msgs/OccupancyGrid`: row-major from cell (0, 0) at the origin; 0 free, 100
    /// occupied, -1 unknown.
    pub struct OccupancyGrid { pub header: Header, pub info: MapMetaData, pub data: Vec<i8> }
}

cdr_struct! {
    /// `sensor_msgs/LaserScan`.
    pub struct LaserScan {
        pub header: Header,
        pub angle_min: f32,
        pub angle_max: f32,
        pub angle_increment: f32,
        pub time_increment: f32,
        pub scan_time: f32,
        pub range_min: f32,
        pub range_max: f32,
        pub ranges: Vec<f32>,
        pub intensities: Vec<f32>,
    }
}

cdr_struct! {
    /// `sensor_msgs/CompressedImage`: `format` is `jpeg` or `png`.
    pub struct CompressedImage { pub header: Header, pub format: String, pub data: Vec<u8> }
}

cdr_struct! {
    /// `visualization_msgs/UVCoordinate`.
    pub struct UvCoordinate { pub u: f32, pub v: f32 }
}

cdr_struct! {
    /// `visualization_msgs/MeshFile`.
    pub struct MeshFile { pub filename: String, pub data: Vec<u8> }
}

cdr_struct! {
    /// `visualization_msgs/Marker` (the Humble-and-later definition, with textures and meshes).
    pub struct Marker {
        pub header: Header,
        pub ns: String,
        pub id: i32,
        /// [`Marker::LINE_STRIP`], [`Marker::TEXT_VIEW_FACING`], …
        pub kind: i32,
        /// [`Marker::ADD`], [`Marker::DELETEALL`], …
        pub action: i32,
        pub pose: Pose,
        pub scale: Vector3,
        pub color: ColorRgba,
        pub lifetime: Duration,
        pub frame_locked: bool,
        pub points: Vec<Point>,
        pub colors: Vec<ColorRgba>,
        pub texture_resource: String,
        pub texture: CompressedImage,
        pub uv_coordinates: Vec<UvCoordinate>,
        pub text: String,
        pub mesh_resource: String,
        pub mesh_file: MeshFile,
        pub mesh_use_embedded_materials: bool,
    }
}

impl Marker {
    pub const SPHERE: i32 = 2;
    pub const LINE_STRIP: i32 = 4;
    pub const TEXT_VIEW_FACING: i32 = 9;
    pub const TRIANGLE_LIST: i32 = 11;
    pub const ADD: i32 = 0;
    pub const DELETEALL: i32 = 3;
}

cdr_struct! {
    /// `visualization_msgs/MarkerArray`.
    pub struct MarkerArray { pub markers: Vec<Marker> }
}

impl RosMessage for TfMessage {
    const TYPE: RosType = crate::types::TF_MESSAGE;
}
impl RosMessage for Twist {
    const TYPE: RosType = crate::types::TWIST;
}
impl RosMessage for OccupancyGrid {
    const TYPE: RosType = crate::types::OCCUPANCY_GRID;
}
impl RosMessage for LaserScan {
    const TYPE: RosType = crate::types::LASER_SCAN;
}
impl RosMessage for CompressedImage {
    const TYPE: RosType = crate::types::COMPRESSED_IMAGE;
}
impl RosMessage for MarkerArray {
    const TYPE: RosType = crate::types::MARKER_ARRAY;
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_twist_is_48_bytes_of_doubles_after_the_header() {
        let t = Twist { linear: Vector3 { x: 0.5, y: 0.0, z: 0.0 }, angular: Vector3 { x: 0.0, y: 0.0, z: -0.25 } };
        let b = t.to_cdr();
        assert_eq!(b.len(), 4 + 48);
        assert_eq!(&b[4..12], &0.5f64.to_le_bytes());
        assert_eq!(&b[44..52], &(-0.25f64).to_le_bytes());
        assert_eq!(Twist::from_cdr(&b).unwrap(), t);
    }

    #[test]
    fn a_header_pads_before_the_doubles_that_follow_it() {
        // Time (8 bytes) + "map\0" with its u32 length (8 bytes) = 16: the next f64 needs no pad;
        // with "base_link" (14 bytes → 22) it needs 2.
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: Header::new(1_500_000_000, "map"),
                child_frame_id: "base_link".into(),
                transform: Transform::planar(1.0, 2.0, 0.5),
            }],
        };
        let b = tf.to_cdr();
        // count 4 + header 16 + child 4+10=14 (→ 34, padded to 40) + 7 doubles 56 = 96.
        assert_eq!(b.len(), 4 + 96);
        let back = TfMessage::from_cdr(&b).unwrap();
        assert_eq!(back, tf);
        assert_eq!(back.transforms[0].header.stamp, Time { sec: 1, nanosec: 500_000_000 });
        assert!((back.transforms[0].transform.rotation.yaw() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_truncated_marker_array_is_an_error_not_a_panic() {
        let m = MarkerArray { markers: vec![Marker { text: "kitchen 0.62".into(), ..Marker::default() }] };
        let b = m.to_cdr();
        for cut in [0, 3, 4, 10, b.len() - 1] {
            assert!(MarkerArray::from_cdr(&b[..cut]).is_err(), "cut at {cut}");
        }
        assert_eq!(MarkerArray::from_cdr(&b).unwrap(), m);
    }
}
