//! Colour attributes of a proposal: the dominant colour names of the pixels inside its box, after
//! dropping the pixels that look like the table around it (the ring just outside the box).

use image::RgbImage;
use serde::{Deserialize, Serialize};

pub const NAMES: [&str; 11] = [
    "black", "white", "grey", "red", "orange", "yellow", "green", "blue", "purple", "pink", "brown",
];

/// The colour name of one pixel (HSV thresholds; brown is dark orange/red).
pub fn name_of(rgb: [u8; 3]) -> usize {
    let [r, g, b] = rgb.map(|v| v as f32 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let v = max;
    let s = if max > 0.0 { (max - min) / max } else { 0.0 };
    if v < 0.2 {
        return 0;
    }
    if s < 0.2 || (max - min) < 0.08 {
        return if v > 0.75 {
            1
        } else if v < 0.35 {
            0
        } else {
            2
        };
    }
    let d = max - min;
    let mut h = if max == r {
        60.0 * ((g - b) / d)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    if h < 0.0 {
        h += 360.0;
    }
    // Dark orange is brown; dark red stays red (shaded red objects).
    if (12.0..40.0).contains(&h) && v < 0.5 && s > 0.3 {
        return 10;
    }
    match h {
        h if !(15.0..340.0).contains(&h) => 3,
        h if h < 40.0 => 4,
        h if h < 70.0 => 5,
        h if h < 165.0 => 6,
        h if h < 260.0 => 7,
        h if h < 300.0 => 8,
        _ => 9,
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColourShare {
    pub name: String,
    pub share: f32,
}

/// Colour names inside `bbox` (image pixels), most frequent first, with their share of the object's
/// pixels; names under `min_share` are dropped. Table pixels (names frequent in the ring around the
/// box) are removed first unless nothing would be left.
pub fn colours(img: &RgbImage, bbox: [f64; 4], min_share: f32) -> Vec<ColourShare> {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let [x1, y1, x2, y2] = bbox.map(|v| v.round() as i64);
    let (bw, bh) = ((x2 - x1).max(1), (y2 - y1).max(1));
    // Inner box (10% margin) for the object, a ring of 10% outside for the background.
    let inner = [x1 + bw / 10, y1 + bh / 10, x2 - bw / 10, y2 - bh / 10];
    let outer = [x1 - bw / 10, y1 - bh / 10, x2 + bw / 10, y2 + bh / 10];
    // About 5000 samples per box whatever its size.
    let step = ((bw * bh) as f64 / 5000.0).sqrt().max(1.0) as i64;
    let mut inside = [0u32; NAMES.len()];
    let mut ring = [0u32; NAMES.len()];
    let mut y = outer[1].max(0);
    while y < outer[3].min(h) {
        let mut x = outer[0].max(0);
        while x < outer[2].min(w) {
            let p = img.get_pixel(x as u32, y as u32).0;
            let n = name_of(p);
            let in_box = x >= x1 && x < x2 && y >= y1 && y < y2;
            if x >= inner[0] && x < inner[2] && y >= inner[1] && y < inner[3] {
                inside[n] += 1;
            } else if !in_box {
                ring[n] += 1;
            }
            x += step;
        }
        y += step;
    }
    let ring_total: u32 = ring.iter().sum();
    let background: Vec<bool> = ring
        .iter()
        .map(|&c| ring_total > 0 && c as f32 / ring_total as f32 > 0.3)
        .collect();
    let kept: u32 = inside
        .iter()
        .zip(&background)
        .filter(|(_, b)| !**b)
        .map(|(c, _)| *c)
        .sum();
    let use_bg = kept as f32 >= 0.15 * inside.iter().sum::<u32>() as f32 && kept > 0;
    let counts: Vec<u32> = inside
        .iter()
        .zip(&background)
        .map(|(&c, &b)| if use_bg && b { 0 } else { c })
        .collect();
    let total: u32 = counts.iter().sum();
    if total == 0 {
        return vec![];
    }
    let mut v: Vec<ColourShare> = counts
        .iter()
        .enumerate()
        .map(|(i, &c)| ColourShare {
            name: NAMES[i].to_string(),
            share: c as f32 / total as f32,
        })
        .filter(|c| c.share >= min_share)
        .collect();
    v.sort_by(|a, b| b.share.total_cmp(&a.share));
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_names() {
        assert_eq!(NAMES[name_of([10, 10, 10])], "black");
        assert_eq!(NAMES[name_of([240, 240, 235])], "white");
        assert_eq!(NAMES[name_of([128, 128, 130])], "grey");
        assert_eq!(NAMES[name_of([220, 30, 30])], "red");
        assert_eq!(NAMES[name_of([30, 60, 200])], "blue");
        assert_eq!(NAMES[name_of([240, 220, 40])], "yellow");
        assert_eq!(NAMES[name_of([40, 180, 60])], "green");
        assert_eq!(NAMES[name_of([240, 120, 200])], "pink");
        assert_eq!(NAMES[name_of([110, 60, 20])], "brown");
    }

    #[test]
    fn a_red_box_on_a_brown_table_is_red() {
        let mut img = RgbImage::from_pixel(200, 100, image::Rgb([120, 80, 40]));
        for y in 30..70 {
            for x in 50..120 {
                img.put_pixel(x, y, image::Rgb([210, 20, 25]));
            }
        }
        // The box is drawn loosely: it includes table pixels, which the ring identifies.
        let c = colours(&img, [40.0, 20.0, 130.0, 80.0], 0.2);
        assert_eq!(c[0].name, "red", "{c:?}");
        assert!(c.iter().all(|s| s.name != "brown"), "{c:?}");
    }
}
