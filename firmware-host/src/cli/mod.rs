//! The command line: one file per command, each a thin layer over the library.

pub mod bench;
pub mod bench_photos;
pub mod demo;
pub mod detect;
pub mod grasp;
pub mod ground;
pub mod latency;
pub mod monitor;
pub mod motion;
pub mod obs_model;
pub mod plan;
pub mod relate;
pub mod relate_sim;
pub mod replay;
pub mod run;
pub mod serve;
pub mod service;
pub mod sim_robot;
pub mod soak;
pub mod train;
pub mod weights;

/// A login for an appliance that requires authentication (`[zenoh.auth] users_file`).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct LoginArgs {
    /// The Zenoh user to log in as (a line of the appliance's users file, e.g. "monitor").
    #[arg(long, requires = "password_file")]
    pub user: Option<String>,
    /// A file holding that user's password on its first line.
    #[arg(long, requires = "user")]
    pub password_file: Option<std::path::PathBuf>,
}

impl LoginArgs {
    pub fn auth(&self) -> invigorate_transport::ZenohAuth {
        invigorate_transport::ZenohAuth {
            user: self.user.clone().unwrap_or_default(),
            password_file: self.password_file.clone(),
            users_file: None,
        }
    }
}

/// The process's peak resident memory (VmHWM), in MB, where /proc tells it.
pub fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Prints how an episode ended; a safe stop (a shutdown signal, a fault) is the process's failure
/// too, with its reason, so a service manager or a script sees it in the exit status.
pub fn report_end(
    verdict: &str,
    report: &invigorate::appliance::EpisodeReport,
) -> anyhow::Result<()> {
    println!(
        "{verdict}; {} questions; log {}",
        report.questions,
        report.log.display()
    );
    if let invigorate::appliance::EpisodeEnd::SafeStop(why) = &report.end {
        anyhow::bail!("safe stop: {why}");
    }
    Ok(())
}

/// What the trainers and evals take of the ImageNet crop encoder.
#[derive(clap::Args, Clone, Debug)]
pub struct CropArgs {
    /// Encode every box with the ImageNet crop encoder for the category head: the margins of its
    /// square crops, optionally `@SIDE` ("0,0.3" or "0,0.3@160"). Weights as they are bring their own.
    #[arg(long, value_parser = crops_arg)]
    pub crops: Option<invigorate_vision::efficientnet::CropSettings>,
    /// The category head reads the appearance, the COCO scores and the colours alone (not the
    /// detector's region features and the box's place).
    #[arg(long)]
    pub kind_cues_only: bool,
    #[arg(long, default_value = "weights/efficientnet-lite0.safetensors")]
    pub encoder: std::path::PathBuf,
    #[command(flatten)]
    pub compose: ComposeArgs,
}

/// Composed training scenes (`invigorate_gnet::compose`): the labelled objects cut out of the photos
/// and pasted onto other photos' tables, for the category head. A network trained without a photo
/// learns from none of the scenes holding its pixels.
#[derive(clap::Args, Clone, Debug)]
pub struct ComposeArgs {
    /// How many composed scenes (0: none).
    #[arg(long, default_value_t = 0)]
    pub composed: usize,
    /// The series they are drawn from.
    #[arg(long, default_value_t = 1)]
    pub composed_seed: u64,
    /// Keeps the scenes' features between runs (they take about a second each to see and encode);
    /// a file made with other settings is rebuilt.
    #[arg(long)]
    pub composed_cache: Option<std::path::PathBuf>,
}

/// What a composed-scene cache was made from, and the scenes.
#[derive(serde::Serialize, serde::Deserialize)]
struct ComposedCache {
    made_from: String,
    scenes: Vec<invigorate_gnet::data::Scene>,
}

impl ComposeArgs {
    /// Composed scenes only go into training: an error with weights as they are.
    pub fn refuse_with_weights_as_is(&self, as_is: bool) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.composed == 0 || !as_is,
            "--composed trains: it does not go with --weights-as-is"
        );
        Ok(())
    }

    /// The composed scenes of these arguments from the photos of `scenes` (their mirror images
    /// are not composed from: the cut-outs are flipped anyway).
    pub fn build(
        &self,
        detector: &invigorate_vision::nanodet::Detector,
        encoder: Option<(
            &invigorate_vision::efficientnet::EfficientNetLite0,
            &invigorate_vision::efficientnet::CropSettings,
        )>,
        scenes: &[invigorate_gnet::data::Scene],
    ) -> anyhow::Result<Vec<invigorate_gnet::data::Scene>> {
        use anyhow::Context;
        if self.composed == 0 {
            return Ok(vec![]);
        }
        let names: Vec<&str> = scenes
            .iter()
            .filter(|s| s.is_photo())
            .map(|s| s.name.as_str())
            .collect();
        let made_from = format!(
            "{} scenes of series {} from {names:?}, crops {:?}",
            self.composed,
            self.composed_seed,
            encoder.map(|e| e.1)
        );
        if let Some(path) = self.composed_cache.as_ref().filter(|p| p.is_file()) {
            let bytes = std::fs::read(path).with_context(|| format!("{}", path.display()))?;
            match ciborium::from_reader::<ComposedCache, _>(bytes.as_slice()) {
                Ok(c) if c.made_from == made_from => return Ok(c.scenes),
                Ok(_) => eprintln!("{}: made from other settings; rebuilding", path.display()),
                Err(e) => eprintln!("{}: unreadable ({e}); rebuilding", path.display()),
            }
        }
        let photos: Vec<_> = scenes
            .iter()
            .filter(|s| s.is_photo())
            .map(invigorate_gnet::data::photo_of)
            .collect::<Result<_, _>>()?;
        let t0 = std::time::Instant::now();
        let n = self.composed;
        let built = invigorate_gnet::data::composed_scenes(
            detector,
            encoder,
            &photos,
            n,
            self.composed_seed,
            |i| {
                if (i + 1) % 100 == 0 || i + 1 == n {
                    eprintln!(
                        "  composed {} of {n} scenes ({:.0} s)",
                        i + 1,
                        t0.elapsed().as_secs_f64()
                    );
                }
            },
        )?;
        if let Some(path) = &self.composed_cache {
            let mut bytes = vec![];
            let cache = ComposedCache {
                made_from,
                scenes: built,
            };
            ciborium::into_writer(&cache, &mut bytes)?;
            std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))?;
            return Ok(cache.scenes);
        }
        Ok(built)
    }
}

fn crops_arg(s: &str) -> Result<invigorate_vision::efficientnet::CropSettings, String> {
    invigorate_vision::efficientnet::CropSettings::parse(s)
}

impl CropArgs {
    /// The encoder, where `crops` (or `--crops`) asks for one, with the settings to use.
    pub fn encoder(
        &self,
        crops: Option<&invigorate_vision::efficientnet::CropSettings>,
    ) -> anyhow::Result<
        Option<(
            std::sync::Arc<invigorate_vision::efficientnet::EfficientNetLite0>,
            invigorate_vision::efficientnet::CropSettings,
        )>,
    > {
        let Some(crops) = crops.or(self.crops.as_ref()) else {
            return Ok(None);
        };
        let bytes = std::fs::read(&self.encoder)
            .map_err(|e| anyhow::anyhow!("{}: {e}", self.encoder.display()))?;
        let net = invigorate_vision::efficientnet::EfficientNetLite0::from_bytes(bytes)
            .map_err(|e| anyhow::anyhow!("{}: {e}", self.encoder.display()))?;
        Ok(Some((std::sync::Arc::new(net), crops.clone())))
    }

    /// The photos under `data` with the detector's features, and the encoder's where `crops` says
    /// (the settings of weights as they are win over `--crops`), then the composed scenes asked for.
    pub fn load(
        &self,
        detector: &invigorate_vision::nanodet::Detector,
        data: &std::path::Path,
        mirrored: bool,
        crops: Option<&invigorate_vision::efficientnet::CropSettings>,
    ) -> anyhow::Result<Vec<invigorate_gnet::data::Scene>> {
        let enc = self.encoder(crops)?;
        let enc = enc.as_ref().map(|(n, c)| (n.as_ref(), c));
        let mut scenes =
            invigorate_gnet::data::load_encoded(detector, enc, data, mirrored, |_, _, _| Ok(()))?;
        let composed = self.compose.build(detector, enc, &scenes)?;
        scenes.extend(composed);
        Ok(scenes)
    }

    /// The training settings these arguments add.
    pub fn config(&self, cfg: invigorate_gnet::TrainConfig) -> invigorate_gnet::TrainConfig {
        invigorate_gnet::TrainConfig {
            crops: self.crops.clone(),
            category_region: !self.kind_cues_only,
            ..cfg
        }
    }
}

/// `--train-photos` and `--draw` as the evals take them (not with weights as they are).
pub fn train_photos_arg(
    count: Option<usize>,
    draw: u64,
    as_is: bool,
) -> anyhow::Result<Option<invigorate_gnet::eval::TrainPhotos>> {
    anyhow::ensure!(
        count.is_none() || !as_is,
        "--train-photos retrains per photo: it does not go with --weights-as-is"
    );
    Ok(count.map(|count| invigorate_gnet::eval::TrainPhotos { count, draw }))
}

/// What `--train-photos` adds to an eval's "how".
pub fn train_photos_said(count: Option<usize>, draw: u64) -> String {
    match count {
        Some(k) => format!(", each time on {k} of the other photos only (draw {draw})"),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fewer_training_photos_go_with_retraining_only() {
        assert_eq!(train_photos_arg(None, 1, true).unwrap(), None);
        let sub = train_photos_arg(Some(10), 3, false).unwrap().unwrap();
        assert_eq!((sub.count, sub.draw), (10, 3));
        let err = train_photos_arg(Some(10), 1, true).unwrap_err().to_string();
        assert!(
            err.contains("--train-photos") && err.contains("--weights-as-is"),
            "{err}"
        );
        assert_eq!(
            train_photos_said(Some(10), 2),
            ", each time on 10 of the other photos only (draw 2)"
        );
        assert_eq!(train_photos_said(None, 2), "");
    }
}
