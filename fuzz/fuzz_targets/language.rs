//! What the person says: the request as the appliance parses it (any word, unknown ones resolved
//! through the shipped word vectors or listed), the strict grammar of the simulated person, G-Net's
//! query over the word vectors, and the reply parser for answers. The first byte picks one. Any
//! text is an expression, an answer or an error naming why; never a panic.
#![no_main]

use std::sync::OnceLock;

use invigorate_gnet::words::WordVectors;
use invigorate_language::Expression;
use libfuzzer_sys::fuzz_target;

fn words() -> &'static WordVectors {
    static W: OnceLock<WordVectors> = OnceLock::new();
    W.get_or_init(|| {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../weights/glove-6b-50d-top.safetensors"
        );
        WordVectors::load(std::path::Path::new(path)).expect("the shipped word vectors")
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&which, b)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(b) else {
        return;
    };
    match which % 4 {
        0 => {
            let _ = Expression::parse_lenient(text, &|w| words().resolve(w));
        }
        1 => {
            let _ = Expression::parse(text);
        }
        2 => {
            let _ = invigorate_gnet::query::Query::parse(text, words());
        }
        _ => {
            let _ = invigorate::appliance::answer::parse_reply(text);
        }
    }
});
