//! A pinhole RGB-D camera for the simulator, rendered column by column: one grid ray per image
//! column gives the wall depth (a z-buffer), walls/floor/ceiling are shaded by depth, and people
//! are drawn as upright billboards (painted figures, or photo sprites) where they are nearer than
//! the wall. Each frame carries the ground truth of the people in view (simulator frames only).

use socrates_proto::{
    BoundingBox, CameraFrame, CameraIntrinsics, DepthImage, Image, ImageEncoding, Pose2D, SimPersonInView,
};

use super::{SimPerson, SimWorld};
use socrates_map::palette;

/// Camera settings.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraConfig {
    pub width: u32,
    pub height: u32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Nothing beyond this is drawn or reported, metres.
    pub range_m: f64,
    /// Height of the optical centre above the floor, metres (Spot's front cameras: ~0.7; a
    /// mast-mounted OAK-D: ~1.0).
    pub mount_height_m: f64,
    /// `Rgb8` (in-process default) or `Jpeg` (over a real network).
    pub encoding: ImageEncoding,
    /// Attach a depth image.
    pub depth: bool,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            hfov_deg: 90.0,
            range_m: 8.0,
            mount_height_m: 1.0,
            encoding: ImageEncoding::Rgb8,
            depth: true,
        }
    }
}

impl CameraConfig {
    pub fn intrinsics(&self) -> CameraIntrinsics {
        let fx = f64::from(self.width) / 2.0 / (self.hfov_deg.to_radians() / 2.0).tan();
        CameraIntrinsics { fx, fy: fx, cx: f64::from(self.width) / 2.0, cy: f64::from(self.height) / 2.0 }
    }
}

const WALL_HEIGHT_M: f64 = 2.4;
const SKIN: [u8; 3] = [224, 172, 140];
const TROUSERS: [u8; 3] = [45, 55, 80];

fn shade(c: [u8; 3], k: f64) -> [u8; 3] {
    c.map(|v| (f64::from(v) * k).clamp(0.0, 255.0) as u8)
}

fn wrap(a: f64) -> f64 {
    let t = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
    t - std::f64::consts::PI
}

/// A person projected into the image.
struct Projected {
    /// A copy: the walkers move on while the frame is drawn.
    person: SimPerson,
    /// Forward distance (depth), metres.
    z: f64,
    lateral: f64,
    u_centre: f64,
    half_width: f64,
    v_top: f64,
    v_floor: f64,
    /// Extra height above the head for a hat, pixels.
    hat_px: f64,
    facing: f64,
}

/// What the camera sees geometrically: wall depth per column and the people in front of it,
/// farthest first.
struct Scene {
    wall_z: Vec<f64>,
    projected: Vec<Projected>,
    /// Nearest person depth per column, for occlusion between people.
    person_z: Vec<f64>,
}

fn project(world: &SimWorld, pose: Pose2D) -> Scene {
    let cfg = &world.camera;
    let w = cfg.width.max(1) as usize;
    let k = cfg.intrinsics();
    let cam_h = cfg.mount_height_m;
    let range = cfg.range_m;
    // Walls: one ray per column.
    let mut wall_z = vec![f64::INFINITY; w];
    for (u, z) in wall_z.iter_mut().enumerate() {
        let a = ((k.cx - (u as f64 + 0.5)) / k.fx).atan();
        let d = world.map.grid.ray_cast(pose.x, pose.y, pose.theta + a, range);
        *z = if d >= range { f64::INFINITY } else { (d * a.cos()).max(0.05) };
    }
    let (c, s) = (pose.theta.cos(), pose.theta.sin());
    let people = world.people();
    let mut projected: Vec<Projected> = people
        .iter()
        .filter_map(|p| {
            let (dx, dy) = (p.pose.x - pose.x, p.pose.y - pose.y);
            let z = dx * c + dy * s;
            let lateral = -dx * s + dy * c;
            if z < 0.3 || dx.hypot(dy) > range {
                return None;
            }
            let u_centre = k.cx - k.fx * lateral / z;
            let v_floor = k.cy + k.fy * cam_h / z;
            let v_top = k.cy - k.fy * (p.height() - cam_h) / z;
            let half_width = match &p.sprite {
                Some(sp) => (v_floor - v_top) * f64::from(sp.image.width()) / f64::from(sp.image.height().max(1)) / 2.0,
                None => k.fx * 0.25 / z,
            };
            let hat_px = if p.attributes.hat.is_some() && p.sprite.is_none() { 0.08 * (v_floor - v_top) } else { 0.0 };
            let facing = wrap(p.pose.theta - (-dy).atan2(-dx));
            Some(Projected { person: p.clone(), z, lateral, u_centre, half_width, v_top, v_floor, hat_px, facing })
        })
        .collect();
    projected.sort_by(|a, b| b.z.partial_cmp(&a.z).unwrap_or(std::cmp::Ordering::Equal));
    let mut person_z = vec![f64::INFINITY; w];
    for p in &projected {
        for u in column_range(p, w) {
            person_z[u] = person_z[u].min(p.z);
        }
    }
    Scene { wall_z, projected, person_z }
}

/// The ground truth of one projected person, if any of it is visible.
fn truth_of(p: &Projected, scene: &Scene, w: usize, h: usize) -> Option<SimPersonInView> {
    let cols = column_range(p, w);
    let total = ((p.u_centre + p.half_width).ceil() - (p.u_centre - p.half_width).floor()).max(1.0);
    let visible = cols.filter(|&u| p.z < scene.wall_z[u] && p.z <= scene.person_z[u]).count();
    let frac = (visible as f64 / total).min(1.0) as f32;
    let x1 = (p.u_centre - p.half_width).max(0.0) as f32;
    let x2 = (p.u_centre + p.half_width).min(w as f64) as f32;
    let y1 = (p.v_top - p.hat_px).max(0.0) as f32;
    let y2 = p.v_floor.min(h as f64) as f32;
    (frac > 0.0 && x2 > x1 && y2 > y1).then(|| SimPersonInView {
        person_id: p.person.id.clone(),
        bbox: BoundingBox { x1, y1, x2, y2 },
        distance_m: p.z.hypot(p.lateral),
        bearing_rad: p.lateral.atan2(p.z),
        visible_fraction: frac,
        facing_rad: p.facing,
        attributes: p.person.attributes.clone(),
    })
}

/// The ground truth the camera would report from `pose`, without drawing a pixel: for
/// fast-forward benchmarks. The frame's image is a 1x1 placeholder; boxes, intrinsics and
/// `sim_truth` are those of a full frame.
pub fn observe(world: &SimWorld, pose: Pose2D, stamp_ns: u64) -> CameraFrame {
    let cfg = &world.camera;
    let (w, h) = (cfg.width.max(1) as usize, cfg.height.max(1) as usize);
    let scene = project(world, pose);
    let truth = scene.projected.iter().filter_map(|p| truth_of(p, &scene, w, h)).collect();
    CameraFrame {
        image: Image { encoding: ImageEncoding::Rgb8, width: 1, height: 1, data: vec![0; 3] },
        depth: None,
        intrinsics: cfg.intrinsics(),
        pose,
        stamp_ns,
        sim_truth: Some(truth),
    }
}

/// The depth (along the optical axis) at which the ray of lateral slope `t` (left per metre
/// ahead) first meets the person's disc; the billboard's plane where it misses the disc (a
/// sprite is wider than the disc at the arms).
fn front_depth(p: &Projected, t: f64) -> f64 {
    // |(s, s t) - (z, lateral)| = r, the nearer root.
    let r = super::PERSON_RADIUS_M;
    let a = 1.0 + t * t;
    let b = p.z + t * p.lateral;
    let c = p.z * p.z + p.lateral * p.lateral - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return p.z;
    }
    ((b - disc.sqrt()) / a).max(0.05)
}

/// Renders one frame from camera pose `pose`.
pub fn render(world: &SimWorld, pose: Pose2D, stamp_ns: u64) -> CameraFrame {
    let cfg = &world.camera;
    let (w, h) = (cfg.width.max(1) as usize, cfg.height.max(1) as usize);
    let k = cfg.intrinsics();
    let cam_h = cfg.mount_height_m;
    let range = cfg.range_m;
    let mut rgb = vec![0u8; w * h * 3];
    let mut depth = vec![0u16; w * h];
    let scene = project(world, pose);
    let wall_z = &scene.wall_z;

    for (u, &z) in wall_z.iter().enumerate() {
        let (top, bottom) = if z.is_finite() {
            (k.cy - k.fy * (WALL_HEIGHT_M - cam_h) / z, k.cy + k.fy * cam_h / z)
        } else {
            (k.cy, k.cy)
        };
        for v in 0..h {
            let vf = v as f64 + 0.5;
            let (c, zmm) = if vf < top {
                ([205, 205, 210], 0u16)
            } else if vf <= bottom && z.is_finite() {
                let light = (1.0 - z / (range * 1.4)).clamp(0.25, 1.0);
                // Faint vertical seams every 0.5 m of wall make motion visible.
                (shade([196, 186, 160], light), (z * 1000.0).min(65535.0) as u16)
            } else if vf > k.cy {
                let zf = k.fy * cam_h / (vf - k.cy);
                let light = (1.0 - zf / (range * 1.4)).clamp(0.25, 1.0);
                let zmm = if zf < range { (zf * 1000.0) as u16 } else { 0 };
                (shade([140, 120, 100], light), zmm)
            } else {
                ([160, 160, 170], 0)
            };
            let i = v * w + u;
            rgb[i * 3..i * 3 + 3].copy_from_slice(&c);
            depth[i] = zmm;
        }
    }

    let mut truth = Vec::new();
    for p in &scene.projected {
        for u in column_range(p, w) {
            if p.z >= wall_z[u] {
                continue;
            }
            let sx = (u as f64 + 0.5 - p.u_centre) / p.half_width;
            // A depth camera sees the front of the person's disc, not the billboard's plane.
            let surface_mm = (front_depth(p, (k.cx - (u as f64 + 0.5)) / k.fx) * 1000.0).min(65535.0) as u16;
            let v0 = (p.v_top - p.hat_px).max(0.0) as usize;
            let v1 = (p.v_floor.ceil().max(0.0) as usize).min(h);
            for v in v0..v1 {
                let t = (p.v_floor - (v as f64 + 0.5)) / (p.v_floor - p.v_top);
                let colour = match &p.person.sprite {
                    Some(sp) => sprite_pixel(sp, sx, t),
                    None => figure_pixel(&p.person, sx, t, p.facing),
                };
                if let Some(col) = colour {
                    let i = v * w + u;
                    rgb[i * 3..i * 3 + 3].copy_from_slice(&col);
                    depth[i] = surface_mm;
                }
            }
        }
        truth.extend(truth_of(p, &scene, w, h));
    }

    let image = encode_image(cfg, rgb);
    CameraFrame {
        image,
        depth: cfg.depth.then_some(DepthImage { width: w as u32, height: h as u32, millimetres: depth }),
        intrinsics: k,
        pose,
        stamp_ns,
        sim_truth: Some(truth),
    }
}

fn column_range(p: &Projected, w: usize) -> std::ops::Range<usize> {
    let a = (p.u_centre - p.half_width).floor().max(0.0) as usize;
    let b = ((p.u_centre + p.half_width).ceil().max(0.0) as usize).min(w);
    a.min(b)..b
}

fn encode_image(cfg: &CameraConfig, rgb: Vec<u8>) -> Image {
    let (width, height) = (cfg.width, cfg.height);
    if cfg.encoding == ImageEncoding::Jpeg {
        let mut out = Vec::new();
        let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 85);
        if image::ImageEncoder::write_image(enc, &rgb, width, height, image::ExtendedColorType::Rgb8).is_ok() {
            return Image { encoding: ImageEncoding::Jpeg, width, height, data: out };
        }
    }
    Image { encoding: ImageEncoding::Rgb8, width, height, data: rgb }
}

/// Samples a sprite at horizontal position `sx` in [-1, 1] and height fraction `t` (0 = feet).
fn sprite_pixel(sp: &super::Sprite, sx: f64, t: f64) -> Option<[u8; 3]> {
    if !(-1.0..=1.0).contains(&sx) || !(0.0..=1.0).contains(&t) {
        return None;
    }
    let (iw, ih) = (sp.image.width(), sp.image.height());
    let x = (((sx + 1.0) / 2.0) * f64::from(iw)).min(f64::from(iw) - 1.0) as u32;
    let y = ((1.0 - t) * f64::from(ih)).min(f64::from(ih) - 1.0) as u32;
    let p = sp.image.get_pixel(x, y).0;
    (p[3] > 127).then_some([p[0], p[1], p[2]])
}

/// The painted figure: trousers, torso in the upper colour (striped when the pattern says so),
/// neck, head with face and hair depending on which way the person faces, optional hat.
fn figure_pixel(p: &SimPerson, sx: f64, t: f64, facing: f64) -> Option<[u8; 3]> {
    let upper = palette::rgb(&p.attributes.upper_colour).unwrap_or([128, 128, 128]);
    let hair = palette::rgb(&p.attributes.hair_colour).unwrap_or([30, 30, 30]);
    let ax = sx.abs();
    let leg_top = match p.posture {
        socrates_map::Posture::Standing => 0.47,
        socrates_map::Posture::Sitting => 0.36,
    };
    if t < 0.0 {
        return None;
    }
    if t < leg_top {
        // Two legs with a gap.
        return (ax < 0.75 && ax > 0.08).then_some(TROUSERS);
    }
    if t < 0.80 {
        if ax > 1.0 - 0.15 * ((t - leg_top) / (0.80 - leg_top)) {
            return None;
        }
        let striped = p.attributes.pattern.eq_ignore_ascii_case("striped");
        if striped && ((t - leg_top) / 0.04) as i64 % 2 == 1 {
            let other =
                if upper.iter().map(|&v| u32::from(v)).sum::<u32>() > 500 { [30, 30, 35] } else { [240, 240, 240] };
            return Some(other);
        }
        return Some(upper);
    }
    if t < 0.83 {
        return (ax < 0.22).then_some(SKIN);
    }
    let hat = p.attributes.hat.is_some();
    if hat && t > 0.955 {
        let brim = t < 0.975 && ax < 0.55;
        let crown = (0.975..1.08).contains(&t) && ax < 0.36;
        return (brim || crown).then_some([60, 50, 45]);
    }
    if t <= 1.0 {
        // Head: an ellipse 0.76 body-widths wide.
        let hy = (t - 0.915) / 0.085;
        if sx * sx / (0.38 * 0.38) + hy * hy > 1.0 {
            return None;
        }
        let front = facing.cos();
        if front <= 0.0 {
            return Some(hair); // seen from behind
        }
        let shift = -facing.sin() * 0.12;
        if t > 0.95 || (sx - shift).abs() > 0.30 * front.sqrt() {
            return Some(hair);
        }
        let eye = (t - 0.905).abs() < 0.008 && ((sx - shift).abs() - 0.12).abs() < 0.05;
        return Some(if eye && front > 0.7 { [40, 30, 30] } else { SKIN });
    }
    None
}
