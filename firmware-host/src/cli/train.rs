//! `invigorate train gnet`: trains G-Net (with its objectness and pair model) on the labelled real
//! scenes and writes the weights with their provenance (`weights/manifest.toml` takes the printed
//! entry).

use std::collections::BTreeMap;
use std::path::PathBuf;

use invigorate_gnet::{data, GNet, TrainConfig, WordVectors};
use invigorate_vision::nanodet::Detector;

#[derive(clap::Subcommand)]
pub enum TrainCmd {
    /// G-Net, its objectness and the pair model, on every photo under --data.
    Gnet(GnetArgs),
    /// R-Net on every obr.json photo under --data (and its mirror image), its setting chosen by
    /// cross-validation over the photos.
    Rnet(RnetArgs),
    /// R-Net's depth half (what lies on what from the point cloud) on the simulator's rendered
    /// tables with their true graphs: the photos have no depth.
    RnetDepth(RnetDepthArgs),
    /// A contact sheet of composed training scenes (what `--composed N` adds to `train gnet`, `ground
    /// eval` and `bench --photos`): the pasted objects' boxes in yellow, the table photo's in blue.
    ComposeSheet(ComposeSheetArgs),
    /// People's words for kinds the vocabulary reads otherwise ("the brush", "the teddy bear"),
    /// learned from the label-only scenes' expressions (`config/lexicon.json`, built into the
    /// parser), with the subject-noun figure leave-one-scene-out.
    Words(WordsArgs),
}

#[derive(clap::Args)]
pub struct WordsArgs {
    #[arg(long, default_value = "../shared/data/label-only-scenes")]
    pub data: PathBuf,
    #[arg(long, default_value = "weights/glove-6b-50d-top.safetensors")]
    pub words: PathBuf,
    #[arg(long, default_value = "config/lexicon.json")]
    pub out: PathBuf,
}

fn train_words(a: WordsArgs) -> anyhow::Result<()> {
    use invigorate_language::lexicon::{nouns_right, Lexicon};
    let examples = data::label_only_expressions(&a.data)?;
    let words = WordVectors::load(&a.words)?;
    let resolve = |w: &str| words.read(w);
    let pairs = |keep: &dyn Fn(&str) -> bool| -> Vec<(String, String)> {
        examples
            .iter()
            .filter(|e| keep(&e.0))
            .map(|e| (e.1.clone(), e.2.clone()))
            .collect()
    };
    let all = pairs(&|_| true);
    let lex = Lexicon::learn(
        &all,
        &format!(
            "learned by `invigorate train words` from the {} people's expressions under {} (MIN_USES {}, MIN_SHARE {})",
            all.len(),
            a.data.display(),
            invigorate_language::lexicon::MIN_USES,
            invigorate_language::lexicon::MIN_SHARE
        ),
    );
    // Each scene's expressions read with a lexicon learned from the other scenes alone.
    let mut scenes: Vec<&str> = examples.iter().map(|e| e.0.as_str()).collect();
    scenes.sort();
    scenes.dedup();
    let (mut held_out, mut without) = (0, 0);
    for s in &scenes {
        let test = pairs(&|n| n == *s);
        let learned = Lexicon::learn(&pairs(&|n| n != *s), "fold");
        held_out += nouns_right(&test, &resolve, &learned);
        without += nouns_right(&test, &resolve, &Lexicon::default());
    }
    let in_sample = nouns_right(&all, &resolve, &lex);
    let n = all.len();
    let pc = |k: usize| 100.0 * k as f64 / n.max(1) as f64;
    println!(
        "{n} expressions on {} scenes; the subject's noun is the labelled class:",
        scenes.len()
    );
    println!("  without a lexicon: {without} ({:.1}%)", pc(without));
    println!(
        "  with a lexicon learned without the scene (leave-one-scene-out): {held_out} ({:.1}%)",
        pc(held_out)
    );
    println!(
        "  with the lexicon learned from all (IN-SAMPLE): {in_sample} ({:.1}%)",
        pc(in_sample)
    );
    for (w, c) in &lex.synonyms {
        let (k, t) = lex.evidence[w];
        println!("  synonym {w:?} -> {c} ({k} of its {t} uses)");
    }
    std::fs::write(&a.out, serde_json::to_string_pretty(&lex)? + "\n")?;
    println!("wrote {}", a.out.display());
    Ok(())
}

#[derive(clap::Args)]
pub struct ComposeSheetArgs {
    #[arg(long, default_value = "../shared/data/real-scenes")]
    pub data: PathBuf,
    #[arg(long, default_value_t = 12)]
    pub count: usize,
    #[arg(long, default_value_t = 1)]
    pub composed_seed: u64,
    #[arg(long, default_value = "out/composed-scenes.png")]
    pub out: PathBuf,
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    pub detector: PathBuf,
}

fn compose_sheet(a: ComposeSheetArgs) -> anyhow::Result<()> {
    use invigorate_gnet::compose;
    // The photos as training loads them (their relations decide what can be cut out whole).
    let detector = Detector::load(&a.detector)?;
    let photos: Vec<compose::Photo> = data::load(&detector, &a.data, false)?
        .iter()
        .map(data::photo_of)
        .collect::<Result<_, _>>()?;
    let scenes: Vec<compose::Composed> = (0..a.count as u64)
        .map(|i| compose::compose(&photos, a.composed_seed, i))
        .collect::<Result<_, _>>()?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    compose::contact_sheet(&scenes, 4, 360)
        .save(&a.out)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", a.out.display()))?;
    let pasted: usize = scenes.iter().map(|s| s.pasted).sum();
    let stacked: usize = scenes.iter().map(|s| s.stacked).sum();
    println!(
        "wrote {}: {} composed scenes of series {} from {} photos, {pasted} objects pasted, {stacked} of them stacked",
        a.out.display(),
        scenes.len(),
        a.composed_seed,
        photos.len()
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct RnetDepthArgs {
    /// Rendered tables to train on.
    #[arg(long, default_value_t = 300)]
    pub scenes: usize,
    /// The tables' seed: `invigorate relate sim` reports on seed 1, so not 1.
    #[arg(long, default_value_t = 2)]
    pub seed: u64,
    /// The network's initialisation.
    #[arg(long, default_value_t = 1)]
    pub fit_seed: u64,
    #[arg(long, default_value = "weights/rnet-depth.safetensors")]
    pub out: PathBuf,
}

fn train_rnet_depth(a: RnetDepthArgs) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let net = super::relate_sim::train(a.scenes, a.seed, a.fit_seed)?;
    net.to_safetensors(&a.out)?;
    let sha = invigorate_vision::nanodet::convert::sha256_hex(&std::fs::read(&a.out)?);
    eprintln!(
        "trained on {} ({}) in {:.1} s",
        net.meta.get("data").map_or("", |s| s),
        net.meta.get("counts").map_or("", |s| s),
        t0.elapsed().as_secs_f64()
    );
    println!("wrote {} sha256 {sha}", a.out.display());
    Ok(())
}

#[derive(clap::Args)]
pub struct RnetArgs {
    #[arg(long, default_value = "../shared/data/real-scenes")]
    pub data: PathBuf,
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    pub detector: PathBuf,
    #[arg(long, default_value = "weights/rnet.safetensors")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

fn train_rnet(a: RnetArgs) -> anyhow::Result<()> {
    use invigorate_gnet::relate;
    use invigorate_gnet::rnet::{RNet, RNetConfig};
    let t0 = std::time::Instant::now();
    let detector = Detector::load(&a.detector)?;
    let (_, photos) = relate::load(&detector, &a.data, true)?;
    let refs: Vec<&relate::RelPhoto> = photos.iter().collect();
    let base = RNetConfig {
        seed: a.seed,
        ..Default::default()
    };
    let (chosen, scored) = relate::select(&refs, &base)?;
    let sets: Vec<_> = refs.iter().map(|p| &p.labelled).collect();
    let net = RNet::train(&sets, &chosen)?;
    let pairs: usize = sets
        .iter()
        .map(|s| s.len() * s.len().saturating_sub(1))
        .sum();
    let related: usize = sets
        .iter()
        .flat_map(|s| s.truth.iter().flatten())
        .filter(|r| **r != data::Rel::None)
        .count();
    let mut meta = BTreeMap::new();
    meta.insert("data".into(), a.data.display().to_string());
    meta.insert(
        "detector_sha256".into(),
        invigorate_vision::nanodet::convert::sha256_hex(&std::fs::read(&a.detector)?),
    );
    meta.insert(
        "counts".into(),
        format!(
            "{} photos with their mirror images, {pairs} ordered pairs ({related} related)",
            photos.iter().filter(|p| !p.mirrored).count()
        ),
    );
    meta.insert(
        "selection".into(),
        serde_json::to_string(&scored.iter().map(|(c, s)| (c, s)).collect::<Vec<_>>())?,
    );
    net.to_safetensors(&a.out, meta)?;
    let sha = invigorate_vision::nanodet::convert::sha256_hex(&std::fs::read(&a.out)?);
    for (c, s) in &scored {
        eprintln!(
            "  project {} related weight {}: cross-validated score {s:.3}",
            c.project, c.related_weight
        );
    }
    eprintln!(
        "trained on {pairs} ordered pairs ({related} related) with project {} related weight {} in {:.1} s",
        chosen.project,
        chosen.related_weight,
        t0.elapsed().as_secs_f64()
    );
    println!("wrote {} sha256 {sha}", a.out.display());
    Ok(())
}

#[derive(clap::Args)]
pub struct GnetArgs {
    #[arg(long, default_value = "../shared/data/real-scenes")]
    pub data: PathBuf,
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    pub detector: PathBuf,
    #[arg(long, default_value = "weights/glove-6b-50d-top.safetensors")]
    pub words: PathBuf,
    #[arg(long, default_value = "weights/gnet.safetensors")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = TrainConfig::default().epochs)]
    pub epochs: usize,
    /// Members trained from seeds `seed`, `seed + 1`, ... and averaged.
    #[arg(long, default_value_t = TrainConfig::default().members)]
    pub members: usize,
    #[command(flatten)]
    pub crops: super::CropArgs,
}

pub fn run(cmd: TrainCmd) -> anyhow::Result<()> {
    match cmd {
        TrainCmd::Rnet(a) => train_rnet(a),
        TrainCmd::RnetDepth(a) => train_rnet_depth(a),
        TrainCmd::ComposeSheet(a) => compose_sheet(a),
        TrainCmd::Words(a) => train_words(a),
        TrainCmd::Gnet(a) => {
            let t0 = std::time::Instant::now();
            let detector = Detector::load(&a.detector)?;
            let words = WordVectors::load(&a.words)?;
            let scenes = a.crops.load(&detector, &a.data, true, None)?;
            let refs: Vec<&data::Scene> = scenes.iter().collect();
            let cfg = a.crops.config(TrainConfig {
                seed: a.seed,
                epochs: a.epochs,
                members: a.members,
                ..Default::default()
            });
            let net = GNet::train(&refs, &words, &cfg)?;
            let mut meta = BTreeMap::new();
            meta.insert("data".into(), a.data.display().to_string());
            net.to_safetensors(&a.out, meta)?;
            let sha = invigorate_vision::nanodet::convert::sha256_hex(&std::fs::read(&a.out)?);
            eprintln!(
                "trained on {} photos and {} composed scenes ({} human and {} generated expressions, {} examples, {} relation pairs) in {:.1} s",
                net.counts.photos,
                net.counts.composed_scenes,
                net.counts.human_expressions,
                net.counts.generated_expressions,
                net.counts.examples,
                net.counts.relation_pairs,
                t0.elapsed().as_secs_f64()
            );
            println!("wrote {} sha256 {sha}", a.out.display());
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    /// The lexicon the parser is built with is what `train words` learns from the label-only scenes.
    #[test]
    #[cfg_attr(
        not(real_scenes),
        ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
    )]
    fn the_built_in_lexicon_is_the_one_learned_from_the_label_only_scenes() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let scenes = invigorate_vision::real_scenes::required(&root.join("../shared"));
        let label_only = scenes.with_file_name("label-only-scenes");
        let examples = invigorate_gnet::data::label_only_expressions(&label_only).unwrap();
        assert_eq!(
            examples.len(),
            1016,
            "the README's count of people's expressions"
        );
        let pairs: Vec<(String, String)> = examples.into_iter().map(|e| (e.1, e.2)).collect();
        let learned = invigorate_language::lexicon::Lexicon::learn(&pairs, "");
        let built_in = invigorate_language::lexicon::Lexicon::built_in();
        assert_eq!(learned.synonyms, built_in.synonyms);
        assert_eq!(learned.evidence, built_in.evidence);
        assert_eq!(
            built_in.synonyms.get("brush").map(String::as_str),
            Some("toothbrush")
        );
    }

    #[test]
    fn a_label_only_folder_without_its_files_is_an_error_naming_it() {
        let dir = std::env::temp_dir().join(format!("invigorate-words-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("s/labels")).unwrap();
        let e = invigorate_gnet::data::label_only_expressions(&dir)
            .unwrap_err()
            .to_string();
        assert!(e.contains("grounding.json"), "{e}");
        std::fs::write(
            dir.join("s/grounding.json"),
            r#"[{"file_name": "1.jpg", "bbox": [0, 0, 10, 10], "expr": "the cup"}]"#,
        )
        .unwrap();
        let e = invigorate_gnet::data::label_only_expressions(&dir)
            .unwrap_err()
            .to_string();
        assert!(e.contains("1.xml"), "{e}");
        std::fs::write(
            dir.join("s/labels/1.xml"),
            "<annotation><object><name>cup</name><bndbox><xmin>100</xmin><ymin>100</ymin>\
             <xmax>150</xmax><ymax>150</ymax></bndbox></object></annotation>",
        )
        .unwrap();
        let e = invigorate_gnet::data::label_only_expressions(&dir)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("matches no labelled object") && e.contains("the cup"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
