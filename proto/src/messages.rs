//! Every message the services exchange. Units: metres, radians, seconds unless a field's name
//! says otherwise (`_ms`, `_ns`, `_deg`). Poses are in the map frame: x right, y up, θ
//! counter-clockwise from +x, as in ROS `map`.

use serde::{Deserialize, Serialize};

use crate::codec::Message;

fn finite(name: &str, values: &[f64]) -> Result<(), String> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(format!("{name} has a non-finite value"))
    }
}

fn non_empty(name: &str, text: &str, max: usize) -> Result<(), String> {
    let t = text.trim();
    if t.is_empty() {
        Err(format!("{name} is empty"))
    } else if t.len() > max {
        Err(format!("{name} is {} bytes, over the {max}-byte limit", t.len()))
    } else {
        Ok(())
    }
}

/// Longest free text (appearance, clue) accepted anywhere.
pub const MAX_TEXT_BYTES: usize = 2048;

// ---------------------------------------------------------------- geometry

/// A planar pose in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2D {
    pub x: f64,
    pub y: f64,
    /// Heading, radians, counter-clockwise from +x.
    pub theta: f64,
}

impl Pose2D {
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
    /// Euclidean distance between the positions.
    pub fn distance(&self, other: &Pose2D) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
    fn check(&self, name: &str) -> Result<(), String> {
        finite(name, &[self.x, self.y, self.theta])
    }
}

/// Planar body-frame velocity: forward `vx`, left `vy` (m/s), counter-clockwise `omega` (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist2D {
    pub vx: f64,
    pub vy: f64,
    pub omega: f64,
}

impl Twist2D {
    pub const ZERO: Twist2D = Twist2D { vx: 0.0, vy: 0.0, omega: 0.0 };
    fn check(&self, name: &str) -> Result<(), String> {
        finite(name, &[self.vx, self.vy, self.omega])
    }
}

/// An axis-aligned box in image pixels, `x1 < x2`, `y1 < y2`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BoundingBox {
    pub x1: f32,
    pub y1: f32,
    pub x2: f32,
    pub y2: f32,
}

impl BoundingBox {
    pub fn width(&self) -> f32 {
        self.x2 - self.x1
    }
    pub fn height(&self) -> f32 {
        self.y2 - self.y1
    }
    fn check(&self, name: &str) -> Result<(), String> {
        let v = [self.x1, self.y1, self.x2, self.y2].map(f64::from);
        finite(name, &v)?;
        if self.x2 < self.x1 || self.y2 < self.y1 {
            return Err(format!("{name} has its corners swapped"));
        }
        Ok(())
    }
}

// ---------------------------------------------------------------- robot

/// Who sends a velocity command. The robot's command mux lets one source drive at a time: a
/// higher one (later in this list) takes over at once, a lower one is refused while the
/// holder's commands keep coming and for a hold time after (docs/robot.md). The E-stop is not a
/// source: it is [`RobotControl`], above all of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum CommandSource {
    /// Anything else (scripts, tools).
    Other,
    /// The search's navigation (and `socrates goto`).
    Navigation,
    /// The approach's controller.
    Approach,
    /// A person driving by hand: the console's joystick, `approach record --teleop`.
    Teleop,
}

impl CommandSource {
    pub fn name(self) -> &'static str {
        match self {
            Self::Other => "other",
            Self::Navigation => "navigation",
            Self::Approach => "approach",
            Self::Teleop => "teleop",
        }
    }
}

impl std::fmt::Display for CommandSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // `pad`, so that a width (`{:<18}`) lines up the names in logs.
        f.pad(self.name())
    }
}

/// A velocity command. The robot applies it for at most `ttl_ms` after it arrives (and never
/// longer than its own deadman, 300 ms by default), then stops: safety never trusts the network.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VelocityCommand {
    pub twist: Twist2D,
    /// How long the command stays valid after it is received, milliseconds.
    pub ttl_ms: u32,
    /// Who sends it (for the robot's command mux).
    pub source: CommandSource,
}

impl VelocityCommand {
    pub fn new(source: CommandSource, twist: Twist2D, ttl_ms: u32) -> Self {
        Self { twist, ttl_ms, source }
    }
}

impl Message for VelocityCommand {
    const KIND: &'static str = "VelocityCommand";
    const MAX_BYTES: usize = 256;
    fn validate(&self) -> Result<(), String> {
        self.twist.check("twist")
    }
}

/// Commands that change the robot's safety state. They bypass every planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum RobotControl {
    /// Stop now and refuse motion until [`RobotControl::Reset`].
    EStop { reason: String },
    /// Clear a latched E-stop.
    Reset,
}

impl Message for RobotControl {
    const KIND: &'static str = "RobotControl";
    const MAX_BYTES: usize = 4096;
}

/// The robot's state, published at ≥ 20 Hz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    pub pose: Pose2D,
    /// Body-frame velocity actually applied.
    pub velocity: Twist2D,
    /// E-stop latched.
    pub estopped: bool,
    /// A fresh velocity command is being applied (false: the deadman has stopped the robot).
    pub command_fresh: bool,
    /// The last step was blocked by an obstacle.
    pub bumped: bool,
    /// Distance travelled since start, metres.
    pub odometer_m: f64,
    /// Backend name (`sim`, `spot`).
    pub backend: String,
    /// Backend time of this state, nanoseconds.
    pub stamp_ns: u64,
    /// Who holds the command mux (drives the robot), if anyone.
    pub driver: Option<CommandSource>,
    /// Velocity commands refused since start because another source held the robot.
    pub refused_commands: u64,
    /// The collision monitor cut the last command to zero: an obstacle this far ahead of the
    /// robot's centre, metres.
    pub blocked_m: Option<f64>,
}

impl Message for RobotState {
    const KIND: &'static str = "RobotState";
    const MAX_BYTES: usize = 1024;
    fn validate(&self) -> Result<(), String> {
        self.pose.check("pose")?;
        self.velocity.check("velocity")?;
        finite("odometer_m", &[self.odometer_m])?;
        finite("blocked_m", &[self.blocked_m.unwrap_or(0.0)])
    }
}

/// A navigation goal for the robot's local controller (`socrates goto`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavGoal {
    pub goal: Pose2D,
    /// Accept the goal within this distance, metres.
    pub tolerance_m: f64,
}

impl Message for NavGoal {
    const KIND: &'static str = "NavGoal";
    const MAX_BYTES: usize = 256;
    fn validate(&self) -> Result<(), String> {
        self.goal.check("goal")?;
        finite("tolerance_m", &[self.tolerance_m])
    }
}

// ---------------------------------------------------------------- sensors

/// How [`Image::data`] is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ImageEncoding {
    /// Row-major 8-bit RGB, `width * height * 3` bytes.
    Rgb8,
    /// A JPEG file.
    Jpeg,
    /// A PNG file.
    Png,
}

/// An image, raw or compressed.
#[derive(Clone, PartialEq, Serialize, Deserialize)]
pub struct Image {
    pub encoding: ImageEncoding,
    pub width: u32,
    pub height: u32,
    #[serde(with = "serde_bytes_compat")]
    pub data: Vec<u8>,
}

impl std::fmt::Debug for Image {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Image")
            .field("encoding", &self.encoding)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("bytes", &self.data.len())
            .finish()
    }
}

impl Image {
    fn check(&self) -> Result<(), String> {
        if self.encoding == ImageEncoding::Rgb8 {
            let expected = self.width as usize * self.height as usize * 3;
            if self.data.len() != expected {
                return Err(format!(
                    "Rgb8 image {}x{} needs {expected} bytes, has {}",
                    self.width,
                    self.height,
                    self.data.len()
                ));
            }
        }
        Ok(())
    }
}

/// Serialises `Vec<u8>` as one length-prefixed byte string instead of a sequence of varints.
mod serde_bytes_compat {
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(v)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Vec<u8>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a byte string")
            }
            fn visit_bytes<E>(self, v: &[u8]) -> Result<Vec<u8>, E> {
                Ok(v.to_vec())
            }
            fn visit_byte_buf<E>(self, v: Vec<u8>) -> Result<Vec<u8>, E> {
                Ok(v)
            }
        }
        d.deserialize_byte_buf(V)
    }
}

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// A depth image aligned with the RGB image, millimetres (0 = no return).
#[derive(Clone, PartialEq, Serialize, Deserialize)]
pub struct DepthImage {
    pub width: u32,
    pub height: u32,
    pub millimetres: Vec<u16>,
}

impl std::fmt::Debug for DepthImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "DepthImage({}x{})", self.width, self.height)
    }
}

/// Ground-truth attributes of a person, as a scenario file states them.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PersonAttributes {
    /// Upper-body colour name from the documented palette (`white`, `striped` is a pattern).
    pub upper_colour: String,
    /// Garment word (`shirt`, `sweater`, `jacket`...).
    pub upper_garment: String,
    /// `plain`, `striped`, ...
    pub pattern: String,
    /// Hair colour name (`black`, `brown`, `blonde`, `gray`, `white`, `red`).
    pub hair_colour: String,
    /// Headwear, if any (`cap`, `hat`, `beanie`).
    pub hat: Option<String>,
}

/// A person the simulator drew into a frame. Present only on simulator frames: perception's sim
/// oracle is the one reader, and nothing else may use it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimPersonInView {
    pub person_id: String,
    /// Where the person is drawn, pixels.
    pub bbox: BoundingBox,
    /// Distance from the camera, metres.
    pub distance_m: f64,
    /// Bearing from the optical axis, radians (positive: to the left).
    pub bearing_rad: f64,
    /// Share of the person's columns not hidden by walls or other people.
    pub visible_fraction: f32,
    /// The person's heading relative to the camera: 0 = facing the camera, radians.
    pub facing_rad: f64,
    pub attributes: PersonAttributes,
}

/// A camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraFrame {
    pub image: Image,
    pub depth: Option<DepthImage>,
    pub intrinsics: CameraIntrinsics,
    /// Camera pose in the map at capture time.
    pub pose: Pose2D,
    /// Capture time, nanoseconds (backend clock).
    pub stamp_ns: u64,
    /// Ground truth of the people in view — **simulator frames only**; `None` on real cameras.
    pub sim_truth: Option<Vec<SimPersonInView>>,
}

impl Message for CameraFrame {
    const KIND: &'static str = "CameraFrame";
    const MAX_BYTES: usize = crate::codec::MAX_PAYLOAD_BYTES;
    fn validate(&self) -> Result<(), String> {
        self.pose.check("pose")?;
        self.image.check()?;
        if let Some(d) = &self.depth {
            if d.millimetres.len() != d.width as usize * d.height as usize {
                return Err("depth size does not match its dimensions".into());
            }
        }
        Ok(())
    }
}

/// A planar laser scan, counter-clockwise from `angle_min` in the robot frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    /// Sensor pose in the map at capture time.
    pub pose: Pose2D,
    pub angle_min: f64,
    pub angle_increment: f64,
    pub range_max: f64,
    /// Ranges, metres; `range_max` means no return.
    pub ranges: Vec<f32>,
    pub stamp_ns: u64,
}

impl Message for LaserScan {
    const KIND: &'static str = "LaserScan";
    const MAX_BYTES: usize = 256 * 1024;
    fn validate(&self) -> Result<(), String> {
        self.pose.check("pose")?;
        finite("scan angles", &[self.angle_min, self.angle_increment, self.range_max])
    }
}

// ---------------------------------------------------------------- perception

/// An image for perception, with the simulator's ground truth when it came from the simulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerceptionInput {
    pub image: Image,
    pub sim_truth: Option<Vec<SimPersonInView>>,
}

/// One detected person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonDetection {
    pub bbox: BoundingBox,
    /// Detector confidence in [0, 1].
    pub score: f32,
}

/// One measured piece of evidence behind an appearance answer ("upper: white 0.82").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evidence {
    /// What was checked (`upper_colour`, `hair_colour`, `hat`, `pattern`, `garment`).
    pub attribute: String,
    /// What the description asked for.
    pub wanted: String,
    /// What was measured.
    pub measured: String,
    /// Where it was measured (`torso`, `hair`, `head top`...).
    pub region: String,
    /// Agreement in [0, 1].
    pub score: f32,
    /// False when the description used a word this model cannot check.
    pub verifiable: bool,
}

/// A person's colours by region as perception measured them: each region's colour names with
/// their shares of its pixels (the offline models: torso, below the torso, hair; the simulator's
/// oracle: its perceived truth). What re-identifies a person across sightings without a model
/// (`socrates_search::reid`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ColourSignature {
    pub regions: Vec<RegionColours>,
}

/// One region of a [`ColourSignature`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionColours {
    /// `torso`, `below torso`, `hair`, ... (compared only with the same region).
    pub region: String,
    /// `(colour name, share)`, largest first; the shares sum to at most 1.
    pub shares: Vec<(String, f32)>,
}

/// The answer to "Is a person [appearance]?" for one person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AppearanceAnswer {
    pub matches: bool,
    /// Calibrated score in [0, 1]; `matches` is `score >= t_c`.
    pub score: f32,
    /// The person the answer is about.
    pub bbox: Option<BoundingBox>,
    pub evidence: Vec<Evidence>,
    /// The person's colours by region, whatever the description asked (`None` from a backend
    /// that does not measure them).
    pub signature: Option<ColourSignature>,
}

/// Face orientation of one person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gaze {
    pub face: BoundingBox,
    /// Head yaw, degrees, 0 = facing the camera.
    pub yaw_deg: f32,
    /// The paper's rule: |yaw| < 40°.
    pub looking_at_robot: bool,
}

/// A request to the perception service. One request may carry a batch of images.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PerceptionRequest {
    /// Find every person in each image.
    Detect { inputs: Vec<PerceptionInput> },
    /// Check one appearance text against each image (or the given person box in it).
    Appearance { inputs: Vec<PerceptionInput>, person: Option<BoundingBox>, appearance: String },
    /// Describe the person (box) in each image in one sentence.
    Caption { inputs: Vec<PerceptionInput>, person: Option<BoundingBox>, area: Option<String> },
    /// Head yaw of the person (box) in each image.
    Gaze { inputs: Vec<PerceptionInput>, person: Option<BoundingBox> },
}

impl Message for PerceptionRequest {
    const KIND: &'static str = "PerceptionRequest";
    const MAX_BYTES: usize = crate::codec::MAX_PAYLOAD_BYTES;
    fn validate(&self) -> Result<(), String> {
        let (inputs, person) = match self {
            Self::Detect { inputs } => (inputs, None),
            Self::Appearance { inputs, person, appearance } => {
                non_empty("appearance", appearance, MAX_TEXT_BYTES)?;
                (inputs, person.as_ref())
            }
            Self::Caption { inputs, person, .. } | Self::Gaze { inputs, person } => (inputs, person.as_ref()),
        };
        if inputs.is_empty() {
            return Err("no images in the request".into());
        }
        if let Some(b) = person {
            b.check("person")?;
        }
        inputs.iter().try_for_each(|i| i.image.check())
    }
}

/// Why perception could not answer for one image.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum PerceptionErrorKind {
    /// The bytes are not a decodable image.
    CorruptImage,
    /// Zero-size or larger than the service accepts.
    ImageSize,
    /// An encoding the backend cannot read.
    UnsupportedFormat,
    /// The appearance text is empty or too long.
    BadText,
    /// The person box lies outside the image.
    BoxOutsideImage,
    /// The backend failed (model error, VLM server down).
    Backend,
}

/// A typed perception failure.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PerceptionError {
    pub kind: PerceptionErrorKind,
    pub message: String,
}

/// Per-image results of a [`PerceptionRequest`], in request order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PerceptionReply {
    Detect(Vec<Result<Vec<PersonDetection>, PerceptionError>>),
    Appearance(Vec<Result<AppearanceAnswer, PerceptionError>>),
    Caption(Vec<Result<String, PerceptionError>>),
    Gaze(Vec<Result<Option<Gaze>, PerceptionError>>),
    /// The whole request was refused.
    Refused(PerceptionError),
}

impl Message for PerceptionReply {
    const KIND: &'static str = "PerceptionReply";
    const MAX_BYTES: usize = 4 * 1024 * 1024;
}

// ---------------------------------------------------------------- mission

/// Search strategy (paper Table II).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SearchMethod {
    /// Distance-only cost, direct search (CoW).
    Cow,
    /// Distance-only cost, indirect search.
    CowIndirect,
    /// Language prior, direct search.
    KnowledgePrior,
    /// Language prior and indirect search (the paper's method).
    Socrates,
}

/// Approach strategy (paper Table III).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ApproachMethod {
    Baseline,
    Lfd,
    Kd,
    Hybrid,
}

/// What the user asks for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionRequest {
    /// Chosen by the caller; unique per mission.
    pub mission_id: String,
    /// Appearance t1, e.g. "wearing a white shirt with black hair".
    pub appearance: String,
    /// Location clue t2, e.g. "student that works with robots".
    pub clue: String,
    /// Map name (folder name under the maps directory).
    pub map: String,
    pub search: SearchMethod,
    pub approach: ApproachMethod,
}

/// Commands to the mission service (a query; the reply is a [`MissionReply`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MissionCommand {
    Start(MissionRequest),
    Cancel { mission_id: String },
    Pause { mission_id: String },
    Resume { mission_id: String },
}

impl Message for MissionCommand {
    const KIND: &'static str = "MissionCommand";
    const MAX_BYTES: usize = 16 * 1024;
    fn validate(&self) -> Result<(), String> {
        match self {
            Self::Start(r) => {
                non_empty("mission_id", &r.mission_id, 128)?;
                non_empty("appearance", &r.appearance, MAX_TEXT_BYTES)?;
                non_empty("clue", &r.clue, MAX_TEXT_BYTES)?;
                non_empty("map", &r.map, 256)
            }
            Self::Cancel { mission_id } | Self::Pause { mission_id } | Self::Resume { mission_id } => {
                non_empty("mission_id", mission_id, 128)
            }
        }
    }
}

/// The mission service's answer to a [`MissionCommand`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MissionReply {
    Accepted { mission_id: String },
    Rejected { reason: String },
}

impl Message for MissionReply {
    const KIND: &'static str = "MissionReply";
    const MAX_BYTES: usize = 16 * 1024;
}

/// Walk up to a confirmed person: the search service's hand-off to the approach service.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ApproachRequest {
    pub mission_id: String,
    /// Map name (folder under the maps directory), for the occupancy grid.
    pub map: String,
    /// The person, map frame; `theta` is where they face.
    pub person: Pose2D,
    /// They looked at the robot (perception's |yaw| < 40° rule).
    pub gaze: bool,
    /// Captions of the person, for the knowledge-distillation prompt (may be empty).
    pub captions: Vec<String>,
    pub method: ApproachMethod,
}

/// Commands to the approach service.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ApproachCommand {
    Start(ApproachRequest),
    /// A fresher estimate of where the person is; the approach re-plans if they moved.
    UpdatePerson {
        mission_id: String,
        person: Pose2D,
    },
    Cancel {
        mission_id: String,
    },
}

impl Message for ApproachCommand {
    const KIND: &'static str = "ApproachCommand";
    const MAX_BYTES: usize = 64 * 1024;
    fn validate(&self) -> Result<(), String> {
        match self {
            Self::Start(r) => {
                non_empty("mission_id", &r.mission_id, 256)?;
                non_empty("map", &r.map, 256)?;
                r.person.check("person")?;
                if r.captions.len() > 16 {
                    return Err(format!("{} captions; at most 16", r.captions.len()));
                }
                r.captions.iter().try_for_each(|c| non_empty("caption", c, MAX_TEXT_BYTES))
            }
            Self::UpdatePerson { person, .. } => person.check("person"),
            Self::Cancel { .. } => Ok(()),
        }
    }
}

/// Where the robot ended relative to where the person faces: front within 45° of their facing
/// direction, back beyond 120°, side between. Written as `front`, `side`, `back`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ApproachSide {
    Front,
    Side,
    Back,
}

impl ApproachSide {
    /// The side of a robot at `bearing` (radians, person frame: 0 straight ahead of them).
    pub fn of(bearing: f64) -> Self {
        let b = bearing.abs().to_degrees();
        if b < 45.0 {
            Self::Front
        } else if b <= 120.0 {
            Self::Side
        } else {
            Self::Back
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Front => "front",
            Self::Side => "side",
            Self::Back => "back",
        }
    }
}

impl std::fmt::Display for ApproachSide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // `pad`, so that a width (`{:<18}`) lines up the names in logs.
        f.pad(self.name())
    }
}

/// How an approach went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ApproachResult {
    pub mission_id: String,
    /// Distance from the robot's centre to the person's at the end, metres.
    pub final_distance_m: f64,
    /// Where the robot ended relative to the person's facing.
    pub side: ApproachSide,
    pub path_length_m: f64,
    pub duration_s: f64,
    pub replans: u32,
    /// Which reward was planned on, and why (e.g. "learned reward alone: no LLM configured").
    pub reward: String,
}

/// The approach service's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ApproachReply {
    /// Within reach, facing the person.
    Arrived(ApproachResult),
    /// Started but did not arrive (no path, E-stop, timeout, cancelled).
    Failed { reason: String },
    /// Not started (busy, unknown map, bad request).
    Rejected { reason: String },
    /// Acknowledges `UpdatePerson` and `Cancel`.
    Ok,
}

impl Message for ApproachReply {
    const KIND: &'static str = "ApproachReply";
    const MAX_BYTES: usize = 16 * 1024;
}

/// Where a mission is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MissionPhase {
    Idle,
    /// Computing the search prior.
    Planning,
    /// Driving to the next area.
    GlobalSearch {
        area: String,
    },
    /// Looking for people inside an area.
    LocalSearch {
        area: String,
    },
    /// Moving to a viewpoint and checking a candidate's appearance.
    Verifying,
    /// Waiting for the operator's answer.
    AwaitingOperator,
    /// Walking up to the confirmed person.
    Approaching,
    Paused,
    Succeeded,
    Failed {
        reason: String,
    },
    Cancelled,
}

/// Where the search prior came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PriorSource {
    /// M answers of an LLM, word-embedding similarity.
    Llm,
    /// Embedding similarity between clue and labels (no LLM configured, or it failed).
    Embedding,
    /// No prior (CoW): every area equal.
    Uniform,
}

/// Search prior for one area label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AreaPrior {
    pub label: String,
    pub probability: f64,
}

/// Mission state, published on change and at 2 Hz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionStatus {
    pub mission_id: String,
    pub phase: MissionPhase,
    pub prior_source: Option<PriorSource>,
    pub prior: Vec<AreaPrior>,
    pub path_length_m: f64,
    pub false_detections: u32,
    /// Waypoints visited so far.
    pub waypoints: Vec<Pose2D>,
    /// Current planned path.
    pub plan: Vec<Pose2D>,
    pub stamp_ns: u64,
}

impl Message for MissionStatus {
    const KIND: &'static str = "MissionStatus";
    const MAX_BYTES: usize = 1024 * 1024;
}

/// How much attention an event needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Severity {
    Info,
    Warning,
    Error,
}

/// What a mission event reports. JSON, logs and the console write it as its snake_case name
/// (`area_selected`); the wire carries the variant (a new kind is a wire-version bump).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The prior over the areas, and where it came from.
    Prior,
    /// Which prior the search uses (LLM, embedding, uniform).
    PriorSource,
    /// The LLM failed: the embedding prior stands in.
    PriorFallback,
    /// The next area to search.
    AreaSelected,
    /// An area with no reachable point.
    AreaUnreachable,
    /// An area searched to the end.
    AreaExhausted,
    /// An area searched in vain: its prior lowered.
    Posterior,
    /// Exploring towards a frontier.
    Frontier,
    /// A goal that cannot be reached.
    Unreachable,
    /// A person stands in the way and is asked to make way.
    MakeWay,
    /// A person in view.
    PersonSeen,
    /// An appearance check from where the person was seen.
    FirstLook,
    /// A second look from a better viewpoint.
    SecondLook,
    /// Second looks put off until the area is covered.
    SecondLooksDeferred,
    /// A second pass over the areas.
    SecondPass,
    /// An area searched again.
    SearchAgain,
    /// The person is not in view from the viewpoint.
    Lost,
    /// The appearance check's score and evidence.
    Appearance,
    /// A candidate ruled out by appearance.
    RuledOut,
    /// A perception request failed.
    Perception,
    /// Perception does not answer: the mission waits for it.
    PerceptionDown,
    /// The operator asked "is this the person?".
    OperatorQuestion,
    /// The operator said yes.
    OperatorAnswer,
    /// The operator said no.
    FalseDetection,
    /// Nobody answered in time.
    OperatorTimeout,
    /// The operator who was asked went away: asked again.
    OperatorLost,
    /// Asking the operator failed.
    Operator,
    /// Confirmed from afar: moving closer.
    ClosingIn,
    /// The person confirmed.
    Found,
    /// The mission failed.
    Failed,
    /// The mission cancelled.
    Cancelled,
    /// Which reward the approach plans on.
    ApproachReward,
    /// The approach's plan.
    ApproachPlan,
    /// The person moved: the approach re-planned.
    ApproachReplan,
    /// The approach arrived (the approach service's own event).
    Approached,
    /// Within reach: the mission succeeded.
    ApproachDone,
    /// The approach did not arrive.
    ApproachFailed,
}

impl EventKind {
    /// Every kind, in declaration order.
    pub const ALL: [Self; 37] = [
        Self::Prior,
        Self::PriorSource,
        Self::PriorFallback,
        Self::AreaSelected,
        Self::AreaUnreachable,
        Self::AreaExhausted,
        Self::Posterior,
        Self::Frontier,
        Self::Unreachable,
        Self::MakeWay,
        Self::PersonSeen,
        Self::FirstLook,
        Self::SecondLook,
        Self::SecondLooksDeferred,
        Self::SecondPass,
        Self::SearchAgain,
        Self::Lost,
        Self::Appearance,
        Self::RuledOut,
        Self::Perception,
        Self::PerceptionDown,
        Self::OperatorQuestion,
        Self::OperatorAnswer,
        Self::FalseDetection,
        Self::OperatorTimeout,
        Self::OperatorLost,
        Self::Operator,
        Self::ClosingIn,
        Self::Found,
        Self::Failed,
        Self::Cancelled,
        Self::ApproachReward,
        Self::ApproachPlan,
        Self::ApproachReplan,
        Self::Approached,
        Self::ApproachDone,
        Self::ApproachFailed,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Prior => "prior",
            Self::PriorSource => "prior_source",
            Self::PriorFallback => "prior_fallback",
            Self::AreaSelected => "area_selected",
            Self::AreaUnreachable => "area_unreachable",
            Self::AreaExhausted => "area_exhausted",
            Self::Posterior => "posterior",
            Self::Frontier => "frontier",
            Self::Unreachable => "unreachable",
            Self::MakeWay => "make_way",
            Self::PersonSeen => "person_seen",
            Self::FirstLook => "first_look",
            Self::SecondLook => "second_look",
            Self::SecondLooksDeferred => "second_looks_deferred",
            Self::SecondPass => "second_pass",
            Self::SearchAgain => "search_again",
            Self::Lost => "lost",
            Self::Appearance => "appearance",
            Self::RuledOut => "ruled_out",
            Self::Perception => "perception",
            Self::PerceptionDown => "perception_down",
            Self::OperatorQuestion => "operator_question",
            Self::OperatorAnswer => "operator_answer",
            Self::FalseDetection => "false_detection",
            Self::OperatorTimeout => "operator_timeout",
            Self::OperatorLost => "operator_lost",
            Self::Operator => "operator",
            Self::ClosingIn => "closing_in",
            Self::Found => "found",
            Self::Failed => "failed",
            Self::Cancelled => "cancelled",
            Self::ApproachReward => "approach_reward",
            Self::ApproachPlan => "approach_plan",
            Self::ApproachReplan => "approach_replan",
            Self::Approached => "approached",
            Self::ApproachDone => "approach_done",
            Self::ApproachFailed => "approach_failed",
        }
    }

    /// The kind named `name` (as [`Self::name`] writes it).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl std::fmt::Display for EventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // `pad`, so that a width (`{:<18}`) lines up the names in logs.
        f.pad(self.name())
    }
}

/// Something that happened during a mission (for the console's timeline and the mission log).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionEvent {
    pub mission_id: String,
    pub severity: Severity,
    pub kind: EventKind,
    pub message: String,
    /// The robot's pose when it happened.
    pub pose: Option<Pose2D>,
    /// Where the person the event is about stands (seen, ruled out, asked about, rejected,
    /// confirmed), when it is about one; heading 0.
    pub person: Option<Pose2D>,
    pub stamp_ns: u64,
}

impl Message for MissionEvent {
    const KIND: &'static str = "MissionEvent";
    const MAX_BYTES: usize = 64 * 1024;
}

/// "Is this the person?" — asked of the operator as a query; the reply is an [`OperatorAnswer`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatorQuestion {
    pub question_id: String,
    pub mission_id: String,
    pub appearance: String,
    /// The candidate, cropped from the camera frame.
    pub crop: Image,
    pub score: f32,
    pub evidence: Vec<Evidence>,
    /// Where the candidate is estimated to stand.
    pub candidate_pose: Option<Pose2D>,
}

impl Message for OperatorQuestion {
    const KIND: &'static str = "OperatorQuestion";
    const MAX_BYTES: usize = 16 * 1024 * 1024;
}

/// The operator's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatorAnswer {
    pub question_id: String,
    pub is_target: bool,
    /// Who answered (console user, `cli`, `sim`).
    pub operator: String,
}

impl Message for OperatorAnswer {
    const KIND: &'static str = "OperatorAnswer";
    const MAX_BYTES: usize = 4096;
}

// ---------------------------------------------------------------- health

/// Coarse health of a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum HealthState {
    Starting,
    Ready,
    /// Serving, but something it depends on is missing (LLM unreachable, camera stale...).
    Degraded,
    Stopping,
}

/// Published by every service on start, on change and every few seconds. Liveliness tokens say
/// whether a service is there; this says how it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServiceHealth {
    pub service: String,
    pub instance: String,
    pub state: HealthState,
    pub detail: String,
    /// Messages rejected by the codec since start.
    pub rejected_messages: u64,
    pub stamp_ns: u64,
}

impl Message for ServiceHealth {
    const KIND: &'static str = "ServiceHealth";
    const MAX_BYTES: usize = 16 * 1024;
}
