//! Filling an image's gaps: each row's gap first bridged between its two ends, then pull-push
//! (Gortler et al., "The Lumigraph", 1996) for what is left. An image known only where its
//! weight is 1 is made whole by averaging what is known into ever coarser levels (pull) and
//! filling each level's gaps from the coarser one, bilinearly (push). A gap takes the colours
//! around it, smoothly, over any width, in time linear in the pixels. The photo's environment
//! uses it for the directions the object hid ([`super::photo`]): where the given map does not
//! line up with the photo, the photo's own neighbouring background is the better guess.

/// `rgb` (interleaved, `w`×`h`) made whole: where `weight` is 1 the pixel is kept, where it is
/// 0 it is filled from the weighted pixels around it, in between the two are blended.
/// A `weight` of zero everywhere leaves black.
pub(crate) fn gaps(rgb: &[f32], weight: &[f32], w: usize, h: usize) -> Vec<f32> {
    let (rgb, weight) = bridge_rows(rgb, weight, w, h);
    let (rgb, weight) = (&rgb[..], &weight[..]);
    // Level 0: the known pixels premultiplied by their weight.
    let mut levels = vec![Level {
        w,
        h,
        sum: (0..w * h)
            .map(|p| {
                let k = weight[p].clamp(0.0, 1.0);
                [k * rgb[3 * p], k * rgb[3 * p + 1], k * rgb[3 * p + 2], k]
            })
            .collect(),
    }];
    while levels.last().is_some_and(|l| l.w > 1 || l.h > 1) {
        let next = levels.last().expect("a level").pulled();
        levels.push(next);
    }
    // Push: the coarsest level's colour, then each finer level's own share over what the
    // coarser level says, down to the photo's resolution.
    let mut below: Vec<[f32; 3]> = levels
        .last()
        .expect("a level")
        .sum
        .iter()
        .map(|s| colour(s).unwrap_or([0.0; 3]))
        .collect();
    for k in (0..levels.len() - 1).rev() {
        let (fine, coarse) = (&levels[k], &levels[k + 1]);
        let mut out = Vec::with_capacity(fine.w * fine.h);
        for j in 0..fine.h {
            for i in 0..fine.w {
                let s = fine.sum[j * fine.w + i];
                let up = bilinear(&below, coarse.w, coarse.h, i, j);
                let own = s[3].min(1.0);
                let c = colour(&s).unwrap_or(up);
                out.push([
                    own * c[0] + (1.0 - own) * up[0],
                    own * c[1] + (1.0 - own) * up[1],
                    own * c[2] + (1.0 - own) * up[2],
                ]);
            }
        }
        below = out;
    }
    below.into_iter().flatten().collect()
}

/// Pixels along the row, and rows each side, that the mean at each end of a bridged gap is
/// taken over: a photo's noise is not drawn across the gap as a streak.
const BRIDGE_ENDS: usize = 3;
const BRIDGE_ROWS: usize = 1;

/// Each row's gaps with known pixels on both sides bridged by the line between the two ends'
/// means: a table's edge or a horizon behind the object continues across it, where pull-push
/// alone would blur it (`docs/photo_env.md`, "What the object hid"). The bridged pixels count
/// as known; gaps open at an end (the canvas's margin) are left to pull-push.
fn bridge_rows(rgb: &[f32], weight: &[f32], w: usize, h: usize) -> (Vec<f32>, Vec<f32>) {
    let (mut out, mut wt) = (rgb.to_vec(), weight.to_vec());
    for j in 0..h {
        let row = |i: usize| j * w + i;
        let known = |i: usize| weight[row(i)] >= 1.0;
        let mut i = 0;
        while i < w {
            if known(i) {
                i += 1;
                continue;
            }
            let a = i;
            while i < w && !known(i) {
                i += 1;
            }
            let b = i; // first known after the gap, or w
            if a == 0 || b == w {
                continue;
            }
            let mean = |lo: usize, hi: usize| {
                let mut c = [0.0f32; 3];
                let mut n = 0.0f32;
                for jj in j.saturating_sub(BRIDGE_ROWS)..(j + BRIDGE_ROWS + 1).min(h) {
                    for k in lo..hi {
                        let q = jj * w + k;
                        if weight[q] >= 1.0 {
                            for ch in 0..3 {
                                c[ch] += rgb[3 * q + ch];
                            }
                            n += 1.0;
                        }
                    }
                }
                c.map(|v| v / n.max(1.0))
            };
            let left = mean(a.saturating_sub(BRIDGE_ENDS), a);
            let right = mean(b, (b + BRIDGE_ENDS).min(w));
            for k in a..b {
                let t = (k + 1 - a) as f32 / (b + 1 - a) as f32;
                let own = weight[row(k)].clamp(0.0, 1.0);
                for ch in 0..3 {
                    let line = left[ch] + t * (right[ch] - left[ch]);
                    let q = 3 * row(k) + ch;
                    out[q] = own * rgb[q] + (1.0 - own) * line;
                }
                wt[row(k)] = 1.0;
            }
        }
    }
    (out, wt)
}

/// One level of the pyramid: per texel the weighted colour sum and the weight.
struct Level {
    w: usize,
    h: usize,
    sum: Vec<[f32; 4]>,
}

impl Level {
    /// The next coarser level: each texel the sum of its 2×2 children, the weight capped at 1
    /// and the colour scaled to it (a texel fully known from one child counts as known).
    fn pulled(&self) -> Level {
        let (w, h) = (self.w.div_ceil(2), self.h.div_ceil(2));
        let mut sum = vec![[0.0f32; 4]; w * h];
        for j in 0..self.h {
            for i in 0..self.w {
                let (s, t) = (self.sum[j * self.w + i], &mut sum[(j / 2) * w + i / 2]);
                for c in 0..4 {
                    t[c] += s[c];
                }
            }
        }
        for t in &mut sum {
            if t[3] > 1.0 {
                let k = 1.0 / t[3];
                *t = [t[0] * k, t[1] * k, t[2] * k, 1.0];
            }
        }
        Level { w, h, sum }
    }
}

/// The mean colour of a weighted sum, if any weight is in it.
fn colour(s: &[f32; 4]) -> Option<[f32; 3]> {
    (s[3] > 1e-6).then(|| [s[0] / s[3], s[1] / s[3], s[2] / s[3]])
}

/// The coarse image `c` (`w`×`h`) read bilinearly at the centre of fine pixel (`i`, `j`) of
/// the level twice as fine, clamped at the edges.
fn bilinear(c: &[[f32; 3]], w: usize, h: usize, i: usize, j: usize) -> [f32; 3] {
    let (x, y) = (
        ((i as f32 + 0.5) / 2.0 - 0.5).clamp(0.0, (w - 1) as f32),
        ((j as f32 + 0.5) / 2.0 - 0.5).clamp(0.0, (h - 1) as f32),
    );
    let (i0, j0) = (x as usize, y as usize);
    let (i1, j1) = ((i0 + 1).min(w - 1), (j0 + 1).min(h - 1));
    let (ax, ay) = (x - i0 as f32, y - j0 as f32);
    let mut out = [0.0f32; 3];
    for (p, k) in [
        (j0 * w + i0, (1.0 - ax) * (1.0 - ay)),
        (j0 * w + i1, ax * (1.0 - ay)),
        (j1 * w + i0, (1.0 - ax) * ay),
        (j1 * w + i1, ax * ay),
    ] {
        for (o, v) in out.iter_mut().zip(c[p]) {
            *o += k * v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::gaps;

    /// A hole in an image that is red on the left and blue on the right: the known pixels are
    /// kept exactly, and the hole goes from red to blue across it, never outside their range.
    #[test]
    fn a_hole_takes_the_colours_around_it() {
        let (w, h) = (40usize, 30usize);
        let rgb: Vec<f32> = (0..w * h)
            .flat_map(|p| {
                if p % w < 20 {
                    [1.0, 0.0, 0.0]
                } else {
                    [0.0, 0.0, 1.0]
                }
            })
            .collect();
        let hole = |p: usize| (p % w).abs_diff(20) < 8 && (p / w).abs_diff(15) < 8;
        let weight: Vec<f32> = (0..w * h)
            .map(|p| if hole(p) { 0.0 } else { 1.0 })
            .collect();
        let out = gaps(&rgb, &weight, w, h);
        for p in (0..w * h).filter(|&p| !hole(p)) {
            assert_eq!(
                &out[3 * p..3 * p + 3],
                &rgb[3 * p..3 * p + 3],
                "pixel {p} kept"
            );
        }
        let at = |i: usize| out[3 * (15 * w + i)..3 * (15 * w + i) + 3].to_vec();
        let (left, right) = (at(13), at(27));
        assert!(
            left[0] > left[2] && right[2] > right[0],
            "{left:?} .. {right:?}"
        );
        for p in (0..w * h).filter(|&p| hole(p)) {
            let c = &out[3 * p..3 * p + 3];
            assert!(c.iter().all(|v| (-1e-6..=1.0 + 1e-6).contains(v)), "{c:?}");
            assert!(
                (c[0] + c[2] - 1.0).abs() < 1e-4 && c[1].abs() < 1e-6,
                "{c:?}"
            );
        }
    }

    /// Nothing known: black, not NaN.
    #[test]
    fn nothing_known_is_black() {
        let out = gaps(&[0.5; 3 * 12], &[0.0; 12], 4, 3);
        assert!(out.iter().all(|&v| v == 0.0));
    }
}
