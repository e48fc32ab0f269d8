//! Turning wire images into pixels, with the limits that keep one bad request from taking the
//! service down: corrupt or truncated bytes, unsupported formats, zero-size and gigantic images
//! all become typed [`PerceptionError`]s.

use image::RgbImage;
use socrates_proto::{BoundingBox, Image, ImageEncoding, PerceptionError, PerceptionErrorKind};

/// Largest side accepted, pixels. (A 30000 x 30000 image would need 2.7 GB decoded.)
pub const MAX_SIDE: u32 = 8192;
/// Largest pixel count accepted.
pub const MAX_PIXELS: u64 = 40_000_000;

fn err(kind: PerceptionErrorKind, message: impl Into<String>) -> PerceptionError {
    PerceptionError { kind, message: message.into() }
}

fn check_size(w: u32, h: u32) -> Result<(), PerceptionError> {
    if w == 0 || h == 0 {
        return Err(err(PerceptionErrorKind::ImageSize, format!("{w}x{h} image is empty")));
    }
    if w > MAX_SIDE || h > MAX_SIDE || u64::from(w) * u64::from(h) > MAX_PIXELS {
        return Err(err(PerceptionErrorKind::ImageSize, format!("{w}x{h} image is over the {MAX_SIDE}-pixel limit")));
    }
    Ok(())
}

/// Decodes an image, checking its size from the header before decoding any pixels.
pub fn decode(image: &Image) -> Result<RgbImage, PerceptionError> {
    match image.encoding {
        ImageEncoding::Rgb8 => {
            check_size(image.width, image.height)?;
            RgbImage::from_raw(image.width, image.height, image.data.clone())
                .ok_or_else(|| err(PerceptionErrorKind::CorruptImage, "raw RGB data does not match its size"))
        }
        ImageEncoding::Jpeg | ImageEncoding::Png => decode_file_bytes(&image.data),
    }
}

/// Decodes JPEG/PNG (or any format the `image` crate knows) from bytes.
pub fn decode_file_bytes(bytes: &[u8]) -> Result<RgbImage, PerceptionError> {
    if bytes.is_empty() {
        return Err(err(PerceptionErrorKind::CorruptImage, "no image bytes"));
    }
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| err(PerceptionErrorKind::CorruptImage, e.to_string()))?;
    if reader.format().is_none() {
        return Err(err(PerceptionErrorKind::UnsupportedFormat, "not an image format this service reads"));
    }
    let (w, h) = reader.into_dimensions().map_err(image_error)?;
    check_size(w, h)?;
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| err(PerceptionErrorKind::CorruptImage, e.to_string()))?;
    reader.no_limits();
    let img = reader.decode().map_err(image_error)?;
    // No copy when the image is RGB already (JPEG colour photos).
    Ok(img.into_rgb8())
}

fn image_error(e: image::ImageError) -> PerceptionError {
    match e {
        image::ImageError::Unsupported(u) => err(PerceptionErrorKind::UnsupportedFormat, u.to_string()),
        image::ImageError::Limits(l) => err(PerceptionErrorKind::ImageSize, l.to_string()),
        other => err(PerceptionErrorKind::CorruptImage, other.to_string()),
    }
}

/// Checks that `b` lies (mostly) inside a `w` x `h` image and clips it.
pub fn clip_box(b: &BoundingBox, w: u32, h: u32) -> Result<BoundingBox, PerceptionError> {
    let (wf, hf) = (w as f32, h as f32);
    let c = BoundingBox { x1: b.x1.max(0.0), y1: b.y1.max(0.0), x2: b.x2.min(wf), y2: b.y2.min(hf) };
    if !(c.x2 - c.x1 >= 2.0 && c.y2 - c.y1 >= 2.0) {
        return Err(err(
            PerceptionErrorKind::BoxOutsideImage,
            format!("box ({:.0},{:.0})-({:.0},{:.0}) is outside the {w}x{h} image", b.x1, b.y1, b.x2, b.y2),
        ));
    }
    Ok(c)
}

/// The candidate cut out of the frame, as JPEG (the whole frame when it cannot be cropped).
pub fn crop_jpeg(frame: &socrates_proto::CameraFrame, bbox: &BoundingBox) -> Image {
    let Ok(img) = decode(&frame.image) else { return frame.image.clone() };
    let Ok(b) = clip_box(bbox, img.width(), img.height()) else {
        return frame.image.clone();
    };
    let (x, y) = ((b.x1.max(0.0) as u32).min(img.width() - 1), (b.y1.max(0.0) as u32).min(img.height() - 1));
    let w = (b.width().max(1.0) as u32).clamp(1, img.width() - x);
    let h = (b.height().max(1.0) as u32).clamp(1, img.height() - y);
    let cut = image::imageops::crop_imm(&img, x, y, w, h).to_image();
    let mut out = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 85);
    match image::ImageEncoder::write_image(enc, cut.as_raw(), w, h, image::ExtendedColorType::Rgb8) {
        Ok(()) => Image { encoding: ImageEncoding::Jpeg, width: w, height: h, data: out },
        Err(_) => frame.image.clone(),
    }
}
