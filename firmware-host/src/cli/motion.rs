//! `invigorate motion ...`: plan a grasp on the built-in Fetch model and plot or print it.

use std::path::PathBuf;

use anyhow::Context;
use invigorate_motion::{default_planner, GraspTarget};
use invigorate_msg::JointTrajectory;
use plotters::prelude::*;

#[derive(clap::Subcommand)]
pub enum MotionCmd {
    /// Plan a grasp and plot every arm joint's position, velocity and acceleration over time (PNG).
    Plot {
        /// Grasp point x y z in base_link (metres).
        #[arg(long, num_args = 3, default_values_t = [0.75, 0.1, 0.80])]
        at: Vec<f64>,
        /// Closing direction yaw (rad).
        #[arg(long, default_value_t = 0.4)]
        yaw: f64,
        #[arg(long, default_value = "out/grasp.png")]
        out: PathBuf,
        /// A TrueType font for the labels (Debian's fonts-dejavu-core).
        #[arg(
            long,
            default_value = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"
        )]
        font: PathBuf,
    },
}

pub fn run(cmd: MotionCmd) -> anyhow::Result<()> {
    match cmd {
        MotionCmd::Plot { at, yaw, out, font } => {
            let p = default_planner();
            let torso = p.kin.cfg.poses.work_torso;
            let target = GraspTarget {
                position: [at[0], at[1], at[2]],
                yaw,
                width: 0.05,
            };
            let plan = p.grasp(&p.kin.cfg.poses.tuck, torso, &target)?;
            let mut joined = plan.arm[0].trajectory.clone();
            let t0 = plan.arm[0].duration();
            for pt in &plan.arm[1].trajectory.points[1..] {
                let mut q = pt.clone();
                q.time_from_start += t0;
                joined.points.push(q);
            }
            let bytes = std::fs::read(&font)
                .with_context(|| format!("reading the label font {}", font.display()))?;
            plotters::style::register_font(
                "sans-serif",
                FontStyle::Normal,
                Box::leak(bytes.into_boxed_slice()),
            )
            .map_err(|_| anyhow::anyhow!("{}: not a usable TrueType font", font.display()))?;
            if let Some(dir) = out.parent() {
                std::fs::create_dir_all(dir)?;
            }
            plot(&joined, t0, &out)
                .map_err(|e| anyhow::anyhow!("drawing {}: {e}", out.display()))?;
            println!(
                "grasp at {:?}: approach {:.2} s (segments {:?}), retreat to hand-over {:.2} s; {} points at {} Hz -> {}",
                target.position,
                plan.arm[0].duration(),
                plan.arm[0].segment_durations,
                plan.arm[1].duration(),
                joined.points.len(),
                p.kin.cfg.controller_rate_hz,
                out.display()
            );
            Ok(())
        }
    }
}

/// Which per-joint vector of a trajectory point a panel shows.
type Field = fn(&invigorate_msg::TrajectoryPoint) -> &Vec<f64>;

fn plot(
    t: &JointTrajectory,
    close_at: f64,
    out: &std::path::Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(out, (1200, 1100)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 1));
    let end = t.points.last().map_or(1.0, |p| p.time_from_start);
    let series: [(&str, &str, Field); 3] = [
        ("Joint positions", "rad", |p| &p.positions),
        ("Joint velocities", "rad/s", |p| &p.velocities),
        ("Joint accelerations", "rad/s^2", |p| &p.accelerations),
    ];
    for (area, (title, unit, get)) in panels.iter().zip(series) {
        let (lo, hi) = t
            .points
            .iter()
            .flat_map(|p| get(p).iter().copied())
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let pad = 0.05 * (hi - lo).max(1e-3);
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{title} (gripper closes at {close_at:.2} s)"),
                ("sans-serif", 22),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..end, (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("time from start (s)")
            .y_desc(unit)
            .draw()?;
        for (j, name) in t.joint_names.iter().enumerate() {
            let colour = Palette99::pick(j).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    t.points.iter().map(|p| (p.time_from_start, get(p)[j])),
                    colour.stroke_width(2),
                ))?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
        }
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(close_at, lo - pad), (close_at, hi + pad)],
            BLACK.stroke_width(1),
        )))?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
