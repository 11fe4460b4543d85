//! The frames' lookups of an exit table, `w · E(R·d)` for every exit. The per-exit geometry
//! (the view's turn, direction → (u, v), the bilinear taps) runs `LANES` exits at a time over
//! fixed-size arrays, which LLVM turns into SIMD code; the texel loads that follow are scalar
//! gathers. As the rendering layer's kernel (`src/render/lanes.rs`), it is compiled for the
//! baseline target and, on x86-64, with AVX2 enabled, and picked at run time: one exit at a
//! time through `EnvMap::lookup_fast` was two fifths of a revolution clip's frames.

use crate::envmap::{EnvLevel, Taps};
use crate::render::lanes::dir_uv;

const LANES: usize = 16;

/// Writes into `out[k]` exit k's weighted colour: `exits[k]`'s direction (source world) turned
/// by `turn` (column-major), looked up in `level` with the map's `yaw_u`, times its weight.
pub(super) fn exit_colours(
    level: &EnvLevel,
    yaw_u: f32,
    turn: &[f32; 9],
    exits: &[[f32; 4]],
    out: &mut [[f32; 3]],
) {
    debug_assert_eq!(exits.len(), out.len());
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected on this CPU just above.
        return unsafe { exit_colours_avx2(level, yaw_u, turn, exits, out) };
    }
    body(level, yaw_u, turn, exits, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn exit_colours_avx2(
    level: &EnvLevel,
    yaw_u: f32,
    turn: &[f32; 9],
    exits: &[[f32; 4]],
    out: &mut [[f32; 3]],
) {
    body(level, yaw_u, turn, exits, out)
}

#[inline(always)]
fn body(level: &EnvLevel, yaw_u: f32, m: &[f32; 9], exits: &[[f32; 4]], out: &mut [[f32; 3]]) {
    for (ex, o) in exits.chunks(LANES).zip(out.chunks_mut(LANES)) {
        // Structure of arrays, the lanes past the chunk's end zero (their results unused).
        let (mut x, mut y, mut z) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
        for (l, e) in ex.iter().enumerate() {
            (x[l], y[l], z[l]) = (e[0], e[1], e[2]);
        }
        let (mut u, mut v) = ([0.0f32; LANES], [0.0f32; LANES]);
        for l in 0..LANES {
            let (wx, wy, wz) = (
                m[0] * x[l] + m[3] * y[l] + m[6] * z[l],
                m[1] * x[l] + m[4] * y[l] + m[7] * z[l],
                m[2] * x[l] + m[5] * y[l] + m[8] * z[l],
            );
            (u[l], v[l]) = dir_uv::<true>(wx, wy, wz, yaw_u);
        }
        let mut taps = [Taps::default(); LANES];
        for l in 0..LANES {
            taps[l] = level.taps(u[l], v[l]);
        }
        for ((e, t), c) in ex.iter().zip(&taps).zip(o.iter_mut()) {
            let s = level.gather(t);
            *c = [e[3] * s[0], e[3] * s[1], e[3] * s[2]];
        }
    }
}
