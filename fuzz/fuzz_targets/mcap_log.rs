//! The episode log reader that `invigorate replay` and the tests use: any bytes are a log, or an
//! error naming the record or message that is wrong; never a panic.
#![no_main]

use invigorate::appliance::record;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if record::messages_from_bytes(data, "fuzz").is_ok() {
        let _ = record::read_log_bytes(data, "fuzz");
    }
});
