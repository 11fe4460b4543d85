//! Euclidean distance transforms of masks (Felzenszwalb and Huttenlocher 2012), exact and
//! separable: the balloon prior's distance to the silhouette (`src/layers/prior.rs`) and the
//! photo-as-environment's distance to the object (`src/envmap/photo.rs`).

/// Squared Euclidean distance transform of one line (Felzenszwalb and Huttenlocher 2012):
/// `f` holds 0 at sources and a large value elsewhere; returns the lower envelope.
fn edt_1d(f: &[f32]) -> Vec<f32> {
    let n = f.len();
    // v: the parabolas of the lower envelope; z: where each starts to be the lowest.
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f32; n + 1];
    let mut k = 0;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    let cross = |q: usize, p: usize| {
        ((f[q] + (q * q) as f32) - (f[p] + (p * p) as f32)) / (2.0 * (q as f32 - p as f32))
    };
    for q in 1..n {
        let mut s = cross(q, v[k]);
        // z[0] is −∞, so this stops at k = 0 at the latest.
        while s <= z[k] {
            k -= 1;
            s = cross(q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f32::INFINITY;
    }
    k = 0;
    (0..n)
        .map(|q| {
            while z[k + 1] < q as f32 {
                k += 1;
            }
            (q as f32 - v[k] as f32).powi(2) + f[v[k]]
        })
        .collect()
}

/// Each pixel's distance (in pixels) to the nearest pixel with `inside` false; pixels
/// outside the image count as outside (the balloon prior, `src/layers/prior.rs`).
pub(crate) fn distance_to_outside(inside: &[bool], w: usize, h: usize) -> Vec<f32> {
    distance_to(|k| !inside[k], w, h, true)
}

/// Each pixel's Euclidean distance (in pixels) to the nearest pixel `k` with `source(k)`
/// (row-major, `w × h`); with `edge_is_source`, the pixels just outside the image count as
/// sources too, so the image's edge is a boundary. With no source at all every distance is
/// about the padded image's diagonal squared, larger than any real one.
pub(crate) fn distance_to(
    source: impl Fn(usize) -> bool,
    w: usize,
    h: usize,
    edge_is_source: bool,
) -> Vec<f32> {
    // Padded by one pixel all round, so the edge can be a boundary.
    let (pw, ph) = (w + 2, h + 2);
    let big = ((pw * pw + ph * ph) as f32).max(1.0);
    let mut g = vec![big; pw * ph];
    for y in 0..ph {
        for x in 0..pw {
            let edge = x == 0 || y == 0 || x == pw - 1 || y == ph - 1;
            if if edge {
                edge_is_source
            } else {
                source((y - 1) * w + (x - 1))
            } {
                g[y * pw + x] = 0.0;
            }
        }
    }
    for x in 0..pw {
        let col: Vec<f32> = (0..ph).map(|y| g[y * pw + x]).collect();
        for (y, v) in edt_1d(&col).into_iter().enumerate() {
            g[y * pw + x] = v;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..ph {
        let row = edt_1d(&g[y * pw..(y + 1) * pw]);
        if y >= 1 && y <= h {
            for x in 1..=w {
                out[(y - 1) * w + (x - 1)] = row[x].sqrt();
            }
        }
    }
    out
}
