//! socrates messages as ROS 2 messages.
//!
//! Frames: `map` (the annotated map's frame) → `odom` → `base_link` → `laser`, `camera`.
//! socrates localises in the map frame, so `map → odom` is the identity and `odom → base_link`
//! is the robot's pose. Stamps are the robot backend's clock (`stamp_ns`), the same for every
//! topic, so TF lookups at a message's stamp find the pose it was taken from.

use std::io::Cursor;

use socrates_map::{AnnotatedMap, Cell};
use socrates_proto::{CameraFrame, EventKind, ImageEncoding, MissionEvent, MissionStatus, Pose2D, RobotState};

use crate::msg::{
    ColorRgba, CompressedImage, Header, LaserScan, MapMetaData, Marker, MarkerArray, OccupancyGrid, Point, Pose,
    Quaternion, TfMessage, Transform, TransformStamped, Vector3,
};

pub const MAP_FRAME: &str = "map";
pub const ODOM_FRAME: &str = "odom";
pub const BASE_FRAME: &str = "base_link";
pub const LASER_FRAME: &str = "laser";
pub const CAMERA_FRAME: &str = "camera";

/// A camera frame that cannot become a compressed image.
#[derive(Debug, thiserror::Error)]
#[error("camera frame {width}x{height} cannot be JPEG-encoded: {message}")]
pub struct ImageError {
    pub width: u32,
    pub height: u32,
    pub message: String,
}

/// The annotated map's grid as `nav_msgs/OccupancyGrid` (free 0, occupied 100, unknown -1).
pub fn occupancy_grid(grid: &socrates_map::OccupancyGrid, stamp_ns: u64) -> OccupancyGrid {
    let (w, h) = (grid.width(), grid.height());
    // Both store rows from the bottom (cell (0, 0) at the origin) up.
    let data = (0..h)
        .flat_map(|cy| (0..w).map(move |cx| (cx, cy)))
        .map(|(cx, cy)| match grid.cell(cx, cy) {
            Cell::Free => 0,
            Cell::Occupied => 100,
            Cell::Unknown => -1,
        })
        .collect();
    let (ox, oy) = grid.origin();
    OccupancyGrid {
        header: Header::new(stamp_ns, MAP_FRAME),
        info: MapMetaData {
            map_load_time: crate::msg::Time::from_ns(stamp_ns),
            resolution: grid.resolution() as f32,
            width: w as u32,
            height: h as u32,
            origin: Pose { position: Point { x: ox, y: oy, z: 0.0 }, orientation: Quaternion::identity() },
        },
        data,
    }
}

fn stamped(stamp_ns: u64, parent: &str, child: &str, transform: Transform) -> TransformStamped {
    TransformStamped { header: Header::new(stamp_ns, parent), child_frame_id: child.to_owned(), transform }
}

fn planar(p: &Pose2D) -> Transform {
    Transform::planar(p.x, p.y, p.theta)
}

/// `/tf` for one robot state: `map → odom` (identity) and `odom → base_link`, plus a frame
/// for each confirmed person (`person_1`, … in the map frame).
pub fn robot_tf(state: &RobotState, people: &[Pose2D]) -> TfMessage {
    pose_tf(&state.pose, state.stamp_ns, people)
}

/// [`robot_tf`] from a pose and its stamp.
pub fn pose_tf(pose: &Pose2D, t: u64, people: &[Pose2D]) -> TfMessage {
    let mut transforms = vec![
        stamped(t, MAP_FRAME, ODOM_FRAME, Transform::planar(0.0, 0.0, 0.0)),
        stamped(t, ODOM_FRAME, BASE_FRAME, planar(pose)),
    ];
    transforms
        .extend(people.iter().enumerate().map(|(i, p)| stamped(t, MAP_FRAME, &format!("person_{}", i + 1), planar(p))));
    TfMessage { transforms }
}

/// `/tf_static`: the sensors, at the robot's centre (where the simulator puts them).
pub fn static_tf(stamp_ns: u64) -> TfMessage {
    TfMessage {
        transforms: vec![
            stamped(stamp_ns, BASE_FRAME, LASER_FRAME, Transform::planar(0.0, 0.0, 0.0)),
            stamped(stamp_ns, BASE_FRAME, CAMERA_FRAME, Transform::planar(0.0, 0.0, 0.0)),
        ],
    }
}

/// `sensor_msgs/LaserScan` in the `laser` frame; socrates's "no return" (`range_max`) becomes
/// +inf, as REP 117 asks.
pub fn laser_scan(scan: &socrates_proto::LaserScan) -> LaserScan {
    let n = scan.ranges.len();
    let max = scan.range_max as f32;
    LaserScan {
        header: Header::new(scan.stamp_ns, LASER_FRAME),
        angle_min: scan.angle_min as f32,
        angle_max: (scan.angle_min + scan.angle_increment * n.saturating_sub(1) as f64) as f32,
        angle_increment: scan.angle_increment as f32,
        time_increment: 0.0,
        scan_time: 0.0,
        range_min: 0.0,
        range_max: max,
        ranges: scan.ranges.iter().map(|&r| if r >= max { f32::INFINITY } else { r }).collect(),
        intensities: Vec::new(),
    }
}

/// `sensor_msgs/CompressedImage` in the `camera` frame: JPEG and PNG frames as they are, raw
/// RGB encoded as JPEG (quality 85).
pub fn compressed_image(frame: &CameraFrame) -> Result<CompressedImage, ImageError> {
    let img = &frame.image;
    let (format, data) = match img.encoding {
        ImageEncoding::Jpeg => ("jpeg", img.data.clone()),
        ImageEncoding::Png => ("png", img.data.clone()),
        ImageEncoding::Rgb8 => {
            let err = |message: String| ImageError { width: img.width, height: img.height, message };
            // The encoder panics on a short buffer: say so instead.
            let needed = img.width as usize * img.height as usize * 3;
            if img.data.len() != needed {
                return Err(err(format!("{} bytes where RGB needs {needed}", img.data.len())));
            }
            let mut out = Cursor::new(Vec::with_capacity(img.data.len() / 8));
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 85)
                .encode(&img.data, img.width, img.height, image::ExtendedColorType::Rgb8)
                .map_err(|e| err(e.to_string()))?;
            ("jpeg", out.into_inner())
        }
    };
    Ok(CompressedImage { header: Header::new(frame.stamp_ns, CAMERA_FRAME), format: format.into(), data })
}

/// What the search made of a person it saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CandidateState {
    Seen,
    /// The operator was asked about them.
    Asked,
    /// Their appearance did not match, from afar.
    RuledOut,
    /// The operator said no.
    Rejected,
    Confirmed,
}

/// The people a mission's events are about, by where they stand.
#[derive(Debug, Clone, Default)]
pub struct Candidates {
    pub people: Vec<(Pose2D, CandidateState)>,
}

impl Candidates {
    /// Two sightings this close are one person.
    pub const SAME_M: f64 = 0.6;

    /// Takes in one event; true when the candidates changed.
    pub fn observe(&mut self, e: &MissionEvent) -> bool {
        let Some(p) = e.person.filter(Pose2D::is_finite) else { return false };
        let state = match e.kind {
            EventKind::PersonSeen => CandidateState::Seen,
            EventKind::OperatorQuestion => CandidateState::Asked,
            EventKind::RuledOut => CandidateState::RuledOut,
            EventKind::FalseDetection => CandidateState::Rejected,
            EventKind::Found => CandidateState::Confirmed,
            _ => return false,
        };
        let nearest = self
            .people
            .iter()
            .enumerate()
            .map(|(i, (q, _))| (i, q.distance(&p)))
            .filter(|&(_, d)| d < Self::SAME_M)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match nearest {
            // Seeing someone again says nothing new about them.
            Some(_) if state == CandidateState::Seen => false,
            Some((i, _)) => {
                self.people[i] = (p, state);
                true
            }
            None => {
                self.people.push((p, state));
                true
            }
        }
    }

    /// The confirmed people, in the order they were confirmed.
    pub fn confirmed(&self) -> Vec<Pose2D> {
        self.people.iter().filter(|(_, s)| *s == CandidateState::Confirmed).map(|(p, _)| *p).collect()
    }
}

fn point(x: f64, y: f64, z: f64) -> Point {
    Point { x, y, z }
}

/// `/socrates/search_prior`: each area's outline shaded from grey (prior 0) to red (the most
/// likely area) with its label and probability, the candidates (yellow seen, orange asked, grey
/// ruled out or rejected, green confirmed) and the planned path in green. The first marker
/// deletes the previous set.
pub fn prior_markers(
    map: &AnnotatedMap,
    status: &MissionStatus,
    candidates: &Candidates,
    stamp_ns: u64,
) -> MarkerArray {
    let header = Header::new(stamp_ns, MAP_FRAME);
    let base = |id: i32, ns: &str, kind: i32| Marker {
        header: header.clone(),
        ns: ns.to_owned(),
        id,
        kind,
        action: Marker::ADD,
        pose: Pose { position: point(0.0, 0.0, 0.0), orientation: Quaternion::identity() },
        ..Marker::default()
    };
    let mut markers = vec![Marker { action: Marker::DELETEALL, ..base(0, "", 0) }];
    let p_max = status.prior.iter().map(|a| a.probability).fold(0.0, f64::max);
    let mut id = 0;
    for area in &map.areas {
        let p = status.prior.iter().find(|a| a.label == area.label).map_or(0.0, |a| a.probability);
        let heat = if p_max > 0.0 { (p / p_max) as f32 } else { 0.0 };
        let color = ColorRgba { r: 0.5 + 0.5 * heat, g: 0.5 * (1.0 - heat), b: 0.5 * (1.0 - heat), a: 1.0 };
        for poly in area.polygons() {
            id += 1;
            let mut points: Vec<Point> = poly.iter().map(|v| point(v[0], v[1], 0.05)).collect();
            points.extend(poly.first().map(|v| point(v[0], v[1], 0.05)));
            markers.push(Marker {
                scale: Vector3 { x: 0.05 + 0.1 * f64::from(heat), y: 0.0, z: 0.0 },
                color: color.clone(),
                points,
                ..base(id, "areas", Marker::LINE_STRIP)
            });
        }
        id += 1;
        let (ax, ay) = area.anchor();
        markers.push(Marker {
            pose: Pose { position: point(ax, ay, 0.5), orientation: Quaternion::identity() },
            scale: Vector3 { x: 0.0, y: 0.0, z: 0.3 },
            color: ColorRgba { a: 1.0, ..color },
            text: format!("{} {p:.2}", area.label),
            ..base(id, "labels", Marker::TEXT_VIEW_FACING)
        });
    }
    for (p, state) in &candidates.people {
        id += 1;
        let (r, g, b) = match state {
            CandidateState::Seen => (0.95, 0.85, 0.1),
            CandidateState::Asked => (1.0, 0.55, 0.0),
            CandidateState::RuledOut | CandidateState::Rejected => (0.5, 0.5, 0.5),
            CandidateState::Confirmed => (0.1, 0.85, 0.2),
        };
        markers.push(Marker {
            pose: Pose { position: point(p.x, p.y, 0.9), orientation: Quaternion::identity() },
            scale: Vector3 { x: 0.4, y: 0.4, z: 0.4 },
            color: ColorRgba { r, g, b, a: 0.9 },
            ..base(id, "candidates", Marker::SPHERE)
        });
    }
    if status.plan.len() >= 2 {
        markers.push(Marker {
            scale: Vector3 { x: 0.05, y: 0.0, z: 0.0 },
            color: ColorRgba { r: 0.1, g: 0.8, b: 0.2, a: 1.0 },
            points: status.plan.iter().map(|p| point(p.x, p.y, 0.1)).collect(),
            ..base(id + 1, "plan", Marker::LINE_STRIP)
        });
    }
    MarkerArray { markers }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use socrates_proto::Image;

    #[test]
    fn grid_cells_keep_their_place_and_meaning() {
        let cells = vec![Cell::Free, Cell::Occupied, Cell::Unknown, Cell::Free, Cell::Free, Cell::Occupied];
        let g = socrates_map::OccupancyGrid::from_cells(3, 2, 0.05, (-1.0, 2.0), cells).unwrap();
        let m = occupancy_grid(&g, 5);
        assert_eq!(m.data, vec![0, 100, -1, 0, 0, 100]);
        assert_eq!((m.info.width, m.info.height), (3, 2));
        assert_eq!((m.info.origin.position.x, m.info.origin.position.y), (-1.0, 2.0));
        assert_eq!(m.header.frame_id, "map");
    }

    #[test]
    fn no_return_is_infinity_and_angles_span_the_scan() {
        let scan = socrates_proto::LaserScan {
            pose: Pose2D::new(0.0, 0.0, 0.0),
            angle_min: -1.0,
            angle_increment: 0.5,
            range_max: 8.0,
            ranges: vec![1.0, 8.0, 2.5, 8.0, 3.0],
            stamp_ns: 2_000_000_001,
        };
        let m = laser_scan(&scan);
        assert_eq!(m.angle_max, 1.0);
        assert_eq!(m.ranges[0], 1.0);
        assert!(m.ranges[1].is_infinite() && m.ranges[3].is_infinite());
        assert_eq!(m.header.stamp, crate::msg::Time { sec: 2, nanosec: 1 });
    }

    #[test]
    fn raw_frames_become_jpeg_and_jpeg_passes_through() {
        let frame = |image| CameraFrame {
            image,
            depth: None,
            intrinsics: socrates_proto::CameraIntrinsics { fx: 100.0, fy: 100.0, cx: 8.0, cy: 8.0 },
            pose: Pose2D::new(0.0, 0.0, 0.0),
            stamp_ns: 1,
            sim_truth: None,
        };
        let raw = Image { encoding: ImageEncoding::Rgb8, width: 16, height: 16, data: vec![200; 16 * 16 * 3] };
        let c = compressed_image(&frame(raw)).unwrap();
        assert_eq!(c.format, "jpeg");
        assert_eq!(&c.data[..2], &[0xff, 0xd8]);
        let decoded = image::load_from_memory(&c.data).unwrap();
        assert_eq!((decoded.width(), decoded.height()), (16, 16));
        let jpeg = Image { encoding: ImageEncoding::Jpeg, width: 16, height: 16, data: c.data.clone() };
        assert_eq!(compressed_image(&frame(jpeg)).unwrap().data, c.data);
        let short = Image { encoding: ImageEncoding::Rgb8, width: 16, height: 16, data: vec![0; 10] };
        assert!(compressed_image(&frame(short)).is_err());
    }

    fn event(kind: EventKind, person: Option<(f64, f64)>) -> MissionEvent {
        MissionEvent {
            mission_id: "m".into(),
            severity: socrates_proto::Severity::Info,
            kind,
            message: String::new(),
            pose: None,
            person: person.map(|(x, y)| Pose2D::new(x, y, 0.0)),
            stamp_ns: 0,
        }
    }

    #[test]
    fn candidates_follow_what_the_search_made_of_each_person() {
        let mut c = Candidates::default();
        assert!(c.observe(&event(EventKind::PersonSeen, Some((1.0, 1.0)))));
        assert!(!c.observe(&event(EventKind::PersonSeen, Some((1.2, 1.0)))), "the same person, seen again");
        assert!(c.observe(&event(EventKind::PersonSeen, Some((4.0, 1.0)))));
        assert!(c.observe(&event(EventKind::FalseDetection, Some((1.1, 1.0)))));
        assert!(c.observe(&event(EventKind::Found, Some((4.0, 1.1)))));
        assert!(!c.observe(&event(EventKind::Frontier, Some((9.0, 9.0)))), "not about a person");
        assert!(!c.observe(&event(EventKind::PersonSeen, None)));
        let states: Vec<_> = c.people.iter().map(|(_, s)| *s).collect();
        assert_eq!(states, [CandidateState::Rejected, CandidateState::Confirmed]);
        assert_eq!(c.confirmed(), [Pose2D::new(4.0, 1.1, 0.0)]);
    }

    #[test]
    fn the_robot_and_confirmed_people_are_frames() {
        let tf = pose_tf(&Pose2D::new(1.0, 2.0, 0.3), 9, &[Pose2D::new(4.0, 5.0, 0.0)]);
        let names: Vec<_> =
            tf.transforms.iter().map(|t| (t.header.frame_id.as_str(), t.child_frame_id.as_str())).collect();
        assert_eq!(names, [("map", "odom"), ("odom", "base_link"), ("map", "person_1")]);
        assert_eq!(tf.transforms[1].transform.translation.x, 1.0);
        assert!((tf.transforms[1].transform.rotation.yaw() - 0.3).abs() < 1e-12);
    }
}
