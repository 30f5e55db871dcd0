//! The language side on the people's expressions of the label-only scenes (no photos): how often the
//! parser names the target's labelled class, reads a relation where one is said, and leaves words out.
//! `cargo run -p invigorate-gnet --example label_only_words [ROOT]`
use std::collections::BTreeMap;
use std::path::PathBuf;

use invigorate_gnet::WordVectors;
use invigorate_language::Expression;

#[derive(serde::Deserialize)]
struct G {
    file_name: String,
    bbox: [f64; 4],
    expr: String,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| "../shared/data/label-only-scenes".into());
    let words = WordVectors::load(std::path::Path::new("weights/glove-6b-50d-top.safetensors"))?;
    let (mut n, mut right, mut object) = (0, 0, 0);
    let mut wrong: BTreeMap<(String, String), usize> = BTreeMap::new();
    let mut unknown: BTreeMap<String, usize> = BTreeMap::new();
    let mut failed = vec![];
    for set in ["nus_single_2", "nus_single_3", "vmrd_like_single"] {
        let dir = root.join(set);
        let g: Vec<G> =
            serde_json::from_str(&std::fs::read_to_string(dir.join("grounding.json"))?)?;
        for e in g {
            let stem = e
                .file_name
                .rsplit_once('.')
                .map_or(e.file_name.as_str(), |s| s.0);
            let xml = dir.join("labels").join(format!("{stem}.xml"));
            let objs = invigorate_vision::eval::parse_voc(&std::fs::read_to_string(&xml)?, "x")?;
            let Some(t) = objs.iter().min_by(|a, b| {
                let d = |o: &invigorate_vision::eval::GtObject| {
                    (0..4)
                        .map(|k| (o.bbox[k] - e.bbox[k]).abs())
                        .fold(0.0, f64::max)
                };
                d(a).total_cmp(&d(b))
            }) else {
                continue;
            };
            n += 1;
            match Expression::parse_lenient(&e.expr, &|w| words.read(w)) {
                Ok(x) => {
                    for u in &x.unknown {
                        *unknown.entry(u.clone()).or_default() += 1;
                    }
                    if x.subject.noun == t.label {
                        right += 1;
                    } else if x.subject.noun == "object" {
                        object += 1;
                        *wrong.entry((t.label.clone(), "object".into())).or_default() += 1;
                    } else {
                        *wrong
                            .entry((t.label.clone(), x.subject.noun.clone()))
                            .or_default() += 1;
                        if std::env::var("SHOW").is_ok() {
                            println!(
                                "  {:?} -> {} (labelled {})",
                                e.expr, x.subject.noun, t.label
                            );
                        }
                    }
                }
                Err(err) => failed.push(format!("{}: {err}", e.expr)),
            }
        }
    }
    println!("{n} expressions: subject's noun is the labelled class in {right}; 'object' in {object}; refused {}", failed.len());
    let mut w: Vec<_> = wrong.into_iter().collect();
    w.sort_by(|a, b| b.1.cmp(&a.1));
    for ((l, r), c) in w.iter().take(25) {
        println!("  labelled {l}, read {r}: {c}");
    }
    let mut u: Vec<_> = unknown.into_iter().collect();
    u.sort_by(|a, b| b.1.cmp(&a.1));
    println!("unknown words: {:?}", &u[..u.len().min(40)]);
    Ok(())
}
