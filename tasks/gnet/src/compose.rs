//! Composed training scenes: labelled objects cut out of training photos and pasted onto the tables
//! of other training photos, so twenty photos show their objects in many more places, sizes, lights
//! and stacks.
//!
//! - The cut-out: a foreground mask from the box and the colours of the ring around it (a pixel whose
//!   colour is commoner inside the box than in the ring, near the box's centre, is the object's).
//! - The paste: at the head camera's scale for the row it lands on (a pinhole camera over a plane:
//!   the apparent size grows linearly with the image row below the horizon), flipped, colour- and
//!   light-jittered, sometimes blurred, sometimes partly hidden behind an object pasted in front, and
//!   sometimes stacked: an object pasted on another is a labelled "lies on", and the part of the one
//!   below that it hides is hidden.
//! - Deterministic from a seed and an index; every scene lists the photos it was built from, so
//!   leave-one-photo-out leaves out every scene that holds a pixel of the held-out photo.

use image::{GrayImage, Luma, Rgb, RgbImage};
use rand::Rng;

use crate::GnetError;

/// One labelled photo to compose from.
#[derive(Clone)]
pub struct Photo {
    pub name: String,
    pub image: RgbImage,
    /// Class and box (image pixels) of each labelled object.
    pub objects: Vec<(String, [f64; 4])>,
    /// `(i, j)`: object i lies on object j.
    pub on: Vec<(usize, usize)>,
}

/// One composed scene: the table photo with its own objects, and the objects pasted onto it.
#[derive(Clone)]
pub struct Composed {
    pub image: RgbImage,
    pub objects: Vec<(String, [f64; 4])>,
    /// `(i, j)`: object i lies on object j (the table photo's own and the stacks pasted).
    pub on: Vec<(usize, usize)>,
    /// The photos it holds pixels of, sorted: the table's and each pasted object's.
    pub sources: Vec<String>,
    /// How many objects were pasted (the last `pasted` of `objects`), and how many of them stacked.
    pub pasted: usize,
    pub stacked: usize,
}

/// The horizon's row as a share of the image height above its top: the apparent size at row y goes
/// with `y - horizon`. The head camera looks down at the table at about 45 degrees, which puts the
/// horizon about one image height above the top (its 45-degree vertical field of view).
const HORIZON: f64 = -1.0;

/// A cut-out object: its pixels, their alpha in [0, 1], and where it stood in its photo.
struct Cutout {
    rgb: RgbImage,
    alpha: GrayImage,
    class: String,
    /// The bottom row of its box in its photo (the scale it was seen at).
    bottom: f64,
    photo_height: f64,
}

fn clip(b: [f64; 4], w: u32, h: u32) -> Option<[u32; 4]> {
    let x0 = b[0].max(0.0).floor() as u32;
    let y0 = b[1].max(0.0).floor() as u32;
    let x1 = (b[2].min(w as f64).ceil() as u32).min(w);
    let y1 = (b[3].min(h as f64).ceil() as u32).min(h);
    (x1 > x0 + 3 && y1 > y0 + 3).then_some([x0, y0, x1, y1])
}

/// 8 levels per channel: 512 colour bins.
fn bin(p: &Rgb<u8>) -> usize {
    ((p[0] as usize >> 5) << 6) | ((p[1] as usize >> 5) << 3) | (p[2] as usize >> 5)
}

/// The object's mask inside box `b` of `img` (1 = the object's), from the colours of the box against
/// those of the ring around it and a prior that favours the box's centre.
pub fn foreground_mask(img: &RgbImage, b: [f64; 4]) -> Option<(GrayImage, [u32; 4])> {
    let (w, h) = img.dimensions();
    let r = clip(b, w, h)?;
    let (bw, bh) = (r[2] - r[0], r[3] - r[1]);
    let ring = ((bw.min(bh) as f64 * 0.12).round() as u32).clamp(4, 40);
    let outer = [
        r[0].saturating_sub(ring),
        r[1].saturating_sub(ring),
        (r[2] + ring).min(w),
        (r[3] + ring).min(h),
    ];
    let (mut inside, mut around) = (vec![1f64; 512], vec![1f64; 512]);
    for y in outer[1]..outer[3] {
        for x in outer[0]..outer[2] {
            let k = bin(img.get_pixel(x, y));
            if x >= r[0] && x < r[2] && y >= r[1] && y < r[3] {
                inside[k] += 1.0;
            } else {
                around[k] += 1.0;
            }
        }
    }
    let (si, sa) = (inside.iter().sum::<f64>(), around.iter().sum::<f64>());
    let mut mask = GrayImage::new(bw, bh);
    for y in 0..bh {
        for x in 0..bw {
            let k = bin(img.get_pixel(r[0] + x, r[1] + y));
            let ratio = (inside[k] / si / (around[k] / sa)).ln();
            // 0 at the centre, 1 at the box's edge (an ellipse).
            let dx = (x as f64 + 0.5) / bw as f64 * 2.0 - 1.0;
            let dy = (y as f64 + 0.5) / bh as f64 * 2.0 - 1.0;
            let d = (dx * dx + dy * dy).sqrt();
            let fg = d < 0.35 || ratio + 1.5 * (0.75 - d) > 0.0;
            mask.put_pixel(x, y, Luma([if fg { 255 } else { 0 }]));
        }
    }
    // A majority over 5 x 5 drops the specks the colour test leaves; a blur softens the edge.
    let mask = majority(&mask, 2);
    Some((image::imageops::blur(&mask, 1.0), r))
}

fn majority(m: &GrayImage, radius: i64) -> GrayImage {
    let (w, h) = (m.width() as i64, m.height() as i64);
    // Integral image of the set pixels.
    let mut sum = vec![0u32; ((w + 1) * (h + 1)) as usize];
    for y in 0..h {
        let mut row = 0u32;
        for x in 0..w {
            row += u32::from(m.get_pixel(x as u32, y as u32)[0] > 127);
            sum[((y + 1) * (w + 1) + x + 1) as usize] = sum[(y * (w + 1) + x + 1) as usize] + row;
        }
    }
    let at = |x: i64, y: i64| sum[(y * (w + 1) + x) as usize];
    GrayImage::from_fn(w as u32, h as u32, |x, y| {
        let (x, y) = (x as i64, y as i64);
        let (x0, y0) = ((x - radius).max(0), (y - radius).max(0));
        let (x1, y1) = ((x + radius + 1).min(w), (y + radius + 1).min(h));
        let set = at(x1, y1) + at(x0, y0) - at(x0, y1) - at(x1, y0);
        let all = ((x1 - x0) * (y1 - y0)) as u32;
        Luma([if 2 * set > all { 255 } else { 0 }])
    })
}

fn area(b: &[f64; 4]) -> f64 {
    (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0)
}

fn overlap(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    w * h
}

/// The objects of `p` that can be cut out whole: nothing lies on them and other boxes cover under a
/// fifth of theirs.
fn cuttable(p: &Photo) -> Vec<usize> {
    (0..p.objects.len())
        .filter(|&i| !p.on.iter().any(|&(_, j)| j == i))
        .filter(|&i| {
            let b = &p.objects[i].1;
            let covered: f64 = (0..p.objects.len())
                .filter(|&j| j != i)
                .map(|j| overlap(b, &p.objects[j].1))
                .sum();
            area(b) > 0.0 && covered < 0.2 * area(b)
        })
        .collect()
}

fn cut(p: &Photo, i: usize) -> Option<Cutout> {
    let (class, b) = &p.objects[i];
    let (alpha, r) = foreground_mask(&p.image, *b)?;
    let rgb = image::imageops::crop_imm(&p.image, r[0], r[1], r[2] - r[0], r[3] - r[1]).to_image();
    Some(Cutout {
        rgb,
        alpha,
        class: class.clone(),
        bottom: r[3] as f64,
        photo_height: p.image.height() as f64,
    })
}

/// Brightness, per-channel gain and contrast, then maybe a blur: a light and a camera of its own.
fn jitter(c: &mut RgbImage, rng: &mut impl Rng) {
    let bright = rng.gen_range(0.8..1.2);
    let gain = [0, 1, 2].map(|_| rng.gen_range(0.93..1.07));
    let contrast = rng.gen_range(0.85..1.15);
    let n = (c.width() * c.height()).max(1) as f64;
    let mean: f64 = c.pixels().flat_map(|p| p.0).map(f64::from).sum::<f64>() / (3.0 * n);
    for p in c.pixels_mut() {
        for k in 0..3 {
            let v = ((p[k] as f64 - mean) * contrast + mean) * bright * gain[k];
            p[k] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    if rng.gen_bool(0.3) {
        *c = image::imageops::blur(c, rng.gen_range(0.6..1.4));
    }
}

/// Composed scene `index` of the series `seed`: one photo's table, and 2 to 4 objects cut out of the
/// photos (any of them, the table's too) pasted onto it.
pub fn compose(photos: &[Photo], seed: u64, index: u64) -> Result<Composed, GnetError> {
    if photos.len() < 2 {
        return Err(GnetError::Invalid(format!(
            "composing scenes needs at least 2 labelled photos, {} given",
            photos.len()
        )));
    }
    let pool: Vec<(usize, usize)> = photos
        .iter()
        .enumerate()
        .flat_map(|(p, ph)| cuttable(ph).into_iter().map(move |i| (p, i)))
        .collect();
    if pool.is_empty() {
        return Err(GnetError::Invalid(
            "no labelled object can be cut out whole (every one is under another or covered)"
                .into(),
        ));
    }
    let mut rng = crate::nn::rng(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let table = &photos[rng.gen_range(0..photos.len())];
    let (w, h) = table.image.dimensions();
    let mut image = table.image.clone();
    let mut objects = table.objects.clone();
    let mut on = table.on.clone();
    let mut sources = vec![table.name.clone()];
    // Where the table is: around the objects already on it.
    let (mut lo_x, mut hi_x, mut lo_y, mut hi_y) = (w as f64, 0f64, h as f64, 0f64);
    for (_, b) in &table.objects {
        lo_x = lo_x.min(b[0]);
        hi_x = hi_x.max(b[2]);
        lo_y = lo_y.min(b[3]);
        hi_y = hi_y.max(b[3]);
    }
    if table.objects.is_empty() {
        (lo_x, hi_x, lo_y, hi_y) = (
            0.2 * w as f64,
            0.8 * w as f64,
            0.4 * h as f64,
            0.9 * h as f64,
        );
    }
    let (lo_x, hi_x) = (
        (lo_x - 0.1 * w as f64).max(0.0),
        (hi_x + 0.1 * w as f64).min(w as f64),
    );
    let (lo_y, hi_y) = (
        lo_y.max(0.15 * h as f64),
        (hi_y + 0.05 * h as f64).min(h as f64),
    );
    let wanted = rng.gen_range(2..=4);
    let (mut pasted, mut stacked) = (0, 0);
    for _ in 0..wanted * 6 {
        if pasted == wanted {
            break;
        }
        let (p, i) = pool[rng.gen_range(0..pool.len())];
        let Some(mut c) = cut(&photos[p], i) else {
            continue;
        };
        // A stack: onto a larger object already there, its centre over that object's box.
        let support = rng
            .gen_bool(0.3)
            .then(|| {
                let a = area(&photos[p].objects[i].1);
                let big: Vec<usize> = (0..objects.len())
                    .filter(|&j| area(&objects[j].1) > 1.5 * a)
                    .collect();
                (!big.is_empty()).then(|| big[rng.gen_range(0..big.len())])
            })
            .flatten();
        let (cx, bottom) = match support {
            Some(j) => {
                let s = objects[j].1;
                (
                    rng.gen_range(s[0] + 0.3 * (s[2] - s[0])..s[0] + 0.7 * (s[2] - s[0])),
                    rng.gen_range(s[1] + 0.5 * (s[3] - s[1])..s[3]),
                )
            }
            None => (
                rng.gen_range(lo_x..hi_x),
                rng.gen_range(lo_y..hi_y.max(lo_y + 1.0)),
            ),
        };
        let horizon_src = HORIZON * c.photo_height;
        let horizon = HORIZON * h as f64;
        let scale = ((bottom - horizon) / (c.bottom - horizon_src) * (h as f64 / c.photo_height))
            .clamp(0.6, 1.6)
            * rng.gen_range(0.9..1.1);
        let (nw, nh) = (
            ((c.rgb.width() as f64 * scale).round() as u32).max(4),
            ((c.rgb.height() as f64 * scale).round() as u32).max(4),
        );
        let x0 = (cx - nw as f64 / 2.0).round();
        let y0 = (bottom - nh as f64).round();
        let b = [x0, y0, x0 + nw as f64, y0 + nh as f64];
        if b[0] < 0.0 || b[1] < 0.0 || b[2] > w as f64 || b[3] > h as f64 {
            continue;
        }
        // Another object it would cover: only one it stands in front of, and not much of it; its
        // support is covered by design.
        let clash = objects.iter().enumerate().any(|(j, (_, o))| {
            Some(j) != support
                && overlap(&b, o) > 0.0
                && (b[3] < o[3] || overlap(&b, o) > 0.35 * area(o))
        });
        if clash {
            continue;
        }
        if rng.gen_bool(0.5) {
            c.rgb = image::imageops::flip_horizontal(&c.rgb);
            c.alpha = image::imageops::flip_horizontal(&c.alpha);
        }
        jitter(&mut c.rgb, &mut rng);
        let rgb = image::imageops::resize(&c.rgb, nw, nh, image::imageops::FilterType::Triangle);
        let alpha =
            image::imageops::resize(&c.alpha, nw, nh, image::imageops::FilterType::Triangle);
        for y in 0..nh {
            for x in 0..nw {
                let a = alpha.get_pixel(x, y)[0] as f32 / 255.0;
                if a <= 0.0 {
                    continue;
                }
                let (px, py) = (x0 as u32 + x, y0 as u32 + y);
                let dst = image.get_pixel_mut(px, py);
                let src = rgb.get_pixel(x, y);
                for k in 0..3 {
                    dst[k] = (src[k] as f32 * a + dst[k] as f32 * (1.0 - a)).round() as u8;
                }
            }
        }
        if let Some(j) = support {
            on.push((objects.len(), j));
            stacked += 1;
        }
        objects.push((c.class.clone(), b));
        sources.push(photos[p].name.clone());
        pasted += 1;
    }
    sources.sort();
    sources.dedup();
    Ok(Composed {
        image,
        objects,
        on,
        sources,
        pasted,
        stacked,
    })
}

/// Twelve (or however many) scenes side by side, `columns` wide, each shrunk to `thumb` pixels wide,
/// the pasted objects' boxes drawn in yellow and the table's own in blue: what `train` learns from.
pub fn contact_sheet(scenes: &[Composed], columns: u32, thumb: u32) -> RgbImage {
    let columns = columns.max(1);
    let rows = (scenes.len() as u32).div_ceil(columns).max(1);
    let th = scenes.first().map_or(thumb / 2, |s| {
        (thumb as f64 * s.image.height() as f64 / s.image.width().max(1) as f64) as u32
    });
    let mut sheet = RgbImage::from_pixel(columns * (thumb + 4), rows * (th + 4), Rgb([30, 30, 30]));
    for (k, s) in scenes.iter().enumerate() {
        let mut t =
            image::imageops::resize(&s.image, thumb, th, image::imageops::FilterType::Triangle);
        let f = thumb as f64 / s.image.width().max(1) as f64;
        for (n, (_, b)) in s.objects.iter().enumerate() {
            let colour = if n + s.pasted >= s.objects.len() {
                Rgb([255, 220, 0])
            } else {
                Rgb([60, 140, 255])
            };
            draw_box(&mut t, [b[0] * f, b[1] * f, b[2] * f, b[3] * f], colour);
        }
        let (cx, cy) = (
            (k as u32 % columns) * (thumb + 4) + 2,
            (k as u32 / columns) * (th + 4) + 2,
        );
        image::imageops::replace(&mut sheet, &t, cx as i64, cy as i64);
    }
    sheet
}

fn draw_box(img: &mut RgbImage, b: [f64; 4], c: Rgb<u8>) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let [x0, y0, x1, y1] = b.map(|v| v.round() as i64);
    let mut put = |x: i64, y: i64| {
        if x >= 0 && y >= 0 && x < w && y < h {
            img.put_pixel(x as u32, y as u32, c);
        }
    };
    for x in x0..=x1 {
        put(x, y0);
        put(x, y1);
    }
    for y in y0..=y1 {
        put(x0, y);
        put(x1, y);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grey table with a red square on it, and a blue one standing on a larger green one.
    fn photo(name: &str) -> Photo {
        let mut image = RgbImage::from_pixel(320, 240, Rgb([150, 150, 150]));
        let mut fill = |b: [u32; 4], c: [u8; 3]| {
            for y in b[1]..b[3] {
                for x in b[0]..b[2] {
                    image.put_pixel(x, y, Rgb(c));
                }
            }
        };
        fill([40, 100, 80, 140], [220, 30, 30]);
        fill([150, 80, 270, 200], [30, 180, 40]);
        fill([190, 110, 230, 150], [30, 40, 220]);
        Photo {
            name: name.into(),
            image,
            objects: vec![
                ("cup".into(), [40.0, 100.0, 80.0, 140.0]),
                ("box".into(), [150.0, 80.0, 270.0, 200.0]),
                ("toy".into(), [190.0, 110.0, 230.0, 150.0]),
            ],
            on: vec![(2, 1)],
        }
    }

    #[test]
    fn the_mask_of_a_square_in_a_loose_box_is_the_square() {
        let p = photo("a/1.jpeg");
        // The red square with 10 px of table around it inside the box.
        let (mask, r) = foreground_mask(&p.image, [30.0, 90.0, 90.0, 150.0]).unwrap();
        assert_eq!(r, [30, 90, 90, 150]);
        let at = |x: u32, y: u32| mask.get_pixel(x - r[0], y - r[1])[0];
        assert!(at(60, 120) > 200, "the square's centre is the object's");
        assert!(at(45, 105) > 200, "near its corner too");
        assert!(at(32, 92) < 50, "the table in the box's corner is not");
        assert!(at(60, 92) < 50, "nor the table above the square");
        let set = mask.pixels().filter(|p| p[0] > 127).count();
        // 40 x 40 = 1600 of 3600, within the soft edge.
        assert!((1400..=1800).contains(&set), "{set} pixels set");
    }

    #[test]
    fn a_series_is_the_same_from_the_same_seed_and_lists_its_photos() {
        let photos = vec![photo("a/1.jpeg"), photo("a/2.jpeg"), photo("b/3.jpeg")];
        let a = compose(&photos, 7, 3).unwrap();
        let b = compose(&photos, 7, 3).unwrap();
        assert_eq!(a.image, b.image);
        assert_eq!(a.objects, b.objects);
        assert_eq!(a.sources, b.sources);
        let c = compose(&photos, 8, 3).unwrap();
        assert!(
            c.image != a.image || c.objects != a.objects,
            "another seed, another scene"
        );
        for s in [&a, &c] {
            assert!(s.pasted >= 1, "something was pasted");
            assert_eq!(s.objects.len(), 3 + s.pasted);
            assert!(s.sources.windows(2).all(|w| w[0] < w[1]));
            assert!(s
                .sources
                .iter()
                .all(|n| photos.iter().any(|p| &p.name == n)));
            // The table's own stack stays labelled.
            assert!(s.on.contains(&(2, 1)));
        }
    }

    #[test]
    fn pasted_objects_are_whole_objects_at_their_boxes_and_stacks_are_labelled() {
        let photos = vec![photo("a/1.jpeg"), photo("a/2.jpeg")];
        let mut stacks = 0;
        for index in 0..40 {
            let s = compose(&photos, 1, index).unwrap();
            for n in s.objects.len() - s.pasted..s.objects.len() {
                let (class, b) = &s.objects[n];
                // Only the red cup and the green box can be cut whole (the toy lies on the box).
                assert!(class == "cup" || class == "box", "{class}");
                let centre = s
                    .image
                    .get_pixel(((b[0] + b[2]) / 2.0) as u32, ((b[1] + b[3]) / 2.0) as u32);
                let hidden = s.objects[n + 1..].iter().any(|(_, o)| {
                    let c = [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0];
                    c[0] >= o[0] && c[0] <= o[2] && c[1] >= o[1] && c[1] <= o[3]
                });
                if class == "cup" && !hidden {
                    assert!(
                        centre[0] > 120 && centre[1] < 90,
                        "{centre:?} at a cup's centre"
                    );
                }
                assert!(b[2] <= 320.0 && b[3] <= 240.0 && b[0] >= 0.0 && b[1] >= 0.0);
            }
            for &(i, j) in &s.on[1..] {
                stacks += 1;
                let (a, b) = (&s.objects[i].1, &s.objects[j].1);
                let (cx, cy) = ((a[0] + a[2]) / 2.0, (a[1] + a[3]) / 2.0);
                assert!(cx > b[0] && cx < b[2] && cy > b[1] - (a[3] - a[1]) && a[3] <= b[3] + 1.0);
                assert!(area(b) > area(a));
            }
        }
        assert!(stacks > 0, "some of 40 scenes stack an object");
    }

    #[test]
    fn too_few_photos_or_nothing_to_cut_is_an_error_that_says_so() {
        let e = compose(&[photo("a/1.jpeg")], 1, 0)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("at least 2"), "{e}");
        let mut p = photo("a/1.jpeg");
        p.on = vec![(1, 0), (0, 1)];
        p.objects.truncate(2);
        let e = compose(&[p.clone(), p], 1, 0).err().unwrap().to_string();
        assert!(e.contains("cut out whole"), "{e}");
    }
}
