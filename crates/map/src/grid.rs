//! Occupancy grids in the ROS `map_server` format: a `map.yaml` with resolution, origin and
//! thresholds, and an image (PGM as `map_saver` writes it, or PNG).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::MapError;

/// What a cell holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    Free,
    Occupied,
    Unknown,
}

/// `map.yaml` as ROS `map_server` reads it.
#[derive(Debug, Clone, Deserialize)]
pub struct MapMetadata {
    /// Image file, relative to the YAML file.
    pub image: PathBuf,
    /// Metres per cell.
    pub resolution: f64,
    /// Pose of the lower-left pixel: `[x, y, yaw]` (yaw is ignored, as by most ROS tools).
    pub origin: [f64; 3],
    #[serde(default)]
    pub negate: u8,
    #[serde(default = "default_occupied")]
    pub occupied_thresh: f64,
    #[serde(default = "default_free")]
    pub free_thresh: f64,
    /// `trinary` (default), `scale` or `raw`; only the free/occupied/unknown reading is used.
    #[serde(default)]
    pub mode: Option<String>,
}

fn default_occupied() -> f64 {
    0.65
}
fn default_free() -> f64 {
    0.196
}

/// A 2-D occupancy grid. Cell (0, 0) is the lower-left corner, at `origin`.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: (f64, f64),
    /// Row-major from the bottom row up.
    cells: Vec<Cell>,
}

impl OccupancyGrid {
    /// Builds a grid from cells given bottom row first.
    pub fn from_cells(
        width: usize,
        height: usize,
        resolution: f64,
        origin: (f64, f64),
        cells: Vec<Cell>,
    ) -> Result<Self, MapError> {
        if width == 0 || height == 0 || cells.len() != width * height {
            return Err(MapError::BadImage(format!("{width}x{height} grid with {} cells", cells.len())));
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(MapError::BadMetadata(format!("resolution {resolution} must be positive")));
        }
        Ok(Self { width, height, resolution, origin, cells })
    }

    /// A grid whose cells are free where `free(x, y)` holds at their centres and occupied
    /// elsewhere: a map built in code (tests, tools).
    pub fn from_predicate(
        width: usize,
        height: usize,
        resolution: f64,
        origin: (f64, f64),
        free: impl Fn(f64, f64) -> bool,
    ) -> Result<Self, MapError> {
        let centre = |i: usize| {
            (origin.0 + ((i % width) as f64 + 0.5) * resolution, origin.1 + ((i / width) as f64 + 0.5) * resolution)
        };
        let cells = (0..width * height)
            .map(|i| {
                let (x, y) = centre(i);
                if free(x, y) {
                    Cell::Free
                } else {
                    Cell::Occupied
                }
            })
            .collect();
        Self::from_cells(width, height, resolution, origin, cells)
    }

    /// Writes the grid as `map_server` reads it: `dir/map.pgm` (free 254, occupied 0, unknown
    /// 205, top row first) and `dir/map.yaml` (`map_saver`'s thresholds: 205 reads unknown).
    pub fn save(&self, dir: &Path) -> Result<(), MapError> {
        let mut pgm = format!("P5\n{} {}\n255\n", self.width, self.height).into_bytes();
        for row in self.cells.chunks(self.width).rev() {
            pgm.extend(row.iter().map(|c| match c {
                Cell::Free => 254u8,
                Cell::Occupied => 0,
                Cell::Unknown => 205,
            }));
        }
        let yaml = format!(
            "image: map.pgm\nmode: trinary\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
            self.resolution, self.origin.0, self.origin.1
        );
        for (name, bytes) in [("map.pgm", pgm), ("map.yaml", yaml.into_bytes())] {
            let path = dir.join(name);
            std::fs::write(&path, bytes).map_err(|e| MapError::io(&path, e))?;
        }
        Ok(())
    }

    /// Loads `map.yaml` and its image.
    pub fn load(yaml_path: &Path) -> Result<Self, MapError> {
        let text = std::fs::read_to_string(yaml_path).map_err(|e| MapError::io(yaml_path, e))?;
        let meta: MapMetadata = serde_yaml_ng::from_str(&text).map_err(|e| MapError::yaml(yaml_path, e))?;
        if !(meta.resolution.is_finite() && meta.resolution > 0.0) {
            return Err(MapError::BadMetadata(format!("resolution {} must be positive", meta.resolution)));
        }
        if meta.origin.iter().any(|v| !v.is_finite()) {
            return Err(MapError::BadMetadata("origin has a non-finite value".into()));
        }
        if !(0.0..=1.0).contains(&meta.free_thresh)
            || !(0.0..=1.0).contains(&meta.occupied_thresh)
            || meta.free_thresh > meta.occupied_thresh
        {
            return Err(MapError::BadMetadata(format!(
                "thresholds free {} / occupied {} must satisfy 0 <= free <= occupied <= 1",
                meta.free_thresh, meta.occupied_thresh
            )));
        }
        let image_path = yaml_path.parent().unwrap_or(Path::new(".")).join(&meta.image);
        if !image_path.exists() {
            return Err(MapError::MissingImage(image_path));
        }
        let bytes = std::fs::read(&image_path).map_err(|e| MapError::io(&image_path, e))?;
        let (width, height, pixels) = if is_pgm(&bytes) {
            parse_pgm(&bytes)?
        } else {
            let img = image::load_from_memory(&bytes)
                .map_err(|e| MapError::BadImage(format!("{}: {e}", image_path.display())))?
                .to_luma8();
            (img.width() as usize, img.height() as usize, img.into_raw())
        };
        let mut cells = vec![Cell::Unknown; width * height];
        for row in 0..height {
            // Image row 0 is the top of the map; our row 0 is the bottom.
            let y = height - 1 - row;
            for x in 0..width {
                let v = f64::from(pixels[row * width + x]) / 255.0;
                let p = if meta.negate != 0 { v } else { 1.0 - v };
                cells[y * width + x] = if p > meta.occupied_thresh {
                    Cell::Occupied
                } else if p < meta.free_thresh {
                    Cell::Free
                } else {
                    Cell::Unknown
                };
            }
        }
        Self::from_cells(width, height, meta.resolution, (meta.origin[0], meta.origin[1]), cells)
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn resolution(&self) -> f64 {
        self.resolution
    }
    pub fn origin(&self) -> (f64, f64) {
        self.origin
    }
    /// World extent `(min_x, min_y, max_x, max_y)`.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let (ox, oy) = self.origin;
        (ox, oy, ox + self.width as f64 * self.resolution, oy + self.height as f64 * self.resolution)
    }

    /// The cell containing world point `(x, y)`, if inside the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let cx = ((x - self.origin.0) / self.resolution).floor();
        let cy = ((y - self.origin.1) / self.resolution).floor();
        if cx < 0.0 || cy < 0.0 || cx >= self.width as f64 || cy >= self.height as f64 {
            return None;
        }
        Some((cx as usize, cy as usize))
    }

    /// Centre of cell `(cx, cy)` in world coordinates.
    pub fn centre_of(&self, cx: usize, cy: usize) -> (f64, f64) {
        (self.origin.0 + (cx as f64 + 0.5) * self.resolution, self.origin.1 + (cy as f64 + 0.5) * self.resolution)
    }

    pub fn cell(&self, cx: usize, cy: usize) -> Cell {
        self.cells.get(cy * self.width + cx).copied().unwrap_or(Cell::Unknown)
    }

    /// True when world point `(x, y)` is in a free cell. Outside the grid is not free.
    pub fn is_free(&self, x: f64, y: f64) -> bool {
        self.cell_of(x, y).is_some_and(|(cx, cy)| self.cell(cx, cy) == Cell::Free)
    }

    /// True when a disc of `radius` at `(x, y)` touches no occupied or unknown cell.
    pub fn disc_is_free(&self, x: f64, y: f64, radius: f64) -> bool {
        let r_cells = (radius / self.resolution).ceil() as i64;
        let Some((cx, cy)) = self.cell_of(x, y) else {
            return false;
        };
        let (cx, cy) = (cx as i64, cy as i64);
        for dy in -r_cells..=r_cells {
            for dx in -r_cells..=r_cells {
                let (nx, ny) = (cx + dx, cy + dy);
                if nx < 0 || ny < 0 || nx >= self.width as i64 || ny >= self.height as i64 {
                    return false;
                }
                let (wx, wy) = self.centre_of(nx as usize, ny as usize);
                // Distance from the disc centre to the nearest point of the cell.
                let half = self.resolution / 2.0;
                let ddx = ((wx - x).abs() - half).max(0.0);
                let ddy = ((wy - y).abs() - half).max(0.0);
                if ddx * ddx + ddy * ddy <= radius * radius && self.cell(nx as usize, ny as usize) != Cell::Free {
                    return false;
                }
            }
        }
        true
    }

    /// Distance from `(x, y)` along `angle` to the first non-free cell, at most `max_range`
    /// (grid traversal after Amanatides & Woo, so thin walls are never skipped).
    pub fn ray_cast(&self, x: f64, y: f64, angle: f64, max_range: f64) -> f64 {
        let (dx, dy) = (angle.cos(), angle.sin());
        let Some((mut cx, mut cy)) = self.cell_of(x, y) else {
            return 0.0;
        };
        if self.cell(cx, cy) != Cell::Free {
            return 0.0;
        }
        let res = self.resolution;
        let gx = (x - self.origin.0) / res;
        let gy = (y - self.origin.1) / res;
        let step_x: i64 = if dx > 0.0 { 1 } else { -1 };
        let step_y: i64 = if dy > 0.0 { 1 } else { -1 };
        let t_delta_x = if dx != 0.0 { (1.0 / dx).abs() } else { f64::INFINITY };
        let t_delta_y = if dy != 0.0 { (1.0 / dy).abs() } else { f64::INFINITY };
        let mut t_max_x = if dx > 0.0 {
            ((gx.floor() + 1.0) - gx) * t_delta_x
        } else if dx < 0.0 {
            (gx - gx.floor()) * t_delta_x
        } else {
            f64::INFINITY
        };
        let mut t_max_y = if dy > 0.0 {
            ((gy.floor() + 1.0) - gy) * t_delta_y
        } else if dy < 0.0 {
            (gy - gy.floor()) * t_delta_y
        } else {
            f64::INFINITY
        };
        let max_t = max_range / res;
        loop {
            let t;
            if t_max_x < t_max_y {
                t = t_max_x;
                t_max_x += t_delta_x;
                let nx = cx as i64 + step_x;
                if nx < 0 || nx >= self.width as i64 {
                    return (t * res).min(max_range);
                }
                cx = nx as usize;
            } else {
                t = t_max_y;
                t_max_y += t_delta_y;
                let ny = cy as i64 + step_y;
                if ny < 0 || ny >= self.height as i64 {
                    return (t * res).min(max_range);
                }
                cy = ny as usize;
            }
            if t >= max_t {
                return max_range;
            }
            if self.cell(cx, cy) != Cell::Free {
                return t * res;
            }
        }
    }

    /// A copy with the cells under `points` (world metres) marked occupied: laser returns of
    /// people and other things the map does not have.
    pub fn with_obstacles(&self, points: impl IntoIterator<Item = (f64, f64)>) -> Self {
        let mut out = self.clone();
        for (x, y) in points {
            if let Some((cx, cy)) = self.cell_of(x, y) {
                out.cells[cy * self.width + cx] = Cell::Occupied;
            }
        }
        out
    }

    /// True when the straight segment between two points crosses only free cells.
    pub fn line_of_sight(&self, from: (f64, f64), to: (f64, f64)) -> bool {
        let d = (to.0 - from.0).hypot(to.1 - from.1);
        if d < 1e-9 {
            return self.is_free(from.0, from.1);
        }
        let angle = (to.1 - from.1).atan2(to.0 - from.0);
        self.ray_cast(from.0, from.1, angle, d) >= d - 1e-9
    }
}

fn is_pgm(bytes: &[u8]) -> bool {
    bytes.starts_with(b"P5") || bytes.starts_with(b"P2")
}

/// Parses binary (P5) or ASCII (P2) PGM, header comments included, as `map_saver` writes them.
/// Returns width, height and 8-bit pixels (16-bit images are scaled down).
pub fn parse_pgm(bytes: &[u8]) -> Result<(usize, usize, Vec<u8>), MapError> {
    let bad = |m: &str| MapError::BadImage(format!("PGM: {m}"));
    let binary = bytes.starts_with(b"P5");
    if !binary && !bytes.starts_with(b"P2") {
        return Err(bad("missing P5/P2 magic"));
    }
    let mut pos = 2;
    let mut header = [0usize; 3];
    for field in &mut header {
        // Skip whitespace and `#` comments to the end of their line.
        loop {
            match bytes.get(pos) {
                Some(b'#') => {
                    while bytes.get(pos).is_some_and(|&b| b != b'\n') {
                        pos += 1;
                    }
                }
                Some(b) if b.is_ascii_whitespace() => pos += 1,
                Some(_) => break,
                None => return Err(bad("truncated header")),
            }
        }
        let start = pos;
        while bytes.get(pos).is_some_and(u8::is_ascii_digit) {
            pos += 1;
        }
        let text = std::str::from_utf8(&bytes[start..pos]).map_err(|_| bad("bad header"))?;
        *field = text.parse().map_err(|_| bad("bad header number"))?;
    }
    let [width, height, maxval] = header;
    if width == 0 || height == 0 || width > 20_000 || height > 20_000 {
        return Err(bad(&format!("unsupported size {width}x{height}")));
    }
    if maxval == 0 || maxval > 65535 {
        return Err(bad(&format!("bad maxval {maxval}")));
    }
    let n = width * height;
    let scale = |v: usize| ((v * 255 + maxval / 2) / maxval).min(255) as u8;
    if binary {
        // Exactly one whitespace byte separates the header from the raster.
        pos += 1;
        let data = &bytes[pos.min(bytes.len())..];
        if maxval < 256 {
            if data.len() < n {
                return Err(bad(&format!("raster has {} of {n} bytes", data.len())));
            }
            Ok((width, height, data[..n].iter().map(|&v| scale(v as usize)).collect()))
        } else {
            if data.len() < 2 * n {
                return Err(bad(&format!("raster has {} of {} bytes", data.len(), 2 * n)));
            }
            let px =
                data[..2 * n].chunks_exact(2).map(|c| scale(usize::from(u16::from_be_bytes([c[0], c[1]])))).collect();
            Ok((width, height, px))
        }
    } else {
        let text = std::str::from_utf8(&bytes[pos..]).map_err(|_| bad("non-ASCII raster"))?;
        let px: Result<Vec<u8>, _> = text
            .split_ascii_whitespace()
            .take(n)
            .map(|t| t.parse::<usize>().map(scale).map_err(|_| bad("bad raster value")))
            .collect();
        let px = px?;
        if px.len() < n {
            return Err(bad(&format!("raster has {} of {n} values", px.len())));
        }
        Ok((width, height, px))
    }
}
