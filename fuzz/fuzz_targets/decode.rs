//! Any bytes given to the photo decoder (the `-` standard-input path, every format) either
//! decode or fail with an error: never a panic, never unbounded memory.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = tnvs::decode::decode_linear_bytes(data, "fuzz");
});
