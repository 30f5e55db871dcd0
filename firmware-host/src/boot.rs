//! Boot checks: every weight file in weights/manifest.toml is present and has its recorded sha256.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    #[serde(default)]
    pub weights: Vec<WeightEntry>,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WeightEntry {
    pub name: String,
    /// Relative to the manifest's folder.
    pub file: String,
    pub sha256: String,
    /// How the file was made: "converted: ..." or "trained: ...", with the command.
    pub source: String,
    pub license: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<String>,
    /// Whether the appliance loads it at boot (false: verified and documented, used by the
    /// benchmarks by path, kept out of the robot until it beats what stands in for it).
    #[serde(default = "yes", skip_serializing_if = "is_yes")]
    pub boot: bool,
}

fn yes() -> bool {
    true
}

fn is_yes(b: &bool) -> bool {
    *b
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BootError {
    #[error("{0}: cannot read the weights manifest: {1}")]
    Manifest(PathBuf, String),
    #[error("{0}: missing (listed in the manifest as '{1}')")]
    Missing(PathBuf, String),
    #[error("{path}: sha256 {got} does not match the manifest's {want}: the file is truncated or corrupt")]
    Corrupt {
        path: PathBuf,
        want: String,
        got: String,
    },
}

pub use invigorate_vision::nanodet::convert::sha256_hex;

const MANIFEST_HEADER: &str = "\
# Every weight file the appliance loads, with where it came from. `invigorate weights verify` (and the
# appliance at boot) checks each file's sha256 and refuses to start on a missing or corrupt one.
# Written by the converters (`invigorate weights convert-nanodet ...`); `source` says how to remake a file.
";

/// Whether `weights` were trained on the photos under `data`: the manifest beside them lists the
/// file (by its sha256) with a source that names the folder it read ("(data ../shared/data/...:",
/// relative to the folder above the manifest's). The entry's name if so: a figure of these weights
/// on these photos is in-sample.
pub fn trained_on(weights: &Path, data: &Path) -> Option<String> {
    let weights = weights.canonicalize().ok()?;
    let folder = weights.parent()?;
    let m = parse_manifest(&std::fs::read_to_string(folder.join("manifest.toml")).ok()?).ok()?;
    let sha = sha256_hex(&std::fs::read(&weights).ok()?);
    let entry = m.weights.iter().find(|w| w.sha256 == sha)?;
    let named = entry
        .source
        .split("(data ")
        .nth(1)?
        .split([':', ')'])
        .next()?;
    let read = folder.parent()?.join(named.trim()).canonicalize().ok()?;
    (read == data.canonicalize().ok()?).then(|| entry.name.clone())
}

/// What a `--weights-as-is` figure on `data` says of itself: in-sample where the weights were
/// trained on those photos (`trained_on`), nothing otherwise.
pub fn in_sample_note(weights: &Path, data: &Path) -> String {
    match trained_on(weights, data) {
        Some(name) => format!(
            "; IN-SAMPLE: weights/manifest.toml's '{name}' was trained on these photos, so this is \
             no held-out figure (leave-one-photo-out, without --weights-as-is, is the one that counts)"
        ),
        None => String::new(),
    }
}

/// A manifest's text, parsed (every field named; an unknown one is an error).
pub fn parse_manifest(text: &str) -> Result<Manifest, String> {
    toml::from_str(text).map_err(|e| e.to_string())
}

/// Adds `entry` to the manifest, replacing an entry of the same name; keeps the others.
pub fn upsert(manifest: &Path, entry: WeightEntry) -> Result<(), BootError> {
    let mut m = match std::fs::read_to_string(manifest) {
        Ok(text) => toml::from_str::<Manifest>(&text)
            .map_err(|e| BootError::Manifest(manifest.into(), e.to_string()))?,
        Err(_) => Manifest { weights: vec![] },
    };
    m.weights.retain(|w| w.name != entry.name);
    m.weights.push(entry);
    m.weights.sort_by(|a, b| a.name.cmp(&b.name));
    let body =
        toml::to_string(&m).map_err(|e| BootError::Manifest(manifest.into(), e.to_string()))?;
    std::fs::write(manifest, format!("{MANIFEST_HEADER}\n{body}"))
        .map_err(|e| BootError::Manifest(manifest.into(), e.to_string()))
}

/// A weight file that matched its manifest entry, with its bytes (read once, for the loader too).
pub struct Verified {
    pub entry: WeightEntry,
    pub path: PathBuf,
    pub bytes: Vec<u8>,
}

impl std::fmt::Debug for Verified {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {} bytes)",
            self.entry.name,
            self.path.display(),
            self.bytes.len()
        )
    }
}

/// Checks every listed file.
pub fn verify(manifest: &Path) -> Result<Vec<Verified>, BootError> {
    let text = std::fs::read_to_string(manifest)
        .map_err(|e| BootError::Manifest(manifest.into(), e.to_string()))?;
    let m = parse_manifest(&text).map_err(|e| BootError::Manifest(manifest.into(), e))?;
    let dir = manifest.parent().unwrap_or(Path::new("."));
    m.weights
        .into_iter()
        .map(|w| verify_entry(dir, w))
        .collect()
}

/// Checks one listed file (in the manifest's folder `dir`) against its sha256.
fn verify_entry(dir: &Path, w: WeightEntry) -> Result<Verified, BootError> {
    let path = dir.join(&w.file);
    let bytes =
        std::fs::read(&path).map_err(|_| BootError::Missing(path.clone(), w.name.clone()))?;
    let got = sha256_hex(&bytes);
    if !got.eq_ignore_ascii_case(w.sha256.trim()) {
        return Err(BootError::Corrupt {
            path,
            want: w.sha256,
            got,
        });
    }
    Ok(Verified {
        entry: w,
        path,
        bytes,
    })
}

pub use invigorate_msg::NetworkReady;

/// The loaded networks.
pub struct Networks {
    pub detector: Option<std::sync::Arc<invigorate_vision::nanodet::Detector>>,
    /// G-Net with its objectness and the word vectors it reads (both entries in the manifest).
    pub grounding: Option<std::sync::Arc<invigorate_gnet::Grounding>>,
    /// The ImageNet crop encoder, where the manifest boots it.
    pub encoder: Option<std::sync::Arc<invigorate_vision::efficientnet::EfficientNetLite0>>,
    pub ready: Vec<NetworkReady>,
}

/// Boot: verify every file, load each network it names and run it once.
pub fn boot_networks(manifest: &Path) -> anyhow::Result<Networks> {
    let mut nets = Networks {
        detector: None,
        grounding: None,
        encoder: None,
        ready: vec![],
    };
    let (mut gnet, mut words, mut rnet, mut depth) = (None, None, None, None);
    for Verified { entry, path, bytes } in verify(manifest)? {
        if !entry.boot {
            continue;
        }
        let t = std::time::Instant::now();
        match entry.name.as_str() {
            "nanodet-coco" => {
                let cfg = invigorate_vision::nanodet::Config::default();
                let det = invigorate_vision::nanodet::Detector::from_bytes(bytes, &cfg)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                let grey = image::RgbImage::from_pixel(640, 480, image::Rgb([128, 128, 128]));
                det.detect(&grey)
                    .map_err(|e| anyhow::anyhow!("{}: warm-up pass failed: {e}", path.display()))?;
                nets.detector = Some(std::sync::Arc::new(det));
            }
            "efficientnet-lite0" => {
                let net = invigorate_vision::efficientnet::EfficientNetLite0::from_bytes(bytes)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                let side = invigorate_vision::efficientnet::IMAGENET_SIDE;
                let grey = image::RgbImage::from_pixel(side, side, image::Rgb([128, 128, 128]));
                net.pooled(&grey)
                    .map_err(|e| anyhow::anyhow!("{}: warm-up pass failed: {e}", path.display()))?;
                nets.encoder = Some(std::sync::Arc::new(net));
            }
            "gnet" => {
                gnet = Some(
                    invigorate_gnet::GNet::from_bytes(&bytes)
                        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
                );
            }
            "rnet" => {
                rnet = Some(
                    invigorate_gnet::rnet::RNet::from_bytes(&bytes)
                        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
                );
            }
            "rnet-depth" => {
                let d = invigorate_gnet::depth_relations::DepthRelations::from_bytes(&bytes)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                // Warm-up: two overlapping boxes with heights.
                d.relations(
                    &[[10.0, 10.0, 200.0, 200.0], [100.0, 100.0, 300.0, 300.0]],
                    (640, 480),
                    &|b| vec![0.75, 0.75 + b[0] / 4000.0],
                )
                .map_err(|e| anyhow::anyhow!("{}: warm-up pass failed: {e}", path.display()))?;
                depth = Some(d);
            }
            "glove-6b-50d" => {
                words = Some(
                    invigorate_gnet::WordVectors::from_bytes(&bytes)
                        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
                );
            }
            other => anyhow::bail!(
                "{}: no loader for the network '{other}'",
                manifest.display()
            ),
        }
        nets.ready.push(NetworkReady {
            name: entry.name,
            sha256: entry.sha256,
            warmup_ms: t.elapsed().as_secs_f64() * 1e3,
        });
    }
    nets.grounding = match (gnet, words) {
        (Some(net), Some(words)) => {
            let mut g = invigorate_gnet::Grounding::new(net, words);
            if let Some(r) = rnet.take() {
                g = g.with_rnet(r);
            }
            if let Some(d) = depth.take() {
                g = g.with_depth_relations(d);
            }
            match (&nets.encoder, g.crops().is_some()) {
                (Some(e), _) => g = g.with_encoder(e.clone()),
                (None, true) => anyhow::bail!(
                    "{}: G-Net's category head reads the crop encoder's appearance; the manifest does not boot 'efficientnet-lite0'",
                    manifest.display()
                ),
                (None, false) => {}
            }
            // Warm-up: a request parsed, scored and captioned on a blank frame's boxes.
            if let Some(det) = &nets.detector {
                let grey = image::RgbImage::from_pixel(640, 480, image::Rgb([128, 128, 128]));
                let frame = det.detect(&grey).map_err(|e| anyhow::anyhow!("G-Net warm-up: {e}"))?;
                let e = g.parse("the red cup under the box")?;
                let warm = || -> Result<(), invigorate_gnet::GnetError> {
                    let seen = g.see(&frame, &grey)?;
                    let boxes = [[10.0, 10.0, 200.0, 200.0], [100.0, 100.0, 300.0, 300.0]];
                    let mut feats = g.features(&frame, &grey, &seen, &boxes)?;
                    g.encode_missing(&grey, &mut feats)?;
                    g.scores(&e, &feats, seen.image)?;
                    g.captions(&feats, seen.image)?;
                    g.relations(&frame, &grey, &feats).transpose()?;
                    Ok(())
                };
                warm().map_err(|e| anyhow::anyhow!("G-Net warm-up: {e}"))?;
            }
            Some(std::sync::Arc::new(g))
        }
        (None, None) => None,
        _ => anyhow::bail!(
            "{}: G-Net ('gnet') and its word vectors ('glove-6b-50d') come together; the manifest lists only one",
            manifest.display()
        ),
    };
    if depth.is_some() {
        anyhow::bail!(
            "{}: R-Net's depth half ('rnet-depth') boots beside G-Net ('gnet'), which the manifest does not list",
            manifest.display()
        );
    }
    if rnet.is_some() {
        anyhow::bail!(
            "{}: R-Net ('rnet') reads the features G-Net's boot pools; the manifest lists no G-Net",
            manifest.display()
        );
    }
    Ok(nets)
}

/// `g` with the ImageNet crop encoder beside it where its category head reads the boxes' appearance
/// (the encoder's weights from the default manifest's folder, verified there).
pub fn with_encoder_if_needed(
    g: invigorate_gnet::Grounding,
) -> anyhow::Result<invigorate_gnet::Grounding> {
    if g.crops().is_none() || g.encoder.is_some() {
        return Ok(g);
    }
    let manifest = default_manifest();
    let text = std::fs::read_to_string(&manifest)
        .map_err(|e| BootError::Manifest(manifest.clone(), e.to_string()))?;
    let m = parse_manifest(&text).map_err(|e| BootError::Manifest(manifest.clone(), e))?;
    let dir = manifest.parent().unwrap_or(Path::new("."));
    // Only the encoder's file is read and hashed: the caller has its other networks already.
    let entry = m
        .weights
        .into_iter()
        .find(|w| w.name == "efficientnet-lite0")
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{}: G-Net's category head reads the crop encoder's appearance; the manifest lists no 'efficientnet-lite0'",
                manifest.display()
            )
        })?;
    let v = verify_entry(dir, entry)?;
    let net = invigorate_vision::efficientnet::EfficientNetLite0::from_bytes(v.bytes)
        .map_err(|e| anyhow::anyhow!("{}: {e}", v.path.display()))?;
    Ok(g.with_encoder(std::sync::Arc::new(net)))
}

/// Where the weights are: `$INVIGORATE_WEIGHTS` (a folder holding manifest.toml), else the
/// package's folder beside the binary (`/usr/bin/invigorate` reads `/usr/share/invigorate/weights`),
/// else the source tree's weights/ (a binary run from its build folder).
pub fn default_manifest() -> PathBuf {
    if let Some(dir) = std::env::var_os("INVIGORATE_WEIGHTS") {
        return PathBuf::from(dir).join("manifest.toml");
    }
    let packaged = std::env::current_exe().ok().and_then(|exe| {
        let m = exe
            .parent()?
            .parent()?
            .join("share/invigorate/weights/manifest.toml");
        m.is_file().then_some(m)
    });
    packaged
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights/manifest.toml"))
}

/// Boot from the default manifest, printing each verified network's line.
pub fn boot_and_report() -> anyhow::Result<Networks> {
    boot_and_report_from(&default_manifest())
}

/// Boot from `manifest`, printing each verified network's line.
pub fn boot_and_report_from(manifest: &Path) -> anyhow::Result<Networks> {
    let nets = boot_networks(manifest)?;
    for n in &nets.ready {
        println!(
            "boot: {} verified (sha256 {}...) and warmed up in {:.0} ms",
            n.name,
            &n.sha256[..12.min(n.sha256.len())],
            n.warmup_ms
        );
    }
    Ok(nets)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A figure of the shipped G-Net on the real scenes is in-sample (its manifest entry says it
    /// read them); on another folder, or for a file the manifest does not list, nothing is said.
    #[test]
    #[cfg_attr(
        not(real_scenes),
        ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
    )]
    fn a_figure_of_weights_on_their_own_training_photos_says_it_is_in_sample() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let shared = std::env::var_os("INVIGORATE_SHARED")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join("../shared"));
        let scenes = shared.join("data/real-scenes");
        let gnet = root.join("weights/gnet.safetensors");
        // The manifest names ../shared beside the repository: where INVIGORATE_SHARED points
        // elsewhere, the shipped entry does not name that folder.
        let beside = root.join("../shared/data/real-scenes");
        if scenes.canonicalize().ok() == beside.canonicalize().ok() {
            assert_eq!(trained_on(&gnet, &scenes).as_deref(), Some("gnet"));
            let note = in_sample_note(&gnet, &scenes);
            assert!(
                note.starts_with("; IN-SAMPLE: weights/manifest.toml's 'gnet'"),
                "{note}"
            );
        }
        // Another folder: nothing said.
        assert_eq!(trained_on(&gnet, &scenes.join("nus_single")), None);
        // A file the manifest does not list (changed bytes, beside a copy of the manifest): nothing.
        let dir = std::env::temp_dir().join(format!("trained-on-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(
            root.join("weights/manifest.toml"),
            dir.join("manifest.toml"),
        )
        .unwrap();
        let mut bytes = std::fs::read(&gnet).unwrap();
        *bytes.last_mut().unwrap() ^= 1;
        std::fs::write(dir.join("gnet.safetensors"), bytes).unwrap();
        assert_eq!(trained_on(&dir.join("gnet.safetensors"), &scenes), None);
        assert_eq!(in_sample_note(&dir.join("gnet.safetensors"), &scenes), "");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_and_corrupt_files_are_named() {
        let dir = std::env::temp_dir().join(format!("invigorate-boot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let data = b"weights".to_vec();
        std::fs::write(dir.join("net.safetensors"), &data).unwrap();
        let entry = |file: &str, sha: &str| {
            format!("[[weights]]\nname = \"net\"\nfile = \"{file}\"\nsha256 = \"{sha}\"\nsource = \"test\"\nlicense = \"MIT\"\n")
        };
        let m = dir.join("manifest.toml");
        std::fs::write(&m, entry("net.safetensors", &sha256_hex(&data))).unwrap();
        assert_eq!(verify(&m).unwrap().len(), 1);
        std::fs::write(dir.join("net.safetensors"), &data[..3]).unwrap();
        let e = verify(&m).unwrap_err();
        assert!(
            matches!(e, BootError::Corrupt { .. }) && e.to_string().contains("net.safetensors"),
            "{e}"
        );
        std::fs::write(&m, entry("gone.safetensors", "00")).unwrap();
        assert!(verify(&m)
            .unwrap_err()
            .to_string()
            .contains("gone.safetensors: missing"));
        std::fs::write(&m, "weights = 3").unwrap();
        assert!(matches!(verify(&m), Err(BootError::Manifest(..))));
    }

    #[test]
    fn rnet_boots_with_gnet_where_the_manifest_says_so_and_not_without_it() {
        let weights = Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights");
        let text = std::fs::read_to_string(weights.join("manifest.toml")).unwrap();
        let mut m: Manifest = toml::from_str(&text).unwrap();
        for w in &mut m.weights {
            w.file = weights.join(&w.file).display().to_string();
            w.boot = true;
        }
        let dir = std::env::temp_dir().join(format!("boot-rnet-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("manifest.toml");
        std::fs::write(&path, toml::to_string(&m).unwrap()).unwrap();
        let nets = boot_networks(&path).unwrap();
        assert!(nets.grounding.unwrap().rnet.is_some());
        assert!(nets.ready.iter().any(|n| n.name == "rnet"));
        assert!(nets.encoder.is_some());
        m.weights
            .retain(|w| w.name == "rnet" || w.name == "nanodet-coco");
        std::fs::write(&path, toml::to_string(&m).unwrap()).unwrap();
        let e = boot_networks(&path).err().unwrap().to_string();
        assert!(e.contains("R-Net ('rnet') reads the features"), "{e}");
        let mut m: Manifest = toml::from_str(&text).unwrap();
        m.weights
            .retain(|w| w.name == "rnet-depth" || w.name == "nanodet-coco");
        for w in &mut m.weights {
            w.file = weights.join(&w.file).display().to_string();
        }
        std::fs::write(&path, toml::to_string(&m).unwrap()).unwrap();
        let e = boot_networks(&path).err().unwrap().to_string();
        assert!(e.contains("('rnet-depth') boots beside G-Net"), "{e}");
        // G-Net's head reads the crop encoder's appearance: without the encoder it does not boot.
        let mut m: Manifest = toml::from_str(&text).unwrap();
        m.weights.retain(|w| w.name != "efficientnet-lite0");
        for w in &mut m.weights {
            w.file = weights.join(&w.file).display().to_string();
        }
        std::fs::write(&path, toml::to_string(&m).unwrap()).unwrap();
        let e = boot_networks(&path).err().unwrap().to_string();
        assert!(e.contains("does not boot 'efficientnet-lite0'"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_projects_manifest_verifies_and_its_networks_boot() {
        let m = Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights/manifest.toml");
        verify(&m).unwrap();
        let nets = boot_networks(&m).unwrap();
        assert!(nets.detector.is_some() && nets.grounding.is_some());
        let names: Vec<&str> = nets.ready.iter().map(|n| n.name.as_str()).collect();
        // R-Net is verified but not booted (`boot = false`: it loses to the stacking rule in whole
        // episodes on the photos, BENCHMARKS.md).
        assert_eq!(
            names,
            [
                "nanodet-coco",
                "glove-6b-50d",
                "gnet",
                "rnet-depth",
                "efficientnet-lite0"
            ]
        );
        assert!(nets.ready[0].warmup_ms > 0.0);
        // G-Net reads what the lexical stand-in refused: an unknown word is listed, not an error.
        let g = nets.grounding.unwrap();
        // Its category head reads the crop encoder's appearance, and the encoder boots beside it.
        assert_eq!(g.crops().map(|c| c.margins.clone()), Some(vec![0.0, 0.3]));
        assert!(g.encoder.is_some() && nets.encoder.is_some());
        assert!(g.rnet.is_none());
        // R-Net's depth half boots beside G-Net, and not without it.
        assert!(g.depth.is_some());
        let e = g.parse("pass me the zxqv apple").unwrap();
        assert_eq!(
            (e.subject.noun.as_str(), e.unknown.clone()),
            ("apple", vec!["zxqv".to_string()])
        );
    }
}
