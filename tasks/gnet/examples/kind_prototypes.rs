//! How well the kind of a labelled box is told from its visual vector by the nearest class prototype
//! (the mean standardised vector of the class's boxes in the other photos), leave-one-photo-out, for
//! comparison with G-Net's subject module (the kind figure of `ground eval`'s development split).
//! `cargo run --release -p invigorate-gnet --example kind_prototypes [DATA]`; with `DUMP=FILE` it
//! also writes the vectors for `tools/kind_classifiers.py` (other classifiers on the same vectors).
//! `CROPS=M[,M...][@SIDE]` also encodes every box with the ImageNet crop encoder (EfficientNet-Lite0
//! on a square crop around the box, widened by each margin M, resized to SIDE: `CropSettings`): its
//! vector follows the visual one (`PART=appearance`: it alone), and the category head reads it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use invigorate_gnet::category::Category;
use invigorate_gnet::data;
use invigorate_gnet::features::Standardise;
use invigorate_vision::efficientnet::{CropSettings, EfficientNetLite0};
use invigorate_vision::nanodet::Detector;

/// The appearance vectors of a scene's labelled boxes, then its proposals'.
fn each(s: &mut data::Scene) -> Vec<&mut Vec<f32>> {
    let objects = s.objects.iter_mut().map(|o| &mut o.feat.appearance);
    objects
        .chain(s.proposals.iter_mut().map(|p| &mut p.feat.appearance))
        .collect()
}

/// Which part of the visual vector is compared: all, or the region features, the COCO scores or the
/// colour shares alone (`PART=region|coco|colour|appearance`).
fn part(f: &invigorate_gnet::features::BoxFeatures) -> Vec<f32> {
    match std::env::var("PART").as_deref() {
        Ok("region") => f.region.clone(),
        Ok("coco") => f.coco.clone(),
        Ok("colour") => f.colour.to_vec(),
        Ok("appearance") => f.appearance.clone(),
        _ => [f.visual(), f.appearance.clone()].concat(),
    }
}

fn unit(v: Vec<f32>) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-6);
    v.into_iter().map(|x| x / n).collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| "../shared/data/real-scenes".into());
    let detector = Detector::load(std::path::Path::new("weights/nanodet-coco.safetensors"))?;
    // Other poolings of the region features, per labelled box of each scene in load order
    // (`POOL=levels1|levels2`: every level's map, 1x1 or 2x2 bins, concatenated).
    let pool = std::env::var("POOL").ok();
    let crops = match std::env::var("CROPS") {
        Ok(c) => Some(CropSettings::parse(&c)?),
        Err(_) => None,
    };
    let net = match &crops {
        Some(_) => Some(EfficientNetLite0::from_bytes(std::fs::read(
            "weights/efficientnet-lite0.safetensors",
        )?)?),
        None => None,
    };
    let mut pooled: Vec<Vec<Vec<f32>>> = vec![];
    // `CACHE=FILE`: the boxes' appearance vectors, written by the first run of these CROPS and read
    // by the next (the encoding is most of the run's time).
    let cache = std::env::var("CACHE").ok().map(PathBuf::from);
    let cached: Option<Vec<Vec<Vec<f32>>>> = match &cache {
        Some(c) if c.is_file() => Some(serde_json::from_slice(&std::fs::read(c)?)?),
        _ => None,
    };
    let encoder = net
        .as_ref()
        .zip(crops.as_ref())
        .filter(|_| cached.is_none());
    let mut scenes = data::load_encoded(&detector, encoder, &root, true, |frame, _, s| {
        if let (Some(p), Some(maps)) = (&pool, frame.features.as_ref()) {
            let bins = if p == "levels1" { 1 } else { 2 };
            pooled.push(
                s.objects
                    .iter()
                    .map(|o| {
                        let ib = maps.letterbox.to_input(o.feat.bbox);
                        maps.levels
                            .iter()
                            .flat_map(|l| l.roi_align(ib, bins, 2))
                            .collect()
                    })
                    .collect(),
            );
        }
        Ok(())
    })?;
    match (&cache, cached) {
        (Some(_), Some(c)) => {
            for (s, c) in scenes.iter_mut().zip(c) {
                for (a, v) in each(s).into_iter().zip(c) {
                    *a = v;
                }
            }
        }
        (Some(path), None) if crops.is_some() => {
            let all: Vec<Vec<Vec<f32>>> = scenes
                .iter_mut()
                .map(|s| each(s).into_iter().map(|a| a.clone()).collect())
                .collect();
            std::fs::write(path, serde_json::to_vec(&all)?)?;
        }
        _ => {}
    }
    // `COMPOSED=N[@SEED]`: N composed scenes (`compose`) join the category head's training photos
    // in every fold that holds none of their photos (`train compose-sheet` draws them).
    let composed = match std::env::var("COMPOSED") {
        Ok(c) => {
            let (n, seed) = c.split_once('@').unwrap_or((c.as_str(), "1"));
            let (n, seed): (usize, u64) = (n.parse()?, seed.parse()?);
            let photos: Vec<_> = scenes
                .iter()
                .filter(|s| s.is_photo())
                .map(data::photo_of)
                .collect::<Result<_, _>>()?;
            let t0 = std::time::Instant::now();
            data::composed_scenes(
                &detector,
                net.as_ref().zip(crops.as_ref()),
                &photos,
                n,
                seed,
                |i| {
                    if (i + 1) % 50 == 0 {
                        eprintln!(
                            "  composed {} of {n} ({:.0} s)",
                            i + 1,
                            t0.elapsed().as_secs_f64()
                        );
                    }
                },
            )?
        }
        Err(_) => vec![],
    };
    if pool.is_some() {
        for (s, p) in scenes.iter_mut().zip(pooled) {
            for (o, v) in s.objects.iter_mut().zip(p) {
                o.feat.region = v;
            }
        }
    }
    // DUMP=FILE: every photo's labelled boxes (name, class, the chosen part of the vector) as JSON
    // lines, for trying other classifiers on the same vectors.
    if let Ok(path) = std::env::var("DUMP") {
        let mut out = String::new();
        for s in &scenes {
            for o in &s.objects {
                out += &format!(
                    "{{\"photo\":{:?},\"copy\":{},\"class\":{:?},\"v\":{:?}}}\n",
                    s.name,
                    s.mirrored,
                    o.class,
                    part(&o.feat)
                );
            }
            // The detector's proposals too, each with the classes of the labelled boxes it covers
            // (IoU >= 0.5; none for a part, a loose duplicate or the background).
            for p in &s.proposals {
                let covers: Vec<&str> = s
                    .objects
                    .iter()
                    .filter(|o| invigorate_vision::pool::iou(&o.feat.bbox, &p.feat.bbox) >= 0.5)
                    .map(|o| o.class.as_str())
                    .collect();
                out += &format!(
                    "{{\"photo\":{:?},\"copy\":{},\"proposal\":true,\"covers\":{:?},\"v\":{:?}}}\n",
                    s.name,
                    s.mirrored,
                    covers,
                    part(&p.feat)
                );
            }
        }
        std::fs::write(&path, out)?;
    }
    let (mut right, mut total) = (0usize, 0usize);
    let mut picked = (0usize, 0usize);
    let mut per_class: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for test in scenes.iter().filter(|s| !s.mirrored) {
        let train: Vec<&data::Scene> = scenes.iter().filter(|s| s.name != test.name).collect();
        let rows: Vec<Vec<f32>> = train
            .iter()
            .flat_map(|s| s.objects.iter().map(|o| part(&o.feat)))
            .collect();
        let std = Standardise::fit(&rows);
        let mut sums: BTreeMap<&str, (Vec<f32>, usize)> = BTreeMap::new();
        for s in &train {
            for o in &s.objects {
                let v = unit(std.apply(&part(&o.feat)));
                let e = sums
                    .entry(o.class.as_str())
                    .or_insert_with(|| (vec![0.0; v.len()], 0));
                e.0.iter_mut().zip(&v).for_each(|(a, b)| *a += b);
                e.1 += 1;
            }
        }
        let protos: Vec<(&str, Vec<f32>)> =
            sums.into_iter().map(|(c, (s, _))| (c, unit(s))).collect();
        // As `ground eval`'s kind expressions: for each kind the photo holds one object of, whether
        // the photo's box nearest the kind's prototype is that object.
        let vs: Vec<Vec<f32>> = test
            .objects
            .iter()
            .map(|o| unit(std.apply(&part(&o.feat))))
            .collect();
        let mut kinds: Vec<&str> = test.objects.iter().map(|o| o.class.as_str()).collect();
        kinds.sort();
        kinds.dedup();
        for k in kinds {
            let Some((_, p)) = protos.iter().find(|(c, _)| *c == k) else {
                continue;
            };
            if test.objects.iter().filter(|o| o.class == k).count() != 1 {
                continue;
            }
            let best = (0..vs.len())
                .max_by(|&a, &b| {
                    let d = |i: usize| p.iter().zip(&vs[i]).map(|(x, y)| x * y).sum::<f32>();
                    d(a).total_cmp(&d(b))
                })
                .map(|i| test.objects[i].class.as_str());
            picked.0 += usize::from(best == Some(k));
            picked.1 += 1;
        }
        for o in &test.objects {
            let v = unit(std.apply(&part(&o.feat)));
            let best = protos
                .iter()
                .map(|(c, p)| (*c, p.iter().zip(&v).map(|(a, b)| a * b).sum::<f32>()))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|x| x.0);
            let ok = best == Some(o.class.as_str());
            right += usize::from(ok);
            total += 1;
            let e = per_class.entry(o.class.clone()).or_default();
            e.0 += usize::from(ok);
            e.1 += 1;
        }
    }
    // Q-Net's category head as `train gnet` fits it (over the labelled boxes, the proposals
    // covering them and the background), on the other photos and their mirror images; with the
    // crop encoder, its penalty chosen inside those photos, or fixed by `PENALTY=C` (that sweep
    // is the development figure: it chooses nothing).
    let fixed: Option<f64> = std::env::var("PENALTY")
        .ok()
        .map(|c| c.parse())
        .transpose()?;
    let region = std::env::var("HEAD").as_deref() != Ok("kind-cues");
    let mut head = 0usize;
    let mut chosen: BTreeMap<String, usize> = BTreeMap::new();
    for test in scenes.iter().filter(|s| !s.mirrored) {
        let train: Vec<&data::Scene> = scenes
            .iter()
            .chain(&composed)
            .filter(|s| !s.built_from().contains(&test.name.as_str()))
            .collect();
        let c = match fixed {
            Some(c) => Category::fit(&train, crops.as_ref(), region, c)?,
            None => Category::train_with(&train, crops.as_ref(), region)?,
        };
        *chosen.entry(c.c.to_string()).or_default() += 1;
        head += test
            .objects
            .iter()
            .filter(|o| c.ranked(&o.feat).first().map(|r| r.0) == Some(o.class.as_str()))
            .count();
    }
    println!(
        "category head ({}), leave-one-photo-out: {head} of {total} labelled boxes ({:.1}%)",
        if crops.is_some() {
            "softmax regression with the crop encoder"
        } else {
            "LDA"
        },
        100.0 * head as f64 / total.max(1) as f64
    );
    println!("  penalty C per held-out photo: {chosen:?}");
    println!(
        "nearest class prototype, leave-one-photo-out: {right} of {total} labelled boxes ({:.1}%)",
        100.0 * right as f64 / total.max(1) as f64
    );
    println!(
        "each kind a photo holds one object of, the photo's box nearest its prototype is it: {} of {}",
        picked.0, picked.1
    );
    for (c, (r, n)) in per_class {
        println!("  {c}: {r} of {n}");
    }
    Ok(())
}
