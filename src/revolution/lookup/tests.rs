//! Tests of the exit table: no light lost, the breaks traced again, a looked-up view the view
//! traced there.

use super::*;
use crate::camera::{Elevation, DEFAULT_FOV_DEG};
use crate::quantity::{Exposure, Ior};
use crate::revolution::solid::{Inside, Profile, Revolved, Solid};
use glam::Vec2;

fn glass(inside: Inside) -> Solid {
    let y: Vec<f32> = (0..=40).map(|k| -0.7 + 1.4 * k as f32 / 40.0).collect();
    let r = y
        .iter()
        .map(|&v| 0.35 + 0.12 * (v + 0.7) + 0.05 * (3.0 * v).sin())
        .collect();
    Solid {
        profile: Profile {
            axis: Vec2::new(0.05, 0.1),
            y,
            r,
        },
        inside,
    }
}

/// A hollow glass (its inner wall and floor break its paths), the test sky, and the glass's
/// axis as the orbit's pivot.
fn hollow_in_sky() -> (Revolved, EnvMap, Vec3) {
    let solid = glass(Inside::Hollow {
        wall: 0.05,
        floor: 0.2,
    });
    (
        solid.shape(),
        crate::envmap::procedural::test_sky(256, 128),
        Vec3::new(0.05, 0.0, 0.1),
    )
}

/// With faint branches read from the map and none dropped, every pixel's exits carry its
/// whole weight: no light is lost, in any kind of glass, kept exits or not.
#[test]
fn every_pixel_keeps_all_its_light() {
    for inside in [
        Inside::Solid,
        Inside::Hollow {
            wall: 0.04,
            floor: 0.15,
        },
    ] {
        let solid = glass(inside);
        let pivot = Vec3::new(0.05, 0.0, 0.1);
        let cam =
            Camera::orbit_about(pivot, 0.0, Elevation::LEVEL, 64, 48, DEFAULT_FOV_DEG).unwrap();
        for keep in [1, 4, 64] {
            let t = ExitTable::trace(&solid.shape(), &cam, 1.5, Samples::everywhere(4), keep, 2);
            assert!(
                t.pixels.len() > 200,
                "{inside:?}: {} pixels",
                t.pixels.len()
            );
            for k in 0..t.pixels.len() {
                let ex = &t.exits[t.offsets[k] as usize..t.offsets[k + 1] as usize];
                assert!(!ex.is_empty() && ex.len() <= keep);
                let sum: f32 = ex.iter().map(|e| e[3]).sum();
                assert!(
                    (sum - 1.0).abs() < 1e-4,
                    "{inside:?}, keep {keep}: pixel {} carries {sum}",
                    t.pixels[k]
                );
                assert!(ex.iter().all(|e| e.iter().all(|v| v.is_finite())
                    && (Vec3::new(e[0], e[1], e[2]).length() - 1.0).abs() < 1e-3));
            }
        }
    }
}

/// Tracing the breaks in the paths again brings one ray per pixel inside the silhouette
/// closer to many: on a hollow glass, whose inner wall's edges and floor break its paths,
/// the source view's error against 16 rays in every pixel (tone-mapped) falls by at least
/// 15 % (22 % when written; 41 % on the test split's glassware at 256×192).
#[test]
fn the_breaks_inside_the_silhouette_are_traced_with_its_rays() {
    let (shape, env, pivot) = hollow_in_sky();
    let cam = Camera::orbit_about(pivot, 0.0, Elevation::LEVEL, 64, 48, DEFAULT_FOV_DEG).unwrap();
    let params = ShadeParams::new(Ior::DEFAULT, Exposure::ONE);
    let view = |t: &ExitTable| t.frame(None, &cam, &cam, &env, params, 2).unwrap().rgb;
    let truth = view(&ExitTable::trace(
        &shape,
        &cam,
        1.5,
        Samples::everywhere(16),
        64,
        2,
    ));
    let spp = Samples { edge: 4, inside: 1 };
    let once = ExitTable::trace_breaks(&shape, &cam, 1.5, spp, 8, 2, false);
    let again = ExitTable::trace(&shape, &cam, 1.5, spp, 8, 2);
    assert!(again.rays > once.rays, "no pixel was traced again");
    // Tone-mapped, as the reports compare: a sun's texel would otherwise weigh for all.
    let mse = |a: &[f32]| {
        let t = crate::metrics::tone_map;
        a.iter()
            .zip(&truth)
            .map(|(&x, &y)| ((t(x) - t(y)) * (t(x) - t(y))) as f64)
            .sum::<f64>()
    };
    let (e_once, e_again) = (mse(&view(&once)), mse(&view(&again)));
    assert!(
        e_again < 0.85 * e_once,
        "error {e_again:.4} with the breaks traced again, {e_once:.4} without"
    );
}

/// The frame at θ looked up from the source view's exits is the solid traced at θ about its
/// axis: a solid of revolution is the same from every orbit angle, level or looked down on.
#[test]
fn a_looked_up_view_is_the_view_traced_there() {
    for elevation in [0.0, 12.0] {
        looked_up_is_traced(Elevation::new(elevation).unwrap());
    }
}

fn looked_up_is_traced(elevation: Elevation) {
    let (shape, env, pivot) = hollow_in_sky();
    let src = Camera::orbit_about(pivot, 0.0, elevation, 64, 48, DEFAULT_FOV_DEG).unwrap();
    let table = ExitTable::trace(&shape, &src, 1.5, Samples::everywhere(1), 1000, 2);
    let params = ShadeParams::new(Ior::new(1.5).unwrap(), Exposure::ONE);
    for theta in [-9.0f32, 7.0, 120.0] {
        let cam = Camera::orbit_about(pivot, theta, elevation, 64, 48, DEFAULT_FOV_DEG).unwrap();
        let looked = table.frame(None, &cam, &src, &env, params, 2).unwrap();
        let p = TraceParams {
            level: env.level_for_footprint(cam.pixel_footprint_rad()),
            ..table_tracing(1.5)
        };
        let (mut worst, mut n) = (0.0f32, 0);
        for &px in &table.pixels {
            let px = px as usize;
            let (i, j) = (px % 64, px / 64);
            let d = cam.to_world(cam.ray_cam(i, j));
            if shape.intersect(cam.eye, d, 1e-4).is_none() {
                continue; // a silhouette pixel whose centre misses: sampled differently
            }
            let (rad, _) = crate::trace::path::radiance(&shape, &env, cam.eye, d, &p);
            for (c, r) in rad.iter().enumerate() {
                worst = worst.max((r - looked.rgb[3 * px + c]).abs() / r.max(0.05));
            }
            n += 1;
        }
        assert!(n > 200);
        assert!(
            worst < 0.02,
            "{elevation}, θ = {theta}: relative difference {worst}"
        );
    }
}

/// The frames' kernel looks up what `EnvMap::lookup_fast` does, exit by exit and whichever
/// code the CPU runs: at the poles, across the map's seam, for a turned view and for a
/// direction of zero length (an exit of no light), in a turned map, in runs that do not fill
/// a lane.
#[test]
fn the_frames_kernel_looks_up_what_one_lookup_does() {
    let env = crate::envmap::procedural::test_sky(256, 128)
        .with_yaw(37.0)
        .unwrap();
    let turn = Mat3::from_rotation_y(0.7) * Mat3::from_rotation_x(0.05);
    let mut exits: Vec<[f32; 4]> = (0..1000)
        .map(|k| {
            let a = k as f32 * 0.618;
            let d = Vec3::new(a.sin(), (a * 0.37).sin() * 2.0, a.cos());
            let d = if k % 7 == 0 { d.normalize() } else { d };
            [d.x, d.y, d.z, 0.1 + (k % 10) as f32 * 0.1]
        })
        .collect();
    exits.extend([
        [0.0, 1.0, 0.0, 1.0],
        [0.0, -1.0, 0.0, 0.5],
        [1e-4, 0.0, 1.0, 1.0],
        [-1e-4, 0.0, 1.0, 1.0],
        [0.0, 0.0, 0.0, 0.0],
    ]);
    for level in [0, 2] {
        for n in [exits.len(), 21, 3] {
            let mut got = vec![[f32::NAN; 3]; n];
            kernel::exit_colours(
                env.level(level),
                env.yaw_u(),
                &turn.to_cols_array(),
                &exits[exits.len() - n..],
                &mut got,
            );
            for (e, g) in exits[exits.len() - n..].iter().zip(&got) {
                let v = env.lookup_fast(level, turn * Vec3::new(e[0], e[1], e[2]));
                for c in 0..3 {
                    assert!(
                        (g[c] - e[3] * v[c]).abs() <= 1e-6 * (1.0 + v[c].abs()),
                        "exit {e:?} at level {level}: {g:?}, one lookup {v:?}"
                    );
                }
            }
        }
    }
}
