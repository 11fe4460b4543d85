//! The networks compiled into the binary (docs/design.md "Networks: the I/O contract": models embedded, `--models DIR` points to
//! other files): the trained models of `models/` (see `models/README.md`), never the
//! random-weight test fixtures (`export.py --random`). The variant is chosen by the measured
//! speed and error (`research/examples/infer_speed.rs`, `models/train/evaluate.py --onnx`): int8w,
//! embedded in its NNEF form (`models/nnef/`, converted from `models/int8w/` by
//! `cargo run --release -p xtask -- export-nnef`; `tests/nnef.rs` fails when it is out of date), so the binary
//! needs no ONNX front end and the graphs give the same bits as their ONNX files.

/// S1, S2 encoder and S2 decoder NNEF archives, or `None` when this build embeds no networks.
/// The int8-weight variant: as fast as f32 in tract, 4× smaller, and within 0.05° of f32's
/// angular errors on the test split (`models/README.md`, "Variants").
pub(crate) fn models() -> Option<[&'static [u8]; 3]> {
    Some([
        include_bytes!("../../models/nnef/s1.nnef.tar"),
        include_bytes!("../../models/nnef/s2_encoder.nnef.tar"),
        include_bytes!("../../models/nnef/s2_decoder.nnef.tar"),
    ])
}

/// The appearance network (`--bounces all`), same variant and form.
pub(crate) fn appearance() -> &'static [u8] {
    include_bytes!("../../models/nnef/appearance.nnef.tar")
}

/// The layered S1 (`--bounces layers`), same variant and form.
pub(crate) fn layers() -> &'static [u8] {
    include_bytes!("../../models/nnef/s1l.nnef.tar")
}
