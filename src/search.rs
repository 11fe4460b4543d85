//! One-dimensional searches the fits share: the mask's mirror plane
//! (`revolution::silhouette`) and the map's pitch that matches the photo (`envmap::align`)
//! both bracket a smooth score and refine it by golden section.

/// The golden section of `[a, b]` for the maximum of `score`, in `steps` steps (each shrinks
/// the bracket by 0.618): the better of the two last inner points and its score.
pub(crate) fn golden_max(
    (mut a, mut b): (f32, f32),
    steps: usize,
    score: impl Fn(f32) -> f64,
) -> (f32, f64) {
    let g = 0.618_034f32;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (score(c), score(d));
    for _ in 0..steps {
        if fc > fd {
            (b, d, fd) = (d, c, fc);
            c = b - g * (b - a);
            fc = score(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + g * (b - a);
            fd = score(d);
        }
    }
    if fc > fd {
        (c, fc)
    } else {
        (d, fd)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn finds_the_peak_of_a_smooth_score_within_the_bracket() {
        let (x, s) = super::golden_max((-2.0, 3.0), 20, |x| -((x - 0.7) as f64).powi(2));
        assert!((x - 0.7).abs() < 1e-3 && s <= 0.0 && s > -1e-6, "{x} {s}");
    }
}
