//! The layered tracer on hard cases (issue "Layered scene model"): every value finite for
//! grazing layers, total internal reflection loops, IoR 1.2 and 1.8, layers that end inside
//! the object, and a clear error for an object too small to mesh.

use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::envmap::procedural::test_sky;
use tnvs::layers::mesh::mesh_layers;
use tnvs::trace::path::TraceParams;
use tnvs::trace::shape::UnitSphere;
use tnvs::trace::view::render_view_sampled;

const W: usize = 48;
const H: usize = 36;

fn finite_views(layers: &tnvs::layers::Layers, what: &str) {
    let source = Camera::orbit(0.0, W, H, DEFAULT_FOV_DEG).unwrap();
    let (mesh, _) = mesh_layers(layers, &source).unwrap();
    let env = test_sky(256, 128);
    for ior in [1.2, 1.4723, 1.8] {
        for theta in [0.0, 9.0, -30.0] {
            let cam = Camera::orbit(theta, W, H, DEFAULT_FOV_DEG).unwrap();
            // A deep path limit and no pruning: TIR loops run until the depth cut.
            let p = TraceParams {
                ior,
                max_depth: 64,
                min_weight: 1e-6,
                level: 0,
                faint: tnvs::trace::path::Faint::Drop,
            };
            let v = render_view_sampled(&mesh, &cam, &env, &p, 2, 2, true);
            let bad = v.rgb.iter().filter(|x| !x.is_finite() || **x < 0.0).count();
            assert_eq!(
                bad, 0,
                "{what}, IoR {ior}, {theta}°: {bad} values not finite and non-negative"
            );
        }
    }
}

#[test]
fn traced_layers_are_finite_for_grazing_tir_and_extreme_iors() {
    let source = Camera::orbit(0.0, W, H, DEFAULT_FOV_DEG).unwrap();
    finite_views(
        &tnvs::layers::peel::peel(&UnitSphere, &source, &vec![1.0; W * H]),
        "sphere",
    );
    // A torus seen through its rims grazes at every silhouette; a box reflects totally.
    for spec in ["torus:5", "box:2", "li:7"] {
        let shape = tnvs::synth::spec::ShapeSpec::parse(spec)
            .unwrap()
            .build()
            .unwrap();
        finite_views(
            &tnvs::layers::peel::peel(shape.as_ref(), &source, &vec![1.0; W * H]),
            spec,
        );
    }
}

#[test]
fn layers_that_end_inside_the_object_still_trace_finite() {
    let source = Camera::orbit(0.0, W, H, DEFAULT_FOV_DEG).unwrap();
    let mut layers = tnvs::layers::peel::peel(&UnitSphere, &source, &vec![1.0; W * H]);
    // The leaving layer removed on the left half: the front surface ends inside the solid.
    for p in 0..W * H {
        if p % W < W / 2 {
            layers.depth[1][p] = 0.0;
            layers.normal[1][p] = glam::Vec3::ZERO;
        }
    }
    finite_views(&layers, "half-open sphere");
    // Validation repairs such a file (odd counts lose their last layer) rather than failing.
    let repairs = layers.validate("half-open sphere").unwrap();
    assert!(repairs.odd_pixels > 0);
}

#[test]
fn an_object_of_one_pixel_is_a_clear_error() {
    let source = Camera::orbit(0.0, W, H, DEFAULT_FOV_DEG).unwrap();
    let mut layers = tnvs::layers::Layers::empty(W, H, 2);
    let p = 18 * W + 24;
    layers.mask[p] = 1.0;
    layers.depth[0][p] = 2.5;
    layers.depth[1][p] = 3.5;
    layers.normal[0][p] = glam::Vec3::Z;
    layers.normal[1][p] = -glam::Vec3::Z;
    let Err(e) = mesh_layers(&layers, &source) else {
        panic!("a one-pixel object was meshed")
    };
    assert!(format!("{e:#}").contains("no surface"), "{e:#}");
}
