//! The parser on the label-only scenes' people's expressions (no photos): every expression whose
//! subject's noun is not the target's labelled class, and the misreadings counted by pair. What
//! `invigorate train words` learns from, shown one by one: with the built-in lexicon, or without
//! any (`LEXICON=none`).
//! `cargo run -p invigorate-gnet --example label_only_words [ROOT]`
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use invigorate_gnet::{data, WordVectors};
use invigorate_language::lexicon::Lexicon;
use invigorate_language::Expression;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| "../shared/data/label-only-scenes".into());
    let words = WordVectors::load(Path::new("weights/glove-6b-50d-top.safetensors"))?;
    let none = Lexicon::default();
    let lexicon = match std::env::var("LEXICON").as_deref() {
        Ok("none") => &none,
        _ => Lexicon::built_in(),
    };
    let examples = data::label_only_expressions(&root)?;
    let mut wrong: BTreeMap<(String, String), usize> = BTreeMap::new();
    let mut right = 0;
    for (scene, text, class) in &examples {
        let read = Expression::parse_lenient_with(text, &|w| words.read(w), lexicon)
            .map(|e| e.subject.noun)
            .unwrap_or_else(|e| format!("(refused: {e})"));
        if read == *class {
            right += 1;
        } else {
            println!("{scene}: {text:?} -> {read} (labelled {class})");
            *wrong.entry((class.clone(), read)).or_default() += 1;
        }
    }
    println!(
        "{} expressions: the subject's noun is the labelled class in {right}",
        examples.len()
    );
    let mut w: Vec<_> = wrong.into_iter().collect();
    w.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    for ((class, read), n) in w {
        println!("  labelled {class}, read {read}: {n}");
    }
    Ok(())
}
