//! The networks compiled into the binary (DESIGN §4: models embedded, a flag can point to other
//! files). Empty until trained models are committed under `models/<variant>/`: the random-weight
//! fixtures (`export.py --random`) are test data, never embedded.
//!
//! To embed a variant, replace the body of [`models`] with
//!
//! ```text
//! Some([
//!     include_bytes!("../../models/f32/s1.onnx"),
//!     include_bytes!("../../models/f32/s2_encoder.onnx"),
//!     include_bytes!("../../models/f32/s2_decoder.onnx"),
//! ])
//! ```
//!
//! choosing the variant by the measured speed and error (`examples/infer_speed.rs`,
//! `tests/models.rs`).

/// S1, S2 encoder and S2 decoder ONNX bytes, or `None` when this build embeds no networks.
pub(crate) fn models() -> Option<[&'static [u8]; 3]> {
    None
}
