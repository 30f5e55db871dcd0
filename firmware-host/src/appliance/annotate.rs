//! One annotated PNG per step: the camera view with the candidates (track ids, captions), the believed
//! blocking relations as arrows, the target belief as bars, and the question or grasp.

use std::path::Path;
use std::sync::OnceLock;

use image::RgbImage;
use invigorate_msg::{Action, Goal, Observation};
use invigorate_planner::{Belief, Decision};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

const FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Registers the label font once; false (and no PNGs) when the machine has none.
pub fn font_ready() -> bool {
    static READY: OnceLock<bool> = OnceLock::new();
    *READY.get_or_init(|| match std::fs::read(FONT) {
        Ok(bytes) => plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            Box::leak(bytes.into_boxed_slice()),
        )
        .is_ok(),
        Err(_) => false,
    })
}

pub struct Frame<'a> {
    pub step: usize,
    /// What the camera saw (the photo, or the simulator's render of its table).
    pub picture: &'a RgbImage,
    pub observation: &'a Observation,
    pub belief: &'a Belief,
    pub decision: Option<&'a Decision>,
    pub caption: Option<&'a str>,
    /// What the person asked for.
    pub expression: &'a str,
}

/// Panel widths beside and under the picture.
const SIDE: u32 = 320;
const FOOT: u32 = 60;

pub fn draw(f: &Frame, out: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let (w, h) = f.picture.dimensions();
    let (cw, ch) = (w + SIDE, h + FOOT);
    let mut canvas = RgbImage::from_pixel(cw, ch, image::Rgb([30, 30, 34]));
    image::imageops::replace(&mut canvas, f.picture, 0, 0);
    let mut buf = canvas.into_raw();
    draw_overlays(f, &mut buf, (w, h))?;
    let img = RgbImage::from_raw(cw, ch, buf).ok_or("canvas size")?;
    img.save(out)?;
    Ok(())
}

fn draw_overlays(
    f: &Frame,
    buf: &mut [u8],
    (w, h): (u32, u32),
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(buf, (w + SIDE, h + FOOT)).into_drawing_area();
    let label = ("sans-serif", 14).into_font().color(&WHITE);
    let centre = |b: &[f64; 4]| (((b[0] + b[2]) / 2.0) as i32, ((b[1] + b[3]) / 2.0) as i32);
    // Believed blocking: an arrow from the object on top to the one under it (belief > 0.5).
    for rel in &f.belief.relations {
        let (a, b) = (rel.a, rel.b);
        let (top, under) = if rel.p[0] > 0.5 {
            (b, a)
        } else if rel.p[1] > 0.5 {
            (a, b)
        } else {
            continue;
        };
        let find = |id| f.observation.object(id).map(|o| centre(&o.bbox));
        if let (Some(p), Some(q)) = (find(top), find(under)) {
            root.draw(&PathElement::new(vec![p, q], YELLOW.stroke_width(3)))?;
            root.draw(&Circle::new(q, 5, YELLOW.filled()))?;
        }
    }
    for d in &f.observation.objects {
        let b = d.bbox;
        let asked = matches!(f.decision.map(|d| &d.action), Some(Action::Ask { object, .. }) | Some(Action::Grasp { object, .. }) if *object == d.id);
        let style = if asked {
            RED.stroke_width(3)
        } else {
            WHITE.stroke_width(1)
        };
        root.draw(&Rectangle::new(
            [(b[0] as i32, b[1] as i32), (b[2] as i32, b[3] as i32)],
            style,
        ))?;
        root.draw(&Text::new(
            format!(
                "#{} {}",
                d.id,
                d.caption.strip_prefix("the ").unwrap_or(&d.caption)
            ),
            (b[0] as i32 + 2, b[1] as i32 + 2),
            label.clone(),
        ))?;
    }
    // Target belief bars.
    let panel_x = w as i32 + 10;
    root.draw(&Text::new(
        format!("step {}: target belief", f.step),
        (panel_x, 10),
        ("sans-serif", 16).into_font().color(&WHITE),
    ))?;
    if let Some(d) = f.decision {
        for (k, g) in d.targets.iter().take(16).enumerate() {
            let y = 40 + k as i32 * 26;
            let name = match g.goal {
                Goal::Object(id) => format!("#{id}"),
                Goal::Hidden => "hidden".into(),
            };
            root.draw(&Text::new(name, (panel_x, y), label.clone()))?;
            root.draw(&Rectangle::new(
                [
                    (panel_x + 60, y),
                    (panel_x + 60 + (g.p * 220.0) as i32, y + 16),
                ],
                RGBColor(80, 160, 230).filled(),
            ))?;
            root.draw(&Text::new(
                format!("{:.2}", g.p),
                (panel_x + 66 + (g.p * 220.0) as i32, y),
                label.clone(),
            ))?;
        }
    }
    let what = match (f.decision.map(|d| &d.action), f.caption) {
        (Some(Action::Ask { pointing, .. }), Some(c)) => format!(
            "Do you mean {c}?{}",
            if *pointing { "  (pointing)" } else { "" }
        ),
        (Some(Action::AskOpen), _) => crate::appliance::act::OPEN_QUESTION.to_string(),
        (
            Some(Action::Grasp {
                object,
                hand_over: true,
                ..
            }),
            _,
        ) => format!("grasp #{object} and hand it over"),
        (
            Some(Action::Grasp {
                object,
                goal: Goal::Hidden,
                ..
            }),
            _,
        ) => format!("grasp #{object}: the target is believed hidden under it"),
        (
            Some(Action::Grasp {
                object,
                goal: Goal::Object(g),
                ..
            }),
            _,
        ) => format!("grasp #{object}: it lies on the target #{g}"),
        (Some(a), _) => format!("{a:?}"),
        (None, _) => "waiting".into(),
    };
    let what = format!("\"{}\"  ->  {what}", f.expression);
    root.draw(&Text::new(
        what,
        (10, h as i32 + 30),
        ("sans-serif", 20)
            .into_font()
            .color(&WHITE)
            .pos(Pos::new(HPos::Left, VPos::Center)),
    ))?;
    root.present()?;
    Ok(())
}
