//! Optics of a smooth dielectric interface (docs/design.md "Optics"), as small pure functions.
//!
//! Conventions: `d` is the unit direction the light travels along (camera → scene), `n` the
//! unit normal on the side `d` comes from (`d·n < 0`), `eta = n_i / n_t` the ratio of the
//! refractive indices on the incident and transmitted sides. Fresnel is the exact
//! unpolarised reflectance `F = ½(r_s² + r_p²)`; it is 1 under total internal reflection.

use glam::Vec3;

/// Mirror reflection of `d` about the plane with normal `n`: `d − 2(d·n)n`.
pub(crate) fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

/// `cos² θt = 1 − η²(1 − cos² θi)`, evaluated as `(1 − η²) + η²cos² θi`: the same number,
/// but without the cancellation of `1 − cos²` at grazing incidence, so that η = 1 gives
/// `cos θt = cos θi` to the last bit and the object is exactly invisible. Negative means
/// total internal reflection (`sin θt > 1`).
#[inline]
pub(crate) fn cos2_transmitted(cos_i: f32, eta: f32) -> f32 {
    let e2 = eta * eta;
    (1.0 - e2) + e2 * (cos_i * cos_i)
}

/// Snell refraction of `d` through the interface with normal `n` (facing `d`'s side), or
/// `None` on total internal reflection (`sin θt > 1`).
pub(crate) fn refract(d: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = -d.dot(n);
    let cos_t = cos_transmitted(cos_i, eta)?;
    Some(eta * d + (eta * cos_i - cos_t) * n)
}

/// `cos θt` for incidence cosine `cos_i ≥ 0` and ratio `eta`, or `None` on total internal
/// reflection.
pub(crate) fn cos_transmitted(cos_i: f32, eta: f32) -> Option<f32> {
    let k = cos2_transmitted(cos_i, eta);
    (k >= 0.0).then(|| k.sqrt())
}

/// Fresnel reflectance from both cosines (the form the renderer's lanes evaluate).
#[inline]
pub(crate) fn fresnel_from_cosines(cos_i: f32, cos_t: f32, eta: f32) -> f32 {
    // Each denominator is ≥ 0 and is 0 only when both cosines are 0 (grazing at the critical
    // angle), where both ratios tend to −1: use that limit rather than divide 0 by 0.
    let ds = eta * cos_i + cos_t;
    let dp = cos_i + eta * cos_t;
    // Divide unconditionally by a safe denominator and select after: a division under a
    // condition keeps the render kernel's loop at 4-wide vectors.
    let rs = (eta * cos_i - cos_t) / if ds > 0.0 { ds } else { 1.0 };
    let rp = (cos_i - eta * cos_t) / if dp > 0.0 { dp } else { 1.0 };
    let rs = if ds > 0.0 { rs } else { -1.0 };
    let rp = if dp > 0.0 { rp } else { -1.0 };
    let f = 0.5 * (rs * rs + rp * rp);
    if f < 1.0 {
        f
    } else {
        1.0
    }
}

/// Exact unpolarised Fresnel reflectance for incidence cosine `cos_i ∈ [0, 1]` and ratio
/// `eta = n_i / n_t`; 1 under total internal reflection.
pub(crate) fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    match cos_transmitted(cos_i, eta) {
        None => 1.0,
        Some(cos_t) => fresnel_from_cosines(cos_i, cos_t, eta),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(x: f32, y: f32, z: f32) -> Vec3 {
        Vec3::new(x, y, z).normalize()
    }

    #[test]
    fn fresnel_at_normal_incidence_is_the_closed_form() {
        for n in [1.0001_f32, 1.2, 1.4723, 1.8, 3.0] {
            let want = ((n - 1.0) / (n + 1.0)).powi(2);
            assert!(
                (fresnel_dielectric(1.0, 1.0 / n) - want).abs() < 1e-6,
                "entering, n={n}"
            );
            assert!(
                (fresnel_dielectric(1.0, n) - want).abs() < 1e-6,
                "leaving, n={n}"
            );
        }
    }

    #[test]
    fn fresnel_is_a_reflectance_and_tends_to_one_at_grazing() {
        for eta in [1.0 / 3.0, 1.0 / 1.4723, 1.0, 1.4723, 3.0] {
            for k in 0..=1000 {
                let f = fresnel_dielectric(k as f32 / 1000.0, eta);
                assert!((0.0..=1.0).contains(&f), "eta={eta} k={k} F={f}");
            }
            if eta != 1.0 {
                assert!(fresnel_dielectric(0.0, eta) > 0.999_999, "eta={eta}");
                assert!(fresnel_dielectric(1e-4, eta) > 0.99, "eta={eta}");
            }
        }
        // Matched media reflect nothing at any angle but the exact grazing limit.
        assert!(fresnel_dielectric(0.3, 1.0) < 1e-12);
    }

    #[test]
    fn reflect_is_an_involution() {
        let n = dir(0.2, 0.3, 0.9);
        for d in [
            dir(0.1, -0.4, -1.0),
            dir(1.0, 0.0, -0.01),
            dir(-0.3, 0.2, -0.7),
        ] {
            let back = reflect(reflect(d, n), n);
            assert!((back - d).length() < 1e-6);
            // And it preserves the angle to the normal.
            assert!((reflect(d, n).dot(n) + d.dot(n)).abs() < 1e-6);
        }
    }

    #[test]
    fn refract_then_refract_back_returns_the_input() {
        let n = dir(-0.1, 0.25, 1.0);
        for ior in [1.0001_f32, 1.4723, 3.0] {
            for d in [
                dir(0.1, -0.4, -1.0),
                dir(0.6, 0.1, -0.5),
                dir(0.0, 0.0, -1.0),
            ] {
                let t = refract(d, n, 1.0 / ior).unwrap();
                assert!((t.length() - 1.0).abs() < 1e-5);
                // Going back out of the denser medium through the same interface, reversed.
                let back = refract(-t, -n, ior).unwrap();
                assert!((back + d).length() < 1e-5, "ior={ior} d={d} back={back}");
            }
        }
    }

    #[test]
    fn total_internal_reflection_exactly_when_sin_theta_t_exceeds_one() {
        let ior = 1.4723_f32;
        let n = Vec3::Z;
        for k in 0..=2000 {
            let sin_i = k as f32 / 2000.0;
            let d = Vec3::new(sin_i, 0.0, -(1.0 - sin_i * sin_i).max(0.0).sqrt());
            let sin_t = ior * sin_i; // leaving glass: eta = ior
            let t = refract(d, n, ior);
            assert_eq!(t.is_none(), sin_t * sin_t > 1.0, "sin_i={sin_i}");
            if t.is_none() {
                assert_eq!(fresnel_dielectric(-d.dot(n), ior), 1.0);
            }
            if let Some(t) = t {
                // Snell's law: n_i sin θi = n_t sin θt.
                assert!((t.x - ior * sin_i).abs() < 1e-5);
            }
        }
    }
}
