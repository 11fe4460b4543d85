//! Renders one novel view with the library, and writes it as a PNG: either a normal-map EXR
//! (the project's `N1 N2 mask` file, e.g. from `tnvs normals`) through the paper's two-bounce
//! rendering layer, its normals read as the view at ANGLE's; or a mask alone, inflated into
//! the balloon prior's two layers (`tnvs::layers::prior`), meshed and path-traced from the view
//! ANGLE degrees round the orbit. Both light the object with the procedural test sky, or with
//! the environment map given third.
//!
//! ```text
//! cargo run --release --example render_view -- tests/golden/sphere_normals.exr 0 /tmp/sphere.png
//! cargo run --release --example render_view -- tests/fixtures/bottle_mask.png 20 /tmp/bottle.png
//! cargo run --release --example render_view -- IN ANGLE OUT.png [ENV.exr|.hdr|.png]
//! ```

use anyhow::{ensure, Context, Result};
use std::path::{Path, PathBuf};
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::encode::still::write_frame;
use tnvs::envmap::{self, EnvMap};
use tnvs::normals::NormalMaps;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{render, Frame, RenderInputs, ShadeParams};
use tnvs::trace::path::{Faint, TraceParams};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    ensure!(
        (3..=4).contains(&args.len()),
        "usage: render_view NORMALS.exr|MASK.png ANGLE OUT.png [ENV]"
    );
    let (input, out) = (Path::new(&args[0]), PathBuf::from(&args[2]));
    let angle: f32 = args[1].parse().context("ANGLE: expected degrees")?;
    // The map without the mip levels finer than the view can show (the CLI reads it so).
    let env = |camera: &Camera| -> Result<EnvMap> {
        Ok(match args.get(3) {
            Some(p) => envmap::load_for_footprint(Path::new(p), camera.pixel_footprint_rad())?.0,
            None => envmap::procedural::test_sky(512, 256),
        })
    };
    let params = ShadeParams::new(Ior::DEFAULT, Exposure::ONE);
    let frame = if tnvs::decode::is_exr(input)? {
        // The rendering layer: normals already in the view's camera space.
        let (normals, _) = NormalMaps::read_exr(input)?;
        let camera = Camera::orbit(angle, normals.width, normals.height, DEFAULT_FOV_DEG)?;
        let env = env(&camera)?;
        let mut frame = Frame::new(normals.width, normals.height);
        render(
            &RenderInputs::new(&normals, &camera, &env, params),
            &mut frame,
            0,
        )?;
        frame
    } else {
        // A mask: coverage from its first channel, the photo's view at 0° on the orbit.
        let img = tnvs::decode::decode_linear(input)?;
        let (w, h) = (img.width, img.height);
        let mask: Vec<f32> = img
            .rgba
            .chunks_exact(4)
            .map(|p| tnvs::colour::linear_to_srgb(p[0].clamp(0.0, 1.0)))
            .collect();
        let source = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG)?;
        let layers = tnvs::layers::prior::balloon(&mask, &source);
        let (shape, _) = tnvs::layers::mesh::mesh_layers(&layers, &source)?;
        let camera = Camera::orbit(angle, w, h, DEFAULT_FOV_DEG)?;
        let env = env(&camera)?;
        let trace = TraceParams {
            ior: params.ior(),
            max_depth: 8,
            min_weight: 1e-3,
            level: 0,
            faint: Faint::Drop,
        };
        let view = tnvs::trace::view::render_view(&shape, &camera, &env, &trace, 4, 0);
        let mut frame = Frame::new(w, h);
        frame.rgb = view.rgb.iter().map(|x| x * params.exposure()).collect();
        frame
    };
    write_frame(&out, &frame)?;
    println!(
        "{}: {}×{} at {angle}°",
        out.display(),
        frame.width,
        frame.height
    );
    Ok(())
}
