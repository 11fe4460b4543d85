//! Smoothings of the outline's binned radii: the profile's slope, and so its normals, come from
//! them. An outline quantised to a few coverage levels jitters by a tenth of a pixel from row
//! to row; a smoothing takes that out and keeps what the glass's wall does. Three are offered
//! and the photo picks ([`super::super::fit`]): a local line (walls and slopes kept, kinks
//! rounded), ℓ1 trend filtering (straight pieces between few kinks, each kink shrunk), and
//! the straight pieces of that filter fitted again without its penalty.

/// Half-width, in samples, of the local line fitted through each profile sample.
const SMOOTH: usize = 5;

/// How the binned radii are smoothed: a local line through each (walls and slopes kept, kinks
/// rounded), or ℓ1 trend filtering (straight pieces between few sharp kinks). The photo picks:
/// [`super::fit`] scores both profiles against it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Smoothing {
    Local,
    /// `lambda_px`: the kink penalty in pixels; `pixel`: world units per pixel at the axis.
    Kinks {
        lambda_px: f64,
        pixel: f64,
    },
    /// The kinks [`Smoothing::Kinks`] finds, with each straight piece between them fitted
    /// again by least squares: the filter's penalty shrinks every kink (and so bends the
    /// slopes beside it); a piece's own line does not.
    Pieces {
        lambda_px: f64,
        pixel: f64,
    },
}

/// The kink penalty of [`Smoothing::Kinks`], pixels (`docs/revolution.md`, "What limits it":
/// 0.5, 2 and 8 tried, 2 best on the glassware while the bins' means were taken as their
/// centres'; once they were read where their samples lie, 0.25, 0.5, 1 and 2 tried, 0.5 best).
pub(crate) const KINK_PENALTY_PX: f64 = 0.5;

/// The binned radii `r` smoothed `how`.
pub(super) fn smooth(r: &[f32], how: Smoothing) -> Vec<f32> {
    match how {
        Smoothing::Local => smooth_local(r),
        Smoothing::Kinks { lambda_px, pixel } => trend_filter(r, lambda_px, pixel),
        Smoothing::Pieces { lambda_px, pixel } => straight_pieces(r, lambda_px, pixel),
    }
}

/// ℓ1 trend filtering: the piecewise-linear profile nearest `r` with few kinks, minimising
/// `Σ (x − r)² + λ Σ |x[k−1] − 2x[k] + x[k+1]|` (in pixels), by iteratively reweighted least
/// squares on the pentadiagonal normal equations.
fn trend_filter(r: &[f32], lambda_px: f64, px: f64) -> Vec<f32> {
    let n = r.len();
    if n < 5 {
        return r.to_vec();
    }
    let y: Vec<f64> = r.iter().map(|&v| v as f64 / px).collect();
    let mut x = y.clone();
    for _ in 0..30 {
        // Weights 1/|D2 x| (floored), then (I + λ/2 · D2ᵀ W D2) x = y.
        let w: Vec<f64> = (0..n - 2)
            .map(|k| 0.5 * lambda_px / (x[k] - 2.0 * x[k + 1] + x[k + 2]).abs().max(1e-3))
            .collect();
        // Dense banded build (n is a few hundred at most).
        let mut a = vec![[0.0, 0.0, 1.0, 0.0, 0.0]; n]; // a[i][d]: entry (i, i + d − 2)
        for (k, &wk) in w.iter().enumerate() {
            let idx = [k, k + 1, k + 2];
            let coef = [1.0, -2.0, 1.0];
            for a_i in 0..3 {
                for b_i in 0..3 {
                    let (i, j) = (idx[a_i], idx[b_i]);
                    a[i][j + 2 - i] += wk * coef[a_i] * coef[b_i];
                }
            }
        }
        x = solve_banded(a, y.clone());
    }
    x.into_iter().map(|v| (v * px) as f32).collect()
}

/// Solves a symmetric pentadiagonal system (rows of 5 bands) by Gaussian elimination.
fn solve_banded(mut a: Vec<[f64; 5]>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for i in 0..n {
        let p = a[i][2];
        for r in 1..=2 {
            if i + r >= n {
                break;
            }
            let f = a[i + r][2 - r] / p;
            if f == 0.0 {
                continue;
            }
            for c in 0..=2 {
                // Row i's entry at column i + c becomes row (i + r)'s at offset c − r + 2.
                if i + c < n {
                    a[i + r][c + 2 - r] -= f * a[i][c + 2];
                }
            }
            b[i + r] -= f * b[i];
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut s = b[i];
        for c in 1..=2 {
            if i + c < n {
                s -= a[i][c + 2] * x[i + c];
            }
        }
        x[i] = s / a[i][2];
    }
    x
}

/// Each radius replaced by a weighted line fitted through it and its [`SMOOTH`] neighbours each
/// side (triangular weights): an outline quantised to a few coverage levels jitters by a tenth
/// of a pixel from row to row, and the normals — the profile's slope — would show it as bands.
/// A local line keeps straight walls straight and slopes sloped, where a mean would bend them.
/// (A local quadratic, and the best of a centred and two one-sided windows, were tried and
/// measured no better: `docs/revolution.md`, "What limits it".)
fn smooth_local(r: &[f32]) -> Vec<f32> {
    let n = r.len();
    (0..n)
        .map(|k| {
            let (lo, hi) = (k.saturating_sub(SMOOTH), (k + SMOOTH).min(n - 1));
            let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
            for (j, &rj) in r.iter().enumerate().take(hi + 1).skip(lo) {
                let x = j as f64 - k as f64;
                let w = (SMOOTH + 1) as f64 - x.abs();
                sw += w;
                sx += w * x;
                sy += w * rj as f64;
                sxx += w * x * x;
                sxy += w * x * rj as f64;
            }
            let det = sw * sxx - sx * sx;
            // The line's value at the sample itself (x = 0): its intercept.
            (if det.abs() > 1e-12 {
                (sxx * sy - sx * sxy) / det
            } else {
                sy / sw
            }) as f32
        })
        .collect()
}

/// A second difference of the trend filter's radii above this (pixels) is part of a kink.
const KINK_MIN_PX: f64 = 0.01;
/// Kinks closer than this (samples) are taken as one: a piece needs samples to fit a line.
const MIN_PIECE: f64 = 3.0;

/// The continuous piecewise-linear profile through `r` with its kinks where the trend filter
/// put them (each run of same-signed second differences above [`KINK_MIN_PX`] is one kink, at
/// its weighted centre), the values at the kinks fitted by least squares on every sample.
fn straight_pieces(r: &[f32], lambda_px: f64, px: f64) -> Vec<f32> {
    let n = r.len();
    if n < 5 {
        return r.to_vec();
    }
    let x = trend_filter(r, lambda_px, px);
    let d2 = |k: usize| (x[k - 1] as f64 - 2.0 * x[k] as f64 + x[k + 1] as f64) / px;
    let mut knots = vec![0.0f64];
    let mut k = 1;
    while k + 1 < n {
        let v = d2(k);
        if v.abs() <= KINK_MIN_PX {
            k += 1;
            continue;
        }
        let (mut w, mut wk) = (0.0, 0.0);
        while k + 1 < n && d2(k).abs() > KINK_MIN_PX && d2(k).signum() == v.signum() {
            w += d2(k).abs();
            wk += d2(k).abs() * k as f64;
            k += 1;
        }
        let at = wk / w;
        if at - knots[knots.len() - 1] >= MIN_PIECE && (n - 1) as f64 - at >= MIN_PIECE {
            knots.push(at);
        }
    }
    knots.push((n - 1) as f64);
    // Hat functions on the knots: the normal equations are tridiagonal.
    let m = knots.len();
    let (mut diag, mut off, mut rhs) = (vec![0.0f64; m], vec![0.0f64; m], vec![0.0f64; m]);
    let piece_of = |k: f64, j: &mut usize| {
        while *j + 2 < m && k > knots[*j + 1] {
            *j += 1;
        }
        let t = (k - knots[*j]) / (knots[*j + 1] - knots[*j]);
        (*j, t.clamp(0.0, 1.0))
    };
    let mut j = 0;
    for (k, &rk) in r.iter().enumerate() {
        let (i, t) = piece_of(k as f64, &mut j);
        let (a, b) = (1.0 - t, t);
        diag[i] += a * a;
        diag[i + 1] += b * b;
        off[i] += a * b;
        rhs[i] += a * rk as f64;
        rhs[i + 1] += b * rk as f64;
    }
    let c = solve_tridiagonal(&diag, &off, rhs);
    let mut j = 0;
    (0..n)
        .map(|k| {
            let (i, t) = piece_of(k as f64, &mut j);
            ((1.0 - t) * c[i] + t * c[i + 1]) as f32
        })
        .collect()
}

/// Solves the symmetric tridiagonal system with `diag` on the diagonal and `off[i]` at (i, i+1)
/// (Thomas's algorithm; the hat functions' normal equations are positive definite).
fn solve_tridiagonal(diag: &[f64], off: &[f64], mut b: Vec<f64>) -> Vec<f64> {
    let m = diag.len();
    let mut d = diag.to_vec();
    for i in 1..m {
        let f = off[i - 1] / d[i - 1];
        d[i] -= f * off[i - 1];
        b[i] -= f * b[i - 1];
    }
    let mut x = vec![0.0; m];
    for i in (0..m).rev() {
        let next = if i + 1 < m { off[i] * x[i + 1] } else { 0.0 };
        x[i] = (b[i] - next) / d[i];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A profile of two straight pieces with a kink, plus a tenth of a pixel of jitter: the
    /// pieces' slopes come back within 0.2°, nearer than the trend filter's.
    #[test]
    fn straight_pieces_keep_the_slopes_beside_a_kink() {
        let px = 0.01f64;
        let n = 120;
        let truth = |k: usize| {
            let y = k as f64;
            if y < 70.0 {
                50.0 + 0.05 * y
            } else {
                50.0 + 0.05 * 70.0 - 0.4 * (y - 70.0)
            }
        };
        let jitter = |k: usize| 0.1 * (((k * 7919) % 13) as f64 / 6.0 - 1.0);
        let r: Vec<f32> = (0..n)
            .map(|k| ((truth(k) + jitter(k)) * px) as f32)
            .collect();
        let slope_err = |x: &[f32], k: usize| {
            let fit = (x[k + 1] - x[k - 1]) as f64 / (2.0 * px);
            let t = (truth(k + 1) - truth(k - 1)) / 2.0;
            (fit.atan() - t.atan()).abs().to_degrees()
        };
        let pieces = straight_pieces(&r, KINK_PENALTY_PX, px);
        let filter = trend_filter(&r, KINK_PENALTY_PX, px);
        let worst = |x: &[f32]| {
            [60usize, 65, 75, 80]
                .iter()
                .map(|&k| slope_err(x, k))
                .fold(0.0f64, f64::max)
        };
        assert!(worst(&pieces) < 0.2, "pieces {:.3}°", worst(&pieces));
        assert!(
            worst(&pieces) < worst(&filter),
            "pieces {:.3}° filter {:.3}°",
            worst(&pieces),
            worst(&filter)
        );
    }
}
