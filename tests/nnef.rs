//! The networks' NNEF form (`src/infer/nnef.rs`, `src/infer/convert.rs`), the one the binary
//! embeds: `models/nnef/` must be exactly what the converter makes today from the committed
//! `models/int8w/` ONNX files (rerun `cargo run --release -p xtask -- export-nnef models/int8w
//! models/nnef` after every export), the two forms must give the same bits on the same inputs,
//! and damaged archives must be errors that name the graph.

use std::path::{Path, PathBuf};
use tnvs::infer::{fixed_inputs, onnx_to_nnef, Networks, GRAPH_FILES, SIZE};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

#[test]
fn embedded_archives_are_what_the_onnx_files_convert_to() {
    for (onnx, nnef) in GRAPH_FILES {
        let source = std::fs::read(models().join("int8w").join(onnx)).unwrap();
        let fresh = onnx_to_nnef(onnx, &source).unwrap_or_else(|e| panic!("{e:#}"));
        let committed = std::fs::read(models().join("nnef").join(nnef)).unwrap();
        assert!(
            fresh == committed,
            "models/nnef/{nnef} is not what models/int8w/{onnx} converts to: rerun `cargo run --release -p xtask -- export-nnef models/int8w models/nnef`"
        );
        // The int8 weights stay int8: in f32 the archive would be about 4× the ONNX file (the
        // graph's text and the tar headers add 10–35 %).
        assert!(
            committed.len() < 2 * source.len(),
            "{nnef}: {} bytes against {} for {onnx}",
            committed.len(),
            source.len()
        );
    }
}

#[test]
fn nnef_and_onnx_forms_give_the_same_bits() {
    let onnx = Networks::from_dir(&models().join("int8w")).unwrap_or_else(|e| panic!("{e:#}"));
    let nnef = Networks::from_dir(&models().join("nnef")).unwrap_or_else(|e| panic!("{e:#}"));
    let embedded = Networks::embedded().unwrap_or_else(|e| panic!("{e:#}"));
    let input = fixed_inputs();
    let n = SIZE * SIZE;
    let bg: Vec<f32> = input.image.iter().map(|v| 0.5 * v + 0.1).collect();
    let copy: Vec<f32> = (0..3 * n)
        .map(|k| input.mask[k % n] * input.image[k] + (1.0 - input.mask[k % n]) * bg[k])
        .collect();
    let run = |nets: &Networks| {
        let s1 = nets.s1(&input.image, &input.mask).unwrap();
        let features = nets.s2_encode(&input.normals, &input.mask).unwrap();
        let (dec, mask) = nets.s2_decode(&features, 4.5).unwrap();
        let app = nets.appearance(&copy, &bg, &input.mask, -3.0).unwrap();
        let layers = nets
            .s1_layers(&input.image, &input.mask, &input.rays)
            .unwrap();
        [
            s1,
            dec,
            mask,
            app,
            layers.exist,
            layers.depth,
            layers.normal,
        ]
    };
    let want = run(&onnx);
    for (name, nets) in [("models/nnef", &nnef), ("embedded", &embedded)] {
        for (k, (got, want)) in run(nets).iter().zip(&want).enumerate() {
            assert!(
                got.iter().all(|v| v.is_finite()),
                "{name}: output {k} not finite"
            );
            let same = got
                .iter()
                .zip(want)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{name}: output {k} (S1, S2 normals, S2 mask, appearance, layered S1 exist, depth, normal) differs from the ONNX graphs'");
        }
    }
}

/// The embedded archives with one graph's bytes replaced.
fn load_with_s1(s1: &[u8]) -> String {
    let read = |f: &str| std::fs::read(models().join("nnef").join(f)).unwrap();
    match Networks::from_bytes(
        s1,
        &read("s2_encoder.nnef.tar"),
        &read("s2_decoder.nnef.tar"),
    ) {
        Ok(_) => panic!("a damaged s1 archive was accepted"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn truncated_archive_is_an_error_naming_the_graph() {
    let s1 = std::fs::read(models().join("nnef/s1.nnef.tar")).unwrap();
    let err = load_with_s1(&s1[..s1.len() / 2]);
    assert!(err.contains("s1.nnef.tar"), "{err}");
}

#[test]
fn damaged_int8_tensor_is_an_error_naming_it() {
    let mut s1 = std::fs::read(models().join("nnef/s1.nnef.tar")).unwrap();
    let at = s1
        .windows(8)
        .position(|w| w == b"tnvs-q8\n")
        .expect("an int8 tensor in s1.nnef.tar");
    s1[at] = b'X';
    let err = load_with_s1(&s1);
    assert!(
        err.contains("s1.nnef.tar")
            && err.contains(".q8")
            && err.contains("not an int8 tensor file"),
        "{err}"
    );
}

#[test]
fn nnef_graph_with_other_interface_is_refused() {
    // The S2 encoder's archive offered as S1: another interface, refused at load by name.
    let enc = std::fs::read(models().join("nnef/s2_encoder.nnef.tar")).unwrap();
    let err = load_with_s1(&enc);
    assert!(
        err.contains("s1.onnx") && err.contains("image f32 [1, 3, 128, 128]"),
        "{err}"
    );
}

/// `Networks::release_layers` (a layered clip lets the plan go before it traces): the next
/// call parses the graph again and gives the same bits, and a graph that failed to load
/// still fails, with the same error, after a release.
#[test]
fn released_layered_s1_reloads_to_the_same_bits() {
    let input = fixed_inputs();
    let nets = Networks::embedded().unwrap_or_else(|e| panic!("{e:#}"));
    let before = nets
        .s1_layers(&input.image, &input.mask, &input.rays)
        .unwrap();
    nets.release_layers();
    let after = nets
        .s1_layers(&input.image, &input.mask, &input.rays)
        .unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert!(
        bits(&before.exist) == bits(&after.exist)
            && bits(&before.depth) == bits(&after.depth)
            && bits(&before.normal) == bits(&after.normal)
    );

    let s1l = std::fs::read(models().join("nnef/s1l.nnef.tar")).unwrap();
    let broken = nets.with_layers(s1l[..s1l.len() / 2].to_vec().into(), "a truncated archive");
    let first = format!(
        "{:#}",
        broken
            .s1_layers(&input.image, &input.mask, &input.rays)
            .unwrap_err()
    );
    broken.release_layers();
    let again = format!(
        "{:#}",
        broken
            .s1_layers(&input.image, &input.mask, &input.rays)
            .unwrap_err()
    );
    assert!(
        first.contains("s1l.nnef.tar") && first == again,
        "{first} / {again}"
    );
}
