//! Tests of the map itself: the axes, the floors, exact and fast lookups, the seam, the poles,
//! yaw, sanitising and the mip levels. In their own file so that `mod.rs` holds only the map.

use super::*;

/// A map whose texel (x, y) holds (x, y, 1): a lookup reads back continuous coordinates.
fn coordinate_map(w: usize, h: usize) -> EnvMap {
    let rgb: Vec<f32> = (0..h)
        .flat_map(|y| (0..w).flat_map(move |x| [x as f32, y as f32, 1.0]))
        .collect();
    EnvMap::from_rgb(w, h, &rgb).unwrap().0
}

#[test]
fn axes_land_where_the_design_says() {
    let (u, v) = EnvMap::dir_to_uv(Vec3::Z);
    assert!(
        (u - 0.5).abs() < 1e-6 && (v - 0.5).abs() < 1e-6,
        "+Z → middle: {u} {v}"
    );
    let (u, _) = EnvMap::dir_to_uv(Vec3::X);
    assert!((u - 0.25).abs() < 1e-6, "+X → u=0.25: {u}");
    let (u, _) = EnvMap::dir_to_uv(Vec3::NEG_X);
    assert!((u - 0.75).abs() < 1e-6, "−X → u=0.75: {u}");
    let (_, v) = EnvMap::dir_to_uv(Vec3::Y);
    assert!(v.abs() < 1e-6, "+Y → top row: {v}");
    let (_, v) = EnvMap::dir_to_uv(Vec3::NEG_Y);
    assert!((v - 1.0).abs() < 1e-6);
    // Middle column of a 64×32 map is x = 31.5 at u = 0.5: halfway between texels 31, 32.
    let m = coordinate_map(64, 32);
    let s = m.lookup(0, Vec3::Z);
    assert!(
        (s[0] - 31.5).abs() < 1e-3 && (s[1] - 15.5).abs() < 1e-3,
        "{s:?}"
    );
    let s = m.lookup(0, Vec3::Y);
    assert_eq!(s[1], 0.0, "top row");
}

#[test]
fn the_integer_floor_is_floor() {
    let mut xs = vec![
        0.0f32,
        -0.0,
        1.0,
        -1.0,
        0.5,
        -0.5,
        1e-30,
        -1e-30,
        999_999.5,
        -999_999.5,
        8_388_607.5,
    ];
    xs.extend((0..20_000).map(|k| (k as f32 - 10_000.0) * 0.013_7));
    xs.extend(
        [1.0f32, -1.0, 2.0, 511.0]
            .iter()
            .flat_map(|&x| [x.next_up(), x.next_down()]),
    );
    for x in xs {
        assert_eq!(floor_small(x), x.floor(), "{x}");
    }
}

#[test]
fn the_fast_lookup_reads_where_the_exact_one_does() {
    // On the coordinate map a lookup returns its continuous texel position, so the two
    // agree to within the polynomials' angle error times texels per radian.
    let (w, h) = (512, 256);
    let m = coordinate_map(w, h);
    let mut worst = 0.0f32;
    for k in 0..20_000u32 {
        let a = k as f32 * 2.399_963; // golden angle: directions spread over the sphere
        let y = 1.0 - 2.0 * (k as f32 + 0.5) / 20_000.0;
        let r = (1.0 - y * y).sqrt();
        let d = Vec3::new(r * a.cos(), y, r * a.sin()) * (0.5 + (k % 7) as f32);
        let (e, f) = (m.lookup(0, d), m.lookup_fast(0, d));
        // Within two texels of the seam the bilinear value jumps across the whole row.
        let u = EnvMap::dir_to_uv(d).0 * w as f32;
        if u > 2.0 && u < w as f32 - 2.0 {
            worst = worst.max((e[0] - f[0]).abs()).max((e[1] - f[1]).abs());
        }
    }
    // 6e-7 rad is 5e-5 texels of a 512-wide map, and f32 rounding of a position near 500
    // is 3e-5 (measured worst: 6.1e-5).
    assert!(
        worst < 2e-4,
        "fast and exact lookups differ by {worst} texels"
    );
}

#[test]
fn the_seam_is_continuous() {
    // Either side of −Z (u = 0 ≡ 1) the bilinear value of a smooth map agrees.
    let w = 64;
    let rgb: Vec<f32> = (0..32)
        .flat_map(|_| (0..w).flat_map(move |x| [((x as f32 + 0.5) / w as f32 * TAU).cos(); 3]))
        .collect();
    let m = EnvMap::from_rgb(w, 32, &rgb).unwrap().0;
    let eps = 1e-4;
    let a = m.lookup(0, Vec3::new(eps, 0.1, -1.0));
    let b = m.lookup(0, Vec3::new(-eps, 0.1, -1.0));
    assert!((a[0] - b[0]).abs() < 1e-3, "{a:?} {b:?}");
    // Exactly at the seam the sample blends the last and first columns.
    let s = coordinate_map(w, 32).level(0).sample(0.0, 0.5);
    assert!(
        (s[0] - 31.5).abs() < 1e-4,
        "u=0 is half way between column 63 and column 0: {s:?}"
    );
}

#[test]
fn poles_and_odd_directions_are_finite() {
    let m = coordinate_map(16, 8);
    for d in [
        Vec3::Y,
        Vec3::NEG_Y,
        Vec3::new(0.0, 1.0, -0.0),
        Vec3::new(1e-30, 1.0, 0.0),
        Vec3::ZERO,
        Vec3::splat(f32::NAN),
    ] {
        let s = m.lookup(0, d);
        assert!(s.iter().all(|c| c.is_finite()), "{d} → {s:?}");
        let s = m.lookup_fast(0, d);
        assert!(s.iter().all(|c| c.is_finite()), "fast: {d} → {s:?}");
    }
    for (u, v) in [
        (f32::NAN, 0.5),
        (0.5, f32::INFINITY),
        (1e30, -1e30),
        (-3.7, 2.0),
    ] {
        assert!(m.level(0).sample(u, v).iter().all(|c| c.is_finite()));
    }
}

#[test]
fn yaw_rotates_the_map_about_up() {
    let m = coordinate_map(64, 32);
    let turned = m.clone().with_yaw(90.0).unwrap();
    // Rotating the map by +90° about +Y brings what was at −X to +Z: R_y(−90°)·(+Z) = −X.
    let a = turned.lookup(0, Vec3::Z);
    let b = m.lookup(0, Vec3::NEG_X);
    assert!(
        (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3,
        "{a:?} {b:?}"
    );
    let e = m.clone().with_yaw(f32::NAN).unwrap_err().to_string();
    assert!(e.starts_with("expected a finite yaw in degrees"), "{e}");
}

#[test]
fn bad_texels_are_sanitised_and_counted() {
    let rgb = [
        f32::NAN,
        1.0,
        2.0,
        f32::INFINITY,
        -5.0,
        f32::NEG_INFINITY,
        4.0,
        0.5,
        3.0,
        0.0,
        0.0,
        0.0,
    ];
    let (m, r) = EnvMap::from_rgb(4, 1, &rgb).unwrap();
    assert_eq!(
        r,
        Sanitized {
            nan: 1,
            pos_inf: 1,
            negative: 2,
            blue_sun: 0
        }
    );
    assert_eq!(m.level(0).texel(0, 0), [0.0, 1.0, 2.0]);
    assert_eq!(
        m.level(0).texel(1, 0),
        [4.0, 0.0, 0.0],
        "+Inf → channel max"
    );
    assert!(r.warning("x.exr").unwrap().contains("1 NaN"));
}

#[test]
fn pure_blue_sun_texels_are_made_grey() {
    let mut rgb = vec![0.5_f32; 64 * 3];
    rgb[30 * 3..30 * 3 + 3].copy_from_slice(&[0.0, 1e-6, 500.0]);
    // A merely blue sky texel stays as it is.
    rgb[5 * 3..5 * 3 + 3].copy_from_slice(&[0.1, 0.2, 0.9]);
    let (m, r) = EnvMap::from_rgb(8, 8, &rgb).unwrap();
    assert_eq!(r.blue_sun, 1);
    assert_eq!(m.level(0).texel(6, 3), [500.0, 500.0, 500.0]);
    assert_eq!(m.level(0).texel(5, 0), [0.1, 0.2, 0.9]);
}

#[test]
fn mip_levels_halve_and_preserve_the_mean() {
    let m = coordinate_map(64, 32);
    let widths: Vec<usize> = m.levels().iter().map(|l| l.width).collect();
    assert_eq!(widths, vec![64, 32, 16, 8]);
    let mean =
        |l: &EnvLevel| l.texels.iter().map(|t| t[0] as f64).sum::<f64>() / l.texels.len() as f64;
    assert!((mean(m.level(0)) - mean(m.level(3))).abs() < 1e-4);
    // A 480-wide 63° view has ~0.0026 rad pixels: finer than a 64-wide map → level 0.
    assert_eq!(m.level_for_footprint(0.0026), 0);
    // A 1-pixel-per-16-texels footprint reads level 2 (4 texels), not level 4.
    assert_eq!(m.level_for_footprint(TAU / 16.0), 2);
    assert_eq!(m.level_for_footprint(10.0), 3);
}

/// Catmull-Rom reads a texel's centre as the texel, and halfway along a ramp the ramp's value
/// (a rotation's resampling keeps what a bilinear one would blur).
#[test]
fn the_cubic_sample_keeps_texels_and_ramps() {
    let (w, h) = (16usize, 8usize);
    let rgb: Vec<f32> = (0..w * h)
        .flat_map(|k| {
            let (x, y) = ((k % w) as f32, (k / w) as f32);
            [x, 2.0 * y, 1.0 + ((k * 7) % 5) as f32]
        })
        .collect();
    let map = EnvMap::from_rgb(w, h, &rgb).unwrap().0;
    let l = &map.levels[0];
    for (i, j) in [(3usize, 2usize), (8, 5), (12, 0)] {
        let (u, v) = ((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
        let got = l.sample_cubic(u, v);
        let want = &rgb[3 * (j * w + i)..3 * (j * w + i) + 3];
        assert!(
            (0..3).all(|c| (got[c] - want[c]).abs() < 1e-4),
            "{got:?} against {want:?}"
        );
    }
    let mid = l.sample_cubic(6.0 / w as f32, 4.5 / h as f32);
    assert!(
        (mid[0] - 5.5).abs() < 1e-4 && (mid[1] - 8.0).abs() < 1e-4,
        "{mid:?}"
    );
}
