//! Any text given to the batch-file parser is parsed or refused with an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = tnvs_cli::batch::parse_jobs(text, "fuzz.tsv");
    }
});
