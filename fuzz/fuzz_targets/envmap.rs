//! Any bytes given to the environment-map loader as a file, read at a footprint that makes it
//! drop 0 to 7 mip levels (for OpenEXR, the streaming reader of `src/envmap/stream.rs`),
//! either load or fail with an error: never a panic, never unbounded memory.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&skip, bytes)) = data.split_first() else { return };
    let path = std::env::temp_dir().join(format!("tnvs-fuzz-envmap-{}.bin", std::process::id()));
    if std::fs::write(&path, bytes).is_err() {
        return;
    }
    // 2π / 2^k texels: a footprint that a map 2^(k+3) texels wide reads at level k.
    let footprint = std::f32::consts::TAU / (8u32 << (skip % 8)) as f32;
    let _ = tnvs::envmap::load_for_footprint(&path, footprint);
    let _ = std::fs::remove_file(&path);
});
