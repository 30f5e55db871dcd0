//! What boot reads before it trusts a weight file: the manifest (TOML) and a safetensors file's
//! header and tensors (candle's reader, as every network's loader calls it; the word vectors'
//! loader on top). The first byte picks which. Never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&which, b)) = data.split_first() else {
        return;
    };
    match which % 3 {
        0 => {
            if let Ok(text) = std::str::from_utf8(b) {
                let _ = invigorate::boot::parse_manifest(text);
            }
        }
        1 => {
            let _ = candle_core::safetensors::load_buffer(b, &candle_core::Device::Cpu);
        }
        _ => {
            let _ = invigorate_gnet::words::WordVectors::from_bytes(b);
        }
    }
});
