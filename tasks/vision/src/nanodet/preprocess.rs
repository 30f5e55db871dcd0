//! Image in, network input out: NanoDet's own recipe (aspect-preserving letterbox with an antialiased
//! resize, BGR, NanoDet's mean/std), and the packaging library's stretch (TF1 bilinear, RGB/255), kept
//! because the reference outputs were made with it.

use image::RgbImage;

use crate::VisionError;

/// NanoDet's normalisation in BGR order (config `normalize` of nanodet-g.yml).
pub const MEAN_BGR: [f32; 3] = [103.53, 116.28, 123.675];
pub const STD_BGR: [f32; 3] = [57.375, 57.12, 58.395];

/// Builds an RGB image from a raw interleaved buffer, checking every dimension.
pub fn rgb_from_raw(
    width: u32,
    height: u32,
    channels: u32,
    data: Vec<u8>,
) -> Result<RgbImage, VisionError> {
    if width == 0 || height == 0 {
        return Err(VisionError::Invalid(format!(
            "image is empty ({width}x{height})"
        )));
    }
    if channels != 3 {
        return Err(VisionError::Invalid(format!(
            "image has {channels} channels, the detector takes 3 (RGB)"
        )));
    }
    let want = width as usize * height as usize * 3;
    if data.len() != want {
        return Err(VisionError::Invalid(format!(
            "image buffer holds {} bytes, {width}x{height}x3 needs {want}",
            data.len()
        )));
    }
    Ok(RgbImage::from_raw(width, height, data).expect("length checked"))
}

/// Builds an RGB image from a camera message's pixels (sensor_msgs/Image: rows of `step` bytes in
/// `encoding` rgb8, bgr8, rgba8, bgra8 or mono8).
pub fn rgb_from_encoded(
    width: u32,
    height: u32,
    encoding: &str,
    step: u32,
    data: &[u8],
) -> Result<RgbImage, VisionError> {
    let channels: u32 = match encoding {
        "rgb8" | "bgr8" => 3,
        "rgba8" | "bgra8" => 4,
        "mono8" => 1,
        other => {
            return Err(VisionError::Invalid(format!(
                "image encoding {other:?} is not one of rgb8, bgr8, rgba8, bgra8, mono8"
            )))
        }
    };
    if width == 0 || height == 0 {
        return Err(VisionError::Invalid(format!(
            "image is empty ({width}x{height})"
        )));
    }
    let row = width as usize * channels as usize;
    if (step as usize) < row || data.len() < step as usize * (height as usize - 1) + row {
        return Err(VisionError::Invalid(format!(
            "{encoding} image {width}x{height}: step {step} and {} bytes cannot hold it",
            data.len()
        )));
    }
    let mut out = Vec::with_capacity(width as usize * height as usize * 3);
    for y in 0..height as usize {
        let r = &data[y * step as usize..y * step as usize + row];
        match encoding {
            "rgb8" => out.extend_from_slice(r),
            "bgr8" => r
                .chunks_exact(3)
                .for_each(|p| out.extend([p[2], p[1], p[0]])),
            "rgba8" => r
                .chunks_exact(4)
                .for_each(|p| out.extend([p[0], p[1], p[2]])),
            "bgra8" => r
                .chunks_exact(4)
                .for_each(|p| out.extend([p[2], p[1], p[0]])),
            _ => r.iter().for_each(|&g| out.extend([g, g, g])),
        }
    }
    Ok(RgbImage::from_raw(width, height, out).expect("sized above"))
}

/// Decodes a JPEG or PNG file to RGB.
pub fn read_image(path: &std::path::Path) -> Result<RgbImage, VisionError> {
    let img =
        image::open(path).map_err(|e| VisionError::Invalid(format!("{}: {e}", path.display())))?;
    let rgb = img.to_rgb8();
    check_nonempty(&rgb)?;
    Ok(rgb)
}

pub fn check_nonempty(img: &RgbImage) -> Result<(), VisionError> {
    if img.width() == 0 || img.height() == 0 {
        return Err(VisionError::Invalid(format!(
            "image is empty ({}x{})",
            img.width(),
            img.height()
        )));
    }
    Ok(())
}

/// Where the image went inside the input: input = image * scale + (tx, ty).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Letterbox {
    pub scale: f64,
    pub tx: f64,
    pub ty: f64,
    pub image_w: u32,
    pub image_h: u32,
    /// The input's size in pixels: the square `size`, less the border blocks trimmed.
    pub input_w: usize,
    pub input_h: usize,
}

impl Letterbox {
    /// Input-space box to image pixels, clipped to the image.
    pub fn to_image(&self, b: [f64; 4]) -> [f64; 4] {
        let (w, h) = (self.image_w as f64, self.image_h as f64);
        let x = |u: f64| ((u - self.tx) / self.scale).clamp(0.0, w);
        let y = |v: f64| ((v - self.ty) / self.scale).clamp(0.0, h);
        [x(b[0]), y(b[1]), x(b[2]), y(b[3])]
    }

    /// Image-pixel box to input space (not clipped: `to_image`'s inverse inside the image).
    pub fn to_input(&self, b: [f64; 4]) -> [f64; 4] {
        [
            b[0] * self.scale + self.tx,
            b[1] * self.scale + self.ty,
            b[2] * self.scale + self.tx,
            b[3] * self.scale + self.ty,
        ]
    }
}

/// NanoDet's recipe: scale to fit `size` keeping the aspect ratio (antialiased bilinear, Pillow-exact), centre on
/// a black canvas, BGR, `(v - mean) / std`. Returns NCHW values and the placement.
///
/// `trim` > 0 drops the canvas's black border in whole blocks of `trim` pixels on each side (the
/// coarsest stride: every cell keeps its place relative to the image, as in the square input), so
/// a wide photo is not run through rows of black; 0 keeps the square.
pub fn letterbox(
    img: &RgbImage,
    size: u32,
    trim: u32,
) -> Result<(Vec<f32>, Letterbox), VisionError> {
    check_nonempty(img)?;
    if size == 0 || (trim > 0 && !size.is_multiple_of(trim)) {
        return Err(VisionError::Invalid(format!(
            "letterbox size {size} is not a positive multiple of the trim block {trim}"
        )));
    }
    let (w, h) = (img.width(), img.height());
    let r = (size as f64 / w as f64).min(size as f64 / h as f64);
    let cw = ((w as f64 * r).round() as u32).clamp(1, size);
    let ch = ((h as f64 * r).round() as u32).clamp(1, size);
    let resized = crate::resample::resize_bilinear_aa(img, cw, ch);
    let (tx, ty) = ((size - cw) / 2, (size - ch) / 2);
    // Border blocks dropped before (left, top) and after (right, bottom) the image.
    let blocks = |before: u32, after: u32| match trim {
        0 => (0, 0),
        t => ((before / t) * t, (after / t) * t),
    };
    let (left, right) = blocks(tx, size - cw - tx);
    let (top, bottom) = blocks(ty, size - ch - ty);
    let (iw, ih) = (
        (size - left - right) as usize,
        (size - top - bottom) as usize,
    );
    let (tx, ty) = (tx - left, ty - top);
    let plane = iw * ih;
    let mut out = vec![0f32; 3 * plane];
    for c in 0..3 {
        // The black border normalises like a zero pixel would.
        let pad = -MEAN_BGR[c] / STD_BGR[c];
        out[c * plane..(c + 1) * plane].fill(pad);
    }
    for (x, y, p) in resized.enumerate_pixels() {
        let (u, v) = ((x + tx) as usize, (y + ty) as usize);
        for c in 0..3 {
            let val = p.0[2 - c] as f32; // BGR
            out[c * plane + v * iw + u] = (val - MEAN_BGR[c]) / STD_BGR[c];
        }
    }
    let lb = Letterbox {
        scale: r,
        tx: tx as f64,
        ty: ty as f64,
        image_w: w,
        image_h: h,
        input_w: iw,
        input_h: ih,
    };
    Ok((out, lb))
}

/// The packaging library's input: stretch to `size` x `size` with TF1 bilinear sampling
/// (`src = dst * in / out`, no half-pixel centres) computed in f64, RGB / 255 in f32.
pub fn stretch_tf1(img: &RgbImage, size: u32) -> Result<Vec<f32>, VisionError> {
    check_nonempty(img)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let s = size as usize;
    let (ry, rx) = (h as f64 / s as f64, w as f64 / s as f64);
    let raw = img.as_raw();
    let px = |x: usize, y: usize, c: usize| raw[(y * w + x) * 3 + c] as f64;
    let mut out = vec![0f32; 3 * s * s];
    for oy in 0..s {
        let sy = oy as f64 * ry;
        let (y0, y1) = (sy.floor() as usize, (sy.ceil() as usize).min(h - 1));
        let fy = sy - y0 as f64;
        for ox in 0..s {
            let sx = ox as f64 * rx;
            let (x0, x1) = (sx.floor() as usize, (sx.ceil() as usize).min(w - 1));
            let fx = sx - x0 as f64;
            for c in 0..3 {
                let top = px(x0, y0, c) + (px(x1, y0, c) - px(x0, y0, c)) * fx;
                let bot = px(x0, y1, c) + (px(x1, y1, c) - px(x0, y1, c)) * fx;
                let v = (top + (bot - top) * fy) as f32;
                out[c * s * s + oy * s + ox] = v / 255.0;
            }
        }
    }
    Ok(out)
}

/// The reference's formula image (no decoder needed): R=(x^y)&255, G=(3x+7y)&255, B=((x*x+y*y)>>8)&255.
pub fn synthetic_image(width: u32, height: u32) -> RgbImage {
    RgbImage::from_fn(width, height, |x, y| {
        image::Rgb([
            ((x ^ y) & 255) as u8,
            ((3 * x + 7 * y) & 255) as u8,
            (((x * x + y * y) >> 8) & 255) as u8,
        ])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 640 x 320 photo at 416: scaled by 0.65 to 416 x 208, centred with 104 rows of border above
    /// and below, three whole 32-row blocks of it trimmed: the photo starts 8 rows down the input.
    #[test]
    fn image_boxes_go_to_the_input_and_back() {
        let (_, lb) = letterbox(&RgbImage::new(640, 320), 416, 32).unwrap();
        let whole = lb.to_input([0.0, 0.0, 640.0, 320.0]);
        let want = [0.0, 8.0, 416.0, 216.0];
        assert!(
            whole.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9),
            "{whole:?}"
        );
        let b = [100.0, 40.0, 300.0, 250.0];
        let back = lb.to_image(lb.to_input(b));
        assert!(
            back.iter().zip(b).all(|(a, b)| (a - b).abs() < 1e-9),
            "{back:?}"
        );
    }

    #[test]
    fn camera_encodings_convert_and_bad_buffers_are_named() {
        let rgb = rgb_from_encoded(2, 1, "bgr8", 8, &[1, 2, 3, 4, 5, 6, 0, 0]).unwrap();
        assert_eq!(rgb.as_raw(), &vec![3, 2, 1, 6, 5, 4]);
        let rgb = rgb_from_encoded(1, 2, "rgba8", 4, &[9, 8, 7, 255, 1, 2, 3, 255]).unwrap();
        assert_eq!(rgb.as_raw(), &vec![9, 8, 7, 1, 2, 3]);
        assert_eq!(
            rgb_from_encoded(1, 1, "mono8", 1, &[5]).unwrap().as_raw(),
            &vec![5, 5, 5]
        );
        let e = rgb_from_encoded(2, 2, "rgb8", 6, &[0; 11])
            .unwrap_err()
            .to_string();
        assert!(e.contains("step 6 and 11 bytes"), "{e}");
        assert!(rgb_from_encoded(2, 2, "yuv422", 4, &[0; 8])
            .unwrap_err()
            .to_string()
            .contains("yuv422"));
        assert!(rgb_from_encoded(0, 2, "rgb8", 0, &[])
            .unwrap_err()
            .to_string()
            .contains("empty"));
    }

    /// The trimmed input is the square one with whole 32-pixel blocks of border cut off: the same
    /// values at the same place relative to the stride grid.
    #[test]
    fn a_trimmed_letterbox_is_the_square_one_less_whole_border_blocks() {
        for (w, h, dims, cut) in [
            (1920, 960, (416, 224), (0, 96)), // the real photos: 208 rows of image, 8 of border left
            (640, 480, (416, 352), (0, 32)),  // the Fetch's head camera: 312 rows
            (480, 960, (224, 416), (96, 0)),  // portrait: columns go
            (500, 500, (416, 416), (0, 0)),   // square: nothing to cut
        ] {
            let img = synthetic_image(w, h);
            let (sq, lsq) = letterbox(&img, 416, 0).unwrap();
            let (tr, ltr) = letterbox(&img, 416, 32).unwrap();
            assert_eq!((ltr.input_w, ltr.input_h), dims, "{w}x{h}");
            assert_eq!((lsq.input_h, lsq.input_w), (416, 416));
            assert_eq!(lsq.tx - ltr.tx, cut.0 as f64);
            assert_eq!(lsq.ty - ltr.ty, cut.1 as f64);
            assert_eq!(lsq.tx % 32.0, ltr.tx % 32.0);
            assert_eq!(lsq.ty % 32.0, ltr.ty % 32.0);
            let (iw, ih) = dims;
            for c in 0..3 {
                for y in 0..ih {
                    let a = &tr[c * ih * iw + y * iw..c * ih * iw + (y + 1) * iw];
                    let row = c * 416 * 416 + (y + cut.1) * 416 + cut.0;
                    assert_eq!(a, &sq[row..row + iw], "{w}x{h} channel {c} row {y}");
                }
            }
        }
    }
}
