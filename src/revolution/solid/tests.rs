//! Tests of `src/revolution/solid.rs`.

use super::*;
use crate::trace::bvh::MeshShape;

fn tumbler() -> Solid {
    let y: Vec<f32> = (0..=20).map(|k| -0.6 + 1.2 * k as f32 / 20.0).collect();
    let r = y.iter().map(|&v| 0.4 + 0.1 * (v + 0.6)).collect();
    Solid {
        profile: Profile {
            axis: Vec2::new(0.1, -0.05),
            y,
            r,
        },
        inside: Inside::Hollow {
            wall: 0.05,
            floor: 0.12,
        },
    }
}

/// The closed-form intersection and a fine mesh of the same section agree: distance and
/// normal, from outside and from inside, for every kind of inside.
#[test]
fn the_closed_form_solid_is_its_own_fine_mesh() {
    let mut solids = vec![tumbler()];
    solids.push(Solid {
        inside: Inside::Solid,
        ..tumbler()
    });
    let ty: Vec<f32> = (0..=40).map(|k| -0.3 + 0.6 * k as f32 / 40.0).collect();
    let tr = ty
        .iter()
        .map(|&v| 0.7 + (0.09 - v * v).max(0.0).sqrt())
        .collect();
    solids.push(Solid {
        profile: Profile {
            axis: Vec2::ZERO,
            y: ty,
            r: tr,
        },
        inside: Inside::Ring { centre: 0.7 },
    });
    for solid in solids {
        let exact = solid.shape();
        let mesh = solid.mesh(512);
        assert_eq!(
            mesh.open_edges(),
            0,
            "{:?}: the mesh is not watertight",
            solid.inside
        );
        let mesh = MeshShape::new(mesh);
        let (mut n, mut worst) = (0, 0.0f32);
        for k in 0..400 {
            let a = k as f32 * 0.37;
            let o = Vec3::new(3.0 * a.sin(), 0.9 * (a * 1.7).sin(), 3.0 * a.cos());
            let target = Vec3::new(
                0.3 * (a * 2.3).cos(),
                0.5 * (a * 0.9).sin(),
                0.2 * (a * 3.1).sin(),
            );
            let d = (target - o).normalize();
            match (exact.intersect(o, d, 1e-4), mesh.intersect(o, d, 1e-4)) {
                (Some(x), Some(m)) => {
                    n += 1;
                    worst = worst.max((x.t - m.t).abs());
                    assert!(
                        x.normal.dot(m.normal) > 0.98,
                        "{:?}: normals {} vs {}",
                        solid.inside,
                        x.normal,
                        m.normal
                    );
                    // On to the next interface, from inside the glass.
                    let p = o + (x.t + 2e-4) * d;
                    if let (Some(x2), Some(m2)) =
                        (exact.intersect(p, d, 1e-4), mesh.intersect(p, d, 1e-4))
                    {
                        worst = worst.max((x2.t - m2.t).abs());
                    }
                }
                (None, None) => {}
                (x, m) => assert!(
                    // Only a grazing ray may disagree, at the silhouette.
                    x.or(m).is_some_and(|h| h.normal.dot(d).abs() < 0.05),
                    "{:?}: one hit and one miss ({x:?}, {m:?})",
                    solid.inside
                ),
            }
        }
        assert!(n > 100, "{:?}: only {n} rays hit", solid.inside);
        assert!(
            worst < 2e-3,
            "{:?}: distances differ by {worst}",
            solid.inside
        );
    }
}

#[test]
fn a_vessel_has_a_cavity_open_at_the_rim_and_a_stem_stays_solid() {
    let s = tumbler().section();
    // From the base on the axis, around the outside, over the rim, down the inside.
    assert_eq!(s[0], Vec2::new(0.0, -0.6));
    assert!(
        s.iter()
            .any(|p| (p.x - 0.47).abs() < 1e-4 && (p.y - 0.6).abs() < 1e-4),
        "the inner rim"
    );
    assert!(
        (s.last().unwrap().y - (-0.48)).abs() < 1e-4,
        "the floor 0.12 above the base: {:?}",
        s.last()
    );
    // A wall thicker than the glass is wide leaves it solid.
    let thin = Solid {
        inside: Inside::Hollow {
            wall: 2.0,
            floor: 0.1,
        },
        ..tumbler()
    };
    assert_eq!(thin.section().len(), tumbler().profile.y.len() + 2);
}

/// The buckets are crossed in the ray's order and left once nothing nearer can follow: the
/// nearest crossing is the one every edge gives, for rays rising and falling through a tall
/// hollow glass from inside (after a reflection) as well as from outside.
#[test]
fn the_nearest_crossing_is_found_however_steep_the_ray() {
    let shape = tumbler().shape();
    let every_edge = |o: Vec3, d: Vec3| {
        let (ox, oy, oz) = (o.x - shape.axis.x, o.y, o.z - shape.axis.y);
        shape
            .edges
            .iter()
            .filter_map(|e| Revolved::edge_hit(e, ox, oy, oz, d, 1e-4, f32::INFINITY))
            .map(|(t, _)| t)
            .fold(f32::INFINITY, f32::min)
    };
    let (mut steep, mut hits) = (0, 0);
    for k in 0..4000 {
        let a = k as f32 * 0.618;
        let inside = k % 2 == 0;
        let o = if inside {
            // In the glass's wall or its cavity, below the rim.
            Vec3::new(0.1 + 0.38 * a.sin(), -0.4 + 0.9 * (a * 0.37).fract(), -0.05)
        } else {
            Vec3::new(2.5 * a.sin(), 1.5 * (a * 1.3).sin(), 2.5 * a.cos())
        };
        let d = if inside {
            Vec3::new((a * 2.1).sin(), 3.0 * (a * 0.7).cos(), (a * 1.9).cos()).normalize()
        } else {
            (Vec3::new(0.1 + 0.3 * (a * 2.3).cos(), 0.5 * (a * 0.9).sin(), -0.05) - o).normalize()
        };
        steep += usize::from(d.y.abs() > 0.7);
        let want = every_edge(o, d);
        let got = shape.intersect(o, d, 1e-4).map_or(f32::INFINITY, |h| h.t);
        assert!(
            got == want || (got - want).abs() <= 1e-5 * want.abs(),
            "ray {k}: the nearest crossing is at {want}, intersect says {got}"
        );
        hits += usize::from(got.is_finite());
    }
    assert!(
        steep > 500 && hits > 2000,
        "{steep} steep rays, {hits} hits"
    );
}
