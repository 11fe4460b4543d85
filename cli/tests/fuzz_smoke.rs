//! The fuzz targets' properties (`fuzz/`, libFuzzer on nightly) on stable, in every test run:
//! seeded random mutations of real inputs — bit flips, truncations, spliced bytes, huge
//! declared sizes — must decode or fail with an error, never panic; the same for job files.

use tnvs::synth::rng::Rng;

fn mutate(rng: &mut Rng, base: &[u8]) -> Vec<u8> {
    let mut b = base.to_vec();
    match rng.below(4) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let k = rng.below(b.len());
                b[k] ^= 1 << rng.below(8);
            }
        }
        1 => b.truncate(rng.below(b.len())),
        2 => {
            let k = rng.below(b.len());
            let n = rng.below(64);
            b.splice(k..k, (0..n).map(|_| rng.below(256) as u8));
        }
        _ => {
            // Overwrite four bytes in the header with a large number (sizes live there).
            let k = rng.below(b.len().min(64).saturating_sub(4).max(1));
            b[k..k + 4].copy_from_slice(&0x7fff_fff0u32.to_be_bytes());
        }
    }
    b
}

#[test]
fn mutated_images_never_panic_the_decoder() {
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let seeds = [
        root.join("tests/fixtures/bottle.png"),
        root.join("tests/fixtures/bottle_mask.png"),
        root.join("tests/golden/env_sky.exr"),
    ];
    let mut rng = Rng::new(7);
    let mut errors = 0;
    for seed in &seeds {
        let base = std::fs::read(seed).unwrap();
        assert!(
            tnvs::decode::decode_linear_bytes(&base, "seed").is_ok(),
            "{} decodes",
            seed.display()
        );
        for _ in 0..150 {
            let b = mutate(&mut rng, &base);
            if tnvs::decode::decode_linear_bytes(&b, "mutant").is_err() {
                errors += 1;
            }
        }
    }
    // Most mutants of compressed files are refused; what matters is that none panicked.
    assert!(errors > 0);
}

#[test]
fn mutated_job_files_never_panic_the_parser() {
    let base = "# jobs\nin.png\tm.png\t-\tout.gif\t--angles -3:3:1 --fps 8\nb.png\t-\tenv.exr\tframes/%03d.png\n";
    let mut rng = Rng::new(11);
    for _ in 0..500 {
        let b = mutate(&mut rng, base.as_bytes());
        if let Ok(text) = std::str::from_utf8(&b) {
            let _ = tnvs_cli::batch::parse_jobs(text, "fuzz.tsv");
        }
    }
}

#[test]
fn mutated_environment_maps_never_panic_the_reduced_reader() {
    // The fuzz target `envmap`'s property: OpenEXR maps read reduced (src/envmap/stream.rs)
    // or whole, mutated, load or fail with an error.
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let base = std::fs::read(root.join("tests/golden/env_sky.exr")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.exr");
    let mut rng = Rng::new(13);
    for k in 0..200 {
        std::fs::write(&path, mutate(&mut rng, &base)).unwrap();
        let footprint = std::f32::consts::TAU / (8u32 << (k % 8)) as f32;
        let _ = tnvs::envmap::load_for_footprint(&path, footprint);
    }
}

/// A 64×32 Radiance HDR map: new-style run-length-encoded scanlines when `rle`, else flat
/// texels with old-style run markers.
fn hdr_seed(rle: bool) -> Vec<u8> {
    let (w, h) = (64usize, 32usize);
    let mut b = format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
    for y in 0..h {
        if rle {
            b.extend_from_slice(&[2, 2, 0, w as u8]);
            for c in 0..4u8 {
                b.extend_from_slice(&[128 + 40, 100 + c]);
                b.push(24);
                b.extend((0..24).map(|x| if c == 3 { 129 } else { (x * 9 + y) as u8 }));
            }
        } else {
            for x in 0..w {
                if x % 9 == 4 {
                    b.extend_from_slice(&[1, 1, 1, 1]);
                } else {
                    b.extend_from_slice(&[(x * 3) as u8, y as u8, 90, 128]);
                }
            }
        }
    }
    b
}

#[test]
fn mutated_hdr_and_png_maps_and_photos_never_panic_the_row_readers() {
    // The readers that take .hdr and PNG maps row by row (src/envmap/rows.rs) and photos row by
    // row (decode::decode_linear_rows), on mutants: they load or fail with an error.
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("seed.png");
    image::RgbImage::from_fn(64, 32, |x, y| {
        image::Rgb([(x * 4) as u8, (y * 8) as u8, 77])
    })
    .save(&png)
    .unwrap();
    let seeds = [
        ("hdr", hdr_seed(true)),
        ("hdr", hdr_seed(false)),
        ("png", std::fs::read(&png).unwrap()),
    ];
    let mut rng = Rng::new(17);
    for (ext, base) in &seeds {
        let path = dir.path().join(format!("m.{ext}"));
        std::fs::write(&path, base).unwrap();
        assert!(
            tnvs::envmap::load_for_footprint(&path, std::f32::consts::TAU / 16.0).is_ok(),
            "the {ext} seed loads"
        );
        for k in 0..150 {
            let b = mutate(&mut rng, base);
            std::fs::write(&path, &b).unwrap();
            let footprint = std::f32::consts::TAU / (8u32 << (k % 4)) as f32;
            let _ = tnvs::envmap::load_for_footprint(&path, footprint);
            let _ =
                tnvs::decode::decode_linear_rows(tnvs::decode::Input::File(&path), &mut |_, _| {});
            let _ = tnvs::decode::decode_linear_rows(
                tnvs::decode::Input::Bytes(&b, "mutant"),
                &mut |_, _| {},
            );
        }
    }
}

#[test]
fn a_map_declaring_a_huge_size_is_refused_before_any_block_is_decompressed() {
    // Found by the `envmap` fuzz target: the reduced reader sized a ZIP block's buffer from a
    // declared data window of billions of pixels (141 GB). Skip selector 2 in the fuzz input.
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let path = root.join("tests/fixtures/fuzz/envmap_oom.exr");
    for k in 0..8 {
        let footprint = std::f32::consts::TAU / (8u32 << k) as f32;
        let e = tnvs::envmap::load_for_footprint(&path, footprint)
            .err()
            .map(|e| format!("{e:#}"))
            .unwrap_or_default();
        assert!(e.contains("declared size"), "skip selector {k}: {e}");
    }
}
