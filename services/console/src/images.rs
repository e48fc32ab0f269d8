//! Images for the page: camera frames as JPEG, question crops as PNG, the occupancy grid as a
//! PNG with one pixel per cell.

use std::io::Cursor;

use image::{GrayImage, ImageFormat, Luma, RgbImage};
use socrates_map::{Cell, OccupancyGrid};
use socrates_proto::{Image, ImageEncoding};

fn rgb(img: &Image) -> Option<RgbImage> {
    match img.encoding {
        ImageEncoding::Rgb8 => RgbImage::from_raw(img.width, img.height, img.data.clone()),
        ImageEncoding::Jpeg | ImageEncoding::Png => image::load_from_memory(&img.data).ok().map(|i| i.to_rgb8()),
    }
}

/// `img` as a PNG file; `None` when it does not decode.
pub fn to_png(img: &Image) -> Option<Vec<u8>> {
    if img.encoding == ImageEncoding::Png {
        return Some(img.data.clone());
    }
    let mut out = Cursor::new(Vec::new());
    rgb(img)?.write_to(&mut out, ImageFormat::Png).ok()?;
    Some(out.into_inner())
}

/// The longest side of a question's crop as the console keeps it, pixels: enough to judge a
/// person by, and a bound on what each pending question holds.
pub const MAX_CROP_SIDE: u32 = 480;

/// A question's crop as a PNG no larger than [`MAX_CROP_SIDE`] on either side; `None` when it
/// does not decode.
pub fn crop_png(img: &Image) -> Option<Vec<u8>> {
    if img.width <= MAX_CROP_SIDE && img.height <= MAX_CROP_SIDE {
        return to_png(img);
    }
    let small = image::DynamicImage::ImageRgb8(rgb(img)?).thumbnail(MAX_CROP_SIDE, MAX_CROP_SIDE);
    let mut out = Cursor::new(Vec::new());
    small.write_to(&mut out, ImageFormat::Png).ok()?;
    Some(out.into_inner())
}

/// `img` as a JPEG file (passed through when it is one); `None` when it does not decode.
pub fn to_jpeg(img: &Image) -> Option<Vec<u8>> {
    if img.encoding == ImageEncoding::Jpeg {
        return Some(img.data.clone());
    }
    let mut out = Cursor::new(Vec::new());
    rgb(img)?.write_to(&mut out, ImageFormat::Jpeg).ok()?;
    Some(out.into_inner())
}

/// The grid as a grey PNG, north up: pixel (i, j) is cell (i, height - 1 - j).
pub fn grid_png(grid: &OccupancyGrid) -> Vec<u8> {
    let (w, h) = (grid.width(), grid.height());
    let img = GrayImage::from_fn(w as u32, h as u32, |i, j| {
        let cy = h - 1 - j as usize;
        Luma([match grid.cell(i as usize, cy) {
            Cell::Free => 250,
            Cell::Occupied => 40,
            Cell::Unknown => 190,
        }])
    });
    let mut out = Cursor::new(Vec::new());
    // Encoding an in-memory grey image cannot fail short of running out of memory.
    let _ = img.write_to(&mut out, ImageFormat::Png);
    out.into_inner()
}
