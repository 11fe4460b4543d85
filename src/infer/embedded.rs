//! The networks compiled into the binary (DESIGN §4: models embedded, `--models DIR` points to
//! other files): the trained models of `models/` (see `models/README.md`), never the
//! random-weight test fixtures (`export.py --random`). The variant is chosen by the measured
//! speed and error (`examples/infer_speed.rs`, `models/train/evaluate.py --onnx`).

/// S1, S2 encoder and S2 decoder ONNX bytes, or `None` when this build embeds no networks.
/// The int8-weight variant: as fast as f32 in tract, 4× smaller, and within 0.05° of f32's
/// angular errors on the test split (`models/README.md`, "Variants").
pub(crate) fn models() -> Option<[&'static [u8]; 3]> {
    Some([
        include_bytes!("../../models/int8w/s1.onnx"),
        include_bytes!("../../models/int8w/s2_encoder.onnx"),
        include_bytes!("../../models/int8w/s2_decoder.onnx"),
    ])
}

/// The appearance network (`--bounces all`), same variant.
pub(crate) fn appearance() -> &'static [u8] {
    include_bytes!("../../models/int8w/appearance.onnx")
}
