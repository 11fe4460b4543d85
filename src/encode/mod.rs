//! Writing results: atomic file replacement ([`atomic`]) and single-frame writers
//! ([`still`]: linear EXR, tone-mapped 8-bit PNG).

pub mod atomic;
pub mod still;
