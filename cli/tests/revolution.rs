//! The revolution model from the outside (issue "Glassware exactly"): `--model revolution` and
//! `auto` on the fixture bottle (a glass the synthesizer rendered), the choice and its reasons
//! in `--json`, a whole turntable, masks it must refuse, and `tnvs mesh` read back by readers
//! other than the one that wrote it.

mod common;

use common::{run, s};
use std::path::{Path, PathBuf};

fn fixture() -> (PathBuf, PathBuf) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures");
    (root.join("bottle.png"), root.join("bottle_mask.png"))
}

#[test]
fn the_fixture_bottle_is_recognised_and_fitted_and_auto_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    let out = dir.path().join("rev.gif");
    let (ok, stdout, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&out),
        "--model",
        "auto",
        "--angles",
        "-4:4:2",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(v["model"]["name"], "revolution", "{v}");
    assert!(v["model"]["mirror_iou"].as_f64().unwrap() > 0.99, "{v}");
    assert!(
        v["model"]["outline_error_px"].as_f64().unwrap() < 0.5,
        "{v}"
    );
    assert_eq!(
        v["model"]["inside"]["kind"], "hollow",
        "no --env: the typical vessel"
    );
    assert!(
        err.contains("model revolution") && err.contains("mirror IoU"),
        "{err}"
    );
    assert!(std::fs::metadata(&out).unwrap().len() > 1000);
}

/// With the photo's map, auto takes the fitted glass where its fit comes within
/// `MIN_FIT_PSNR_DB` of the photo, and says how close; `--model copy` is the photo's pixels
/// over each view's background, so its source view is the photo itself.
#[test]
fn auto_takes_the_glass_its_fit_holds_for_and_copy_keeps_the_photo_at_the_source_view() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    let env = env_map();
    let out = dir.path().join("auto.gif");
    let (ok, stdout, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "--env",
        s(&env),
        "-o",
        s(&out),
        "--model",
        "auto",
        "--angles",
        "-6:6:3",
        "--size",
        "160x120",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    let fit = v["model"]["fit_psnr_db"].as_f64().unwrap();
    assert!(fit.is_finite(), "{v}");
    let name = v["model"]["name"].as_str().unwrap();
    assert_eq!(
        name,
        if fit >= tnvs::revolution::MIN_FIT_PSNR_DB {
            "revolution"
        } else {
            "copy"
        },
        "{v}"
    );
    assert!(
        err.contains(&format!("{fit:.1} dB from the photo")),
        "{err}"
    );

    let view = dir.path().join("view.png");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "--model",
        "copy",
        "--angles",
        "0",
        "--size",
        "160x120",
        "-o",
        s(&view),
        "-q",
    ]);
    assert!(ok, "{err}");
    let (a, b) = (
        image::open(&view).unwrap().to_rgb8(),
        image::open(&photo)
            .unwrap()
            .resize_exact(160, 120, image::imageops::FilterType::Triangle)
            .to_rgb8(),
    );
    let m = image::open(&mask)
        .unwrap()
        .resize_exact(160, 120, image::imageops::FilterType::Triangle)
        .to_luma8();
    // Resampled by another filter than the program's, so compared on the mean.
    let (mut sum, mut n) = (0i64, 0);
    for (p, q, c) in a
        .pixels()
        .zip(b.pixels())
        .zip(m.pixels())
        .map(|((p, q), c)| (p, q, c))
    {
        if c[0] == 255 {
            sum += (0..3)
                .map(|k| (p[k] as i64 - q[k] as i64).abs())
                .sum::<i64>();
            n += 3;
        }
    }
    let mean = sum as f64 / n.max(1) as f64;
    assert!(n > 300 && mean <= 4.0, "copy's source view differs from the photo on the object by {mean:.2}/255 on average over {n} values");
    // … and it is `--model photo`'s source view (the photo itself) to the byte.
    let photo_view = dir.path().join("photo_view.png");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "--model",
        "photo",
        "--angles",
        "0",
        "--size",
        "160x120",
        "-o",
        s(&photo_view),
        "-q",
    ]);
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read(&view).unwrap(),
        std::fs::read(&photo_view).unwrap(),
        "copy and photo differ at the source view"
    );
}

#[test]
fn a_turntable_goes_all_the_way_round_only_with_the_revolution_model() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    let out = dir.path().join("turn.gif");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&out),
        "--model",
        "revolution",
        "--angles",
        "-180:180:30",
        "--size",
        "80x60",
        "-q",
    ]);
    assert!(ok, "{err}");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&dir.path().join("no.gif")),
        "--bounces",
        "2",
        "--angles",
        "-180:180:30",
    ]);
    assert!(!ok && err.contains("beyond ±45°"), "{err}");
    assert!(!dir.path().join("no.gif").exists());
}

/// The fixture's mask with a blob on one side (no solid of revolution), and with a hole.
fn spoiled(dir: &Path) -> (PathBuf, PathBuf) {
    let (_, mask) = fixture();
    let m = image::open(&mask).unwrap().to_luma8();
    let mut lopsided = m.clone();
    for y in 120..170 {
        for x in 215..250 {
            lopsided.put_pixel(x, y, image::Luma([255]));
        }
    }
    let mut holed = m.clone();
    for y in 140..146 {
        for x in 150..156 {
            holed.put_pixel(x, y, image::Luma([0]));
        }
    }
    let (a, b) = (dir.join("lopsided.png"), dir.join("holed.png"));
    lopsided.save(&a).unwrap();
    holed.save(&b).unwrap();
    (a, b)
}

#[test]
fn a_mask_that_is_no_solid_of_revolution_falls_back_or_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, _) = fixture();
    let (lopsided, holed) = spoiled(dir.path());
    // auto: another model, and the reason on stderr and in --json.
    let out = dir.path().join("auto.gif");
    let (ok, stdout, err) = run(&[
        s(&photo),
        "--mask",
        s(&lopsided),
        "-o",
        s(&out),
        "--model",
        "auto",
        "--angles",
        "-2:2:2",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_ne!(v["model"]["name"], "revolution", "{v}");
    assert!(
        v["model"]["revolution_refused"]
            .as_str()
            .unwrap()
            .contains("mirror IoU"),
        "{v}"
    );
    assert!(err.contains("not the revolution model"), "{err}");
    // Forced on a mask with a hole: an error naming it, nothing written.
    let out = dir.path().join("forced.gif");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&holed),
        "-o",
        s(&out),
        "--model",
        "revolution",
    ]);
    assert!(
        !ok && err.contains("--model revolution") && err.contains("hole"),
        "{err}"
    );
    assert!(!out.exists());
}

fn signed_volume(positions: &[[f32; 3]], triangles: &[[usize; 3]]) -> f64 {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| glam::Vec3::from(positions[i]));
            a.dot(b.cross(c)) as f64 / 6.0
        })
        .sum()
}

/// Edges not shared by exactly two triangles in opposite directions.
fn open_edges(triangles: &[[usize; 3]]) -> usize {
    let mut count = std::collections::HashMap::new();
    for t in triangles {
        for k in 0..3 {
            *count.entry((t[k], t[(k + 1) % 3])).or_insert(0i32) += 1;
            *count.entry((t[(k + 1) % 3], t[k])).or_insert(0i32) -= 1;
        }
    }
    count.values().filter(|&&c| c != 0).count()
}

#[test]
fn tnvs_mesh_writes_a_closed_outward_glass_that_other_readers_load() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    let obj = dir.path().join("glass.obj");
    let (ok, _, err) = run(&[
        "mesh",
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&obj),
        "--segments",
        "64",
    ]);
    assert!(ok && err.contains("tnvs mesh: wrote"), "{err}");
    let (models, _) = tobj::load_obj(
        &obj,
        &tobj::LoadOptions {
            single_index: true,
            triangulate: true,
            ..Default::default()
        },
    )
    .unwrap();
    let m = &models[0].mesh;
    let pos: Vec<[f32; 3]> = m.positions.chunks(3).map(|p| [p[0], p[1], p[2]]).collect();
    let tris: Vec<[usize; 3]> = m
        .indices
        .chunks(3)
        .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
        .collect();
    assert!(tris.len() > 1000 && m.normals.len() == m.positions.len());
    assert_eq!(open_edges(&tris), 0, "the OBJ is not watertight");
    assert!(signed_volume(&pos, &tris) > 0.0, "the OBJ faces inwards");
    // World units: within the unit sphere about the orbit's centre, +Y up (taller than the eye
    // is above the base: the bottle spans heights either side of 0).
    assert!(pos.iter().all(|p| glam::Vec3::from(*p).length() < 1.3));
    assert!(pos.iter().any(|p| p[1] > 0.3) && pos.iter().any(|p| p[1] < -0.3));

    let glb = dir.path().join("glass.glb");
    let (ok, _, err) = run(&[
        "mesh",
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&glb),
        "--segments",
        "64",
        "--ior",
        "1.5",
        "-q",
    ]);
    assert!(ok, "{err}");
    let g = gltf::Gltf::from_slice(&std::fs::read(&glb).unwrap()).expect("a valid glTF");
    assert!(
        g.extensions_used()
            .any(|e| e == "KHR_materials_transmission")
            && g.extensions_used().any(|e| e == "KHR_materials_ior")
    );
    let mat = g.materials().next().unwrap();
    assert_eq!(mat.ior(), Some(1.5));
    assert_eq!(
        mat.transmission().map(|t| t.transmission_factor()),
        Some(1.0)
    );
    let prim = g.meshes().next().unwrap().primitives().next().unwrap();
    assert_eq!(prim.indices().unwrap().count(), 3 * tris.len());

    let ply = dir.path().join("glass.ply");
    let (ok, _, err) = run(&[
        "mesh",
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&ply),
        "--segments",
        "64",
        "-q",
    ]);
    assert!(ok, "{err}");
    assert!(tnvs::trace::meshio::read_mesh(&ply).unwrap().open_edges() == 0);

    // The layer file of the same solid: read back by the layer reader, shaded by tnvs shade.
    let layers = dir.path().join("glass.exr");
    let (ok, _, err) = run(&[
        "mesh",
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&layers),
        "-q",
    ]);
    assert!(ok, "{err}");
    let (l, repairs) = tnvs::layers::Layers::read_exr(&layers).unwrap();
    assert_eq!((l.width, l.height), (320, 240));
    assert!(
        (0..l.width * l.height).any(|p| l.count(p) == 4),
        "a hollow glass's middle is crossed four times"
    );
    assert!(repairs.odd_pixels < 50, "{repairs:?}");
    let view = dir.path().join("view.png");
    let (ok, _, err) = run(&[
        "shade",
        s(&layers),
        "--env",
        s(&env_map()),
        "--angle",
        "5",
        "-o",
        s(&view),
    ]);
    assert!(ok && view.exists(), "{err}");

    let (ok, _, err) = run(&[
        "mesh",
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&dir.path().join("glass.stl")),
    ]);
    assert!(
        !ok && err.contains("expected an output ending in .obj, .ply or .glb"),
        "{err}"
    );
    assert!(!dir.path().join("glass.stl").exists());
}

/// The 64×32 test sky of the golden set.
fn env_map() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden/env_sky.exr")
}

/// A 32×16 map of its own (a warm gradient), for relighting.
fn warm_map(dir: &Path) -> PathBuf {
    let p = dir.join("warm.exr");
    exr::prelude::write_rgb_file(&p, 32, 16, |x, y| {
        (0.5 + x as f32 / 32.0, 0.4 + 0.02 * y as f32, 0.2)
    })
    .unwrap();
    p
}

/// Frame k of a PNG sequence, 8-bit RGB.
fn frame(dir: &Path, k: usize) -> Vec<u8> {
    image::open(dir.join(format!("{k:03}.png")))
        .unwrap()
        .to_rgb8()
        .into_raw()
}

#[test]
fn an_ior_sweep_traces_once_per_index_and_relighting_looks_the_same_exits_up_elsewhere() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    let sweep = dir.path().join("sweep");
    std::fs::create_dir(&sweep).unwrap();
    let pattern = sweep.join("%03d.png");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "--model",
        "revolution",
        "--ior",
        "1.3,1.7",
        "--angles",
        "5",
        "--size",
        "96x72",
        "-o",
        s(&pattern),
        "-q",
    ]);
    assert!(ok, "{err}");
    assert_ne!(
        frame(&sweep, 0),
        frame(&sweep, 1),
        "another IoR bends the light otherwise"
    );
    let relit = dir.path().join("relit");
    std::fs::create_dir(&relit).unwrap();
    let pattern = relit.join("%03d.png");
    let maps = [
        s(&env_map()).to_string(),
        s(&warm_map(dir.path())).to_string(),
    ];
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "--model",
        "revolution",
        "--env",
        &maps[0],
        "--env",
        &maps[1],
        "--angles",
        "5",
        "--size",
        "96x72",
        "-o",
        s(&pattern),
        "-q",
    ]);
    assert!(ok, "{err}");
    let (a, b) = (frame(&relit, 0), frame(&relit, 1));
    // The warm map is red-heavy: the second frame's glass and background are redder.
    let red = |v: &[u8]| v.chunks(3).map(|p| p[0] as f64 - p[2] as f64).sum::<f64>();
    assert!(red(&b) > red(&a) + 1000.0, "{} vs {}", red(&b), red(&a));
}

/// The fault harness reaches the revolution model's stages too: its one trace (`s1`), the
/// per-frame hand-over (`s2`) and the lookups (`render`) fail cleanly, nothing written.
#[test]
fn the_revolution_models_stages_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    for fault in ["s1@0", "s2@3", "render@2"] {
        let out = dir.path().join("f.gif");
        let o = common::tnvs()
            .args([
                s(&photo),
                "--mask",
                s(&mask),
                "--model",
                "revolution",
                "--angles",
                "-4:4:1",
                "--size",
                "64x48",
                "-o",
                s(&out),
            ])
            .env(tnvs::fault::VAR, fault)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{fault}: {err}");
        assert!(err.contains("injected failure"), "{fault}: {err}");
        assert!(!out.exists(), "{fault}");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "{fault}: litter"
        );
    }
}

/// Issue "Real photos", item 1: the photo stands in for its own map where it saw it; `--json`
/// says how much of each frame came from it, and `--no-photo-env` reads the map alone.
#[test]
fn the_photo_is_the_environment_where_it_saw_it_and_the_flag_turns_it_off() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    let env = env_map();
    let frames = |flag: Option<&str>| {
        let out = dir.path().join(format!("{}.exr", flag.unwrap_or("on")));
        let mut args = vec![
            s(&photo),
            "--mask",
            s(&mask),
            "--env",
            s(&env),
            "--model",
            "copy",
            "--angles",
            "0",
            "--size",
            "160x120",
            "-o",
            s(&out),
            "--json",
        ];
        args.extend(flag);
        let (ok, stdout, err) = run(&args);
        assert!(ok, "{err}");
        let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
        (
            tnvs::decode::decode_linear(&out).unwrap(),
            v["background_from_photo"].clone(),
        )
    };
    let (on, share_on) = frames(None);
    let (off, share_off) = frames(Some("--no-photo-env"));
    let share = share_on[0].as_f64().unwrap();
    assert!(
        share > 0.3 && share < 1.0,
        "the source view's share from the photo: {share_on}"
    );
    assert_eq!(
        share_off,
        serde_json::json!([]),
        "--no-photo-env: nothing from the photo"
    );
    // At the source view the background is then the photo itself, not the sky map: compared
    // where the mask is empty well away from the object and the frame's edge.
    let small = |p: &PathBuf| {
        image::open(p)
            .unwrap()
            .resize_exact(160, 120, image::imageops::FilterType::Triangle)
    };
    let (photo8, mask8) = (small(&photo).to_rgb8(), small(&mask).to_luma8());
    let srgb = |img: &tnvs::decode::LinearImage, k: usize, c: usize| {
        (tnvs::colour::linear_to_srgb(img.rgba[4 * k + c].clamp(0.0, 1.0)) * 255.0).round() as f64
    };
    let mean_diff = |img: &tnvs::decode::LinearImage| {
        let (mut sum, mut n) = (0.0, 0);
        for y in 6..114u32 {
            for x in 6..154u32 {
                let near_object = (-6i32..=6).any(|d| {
                    mask8.get_pixel((x as i32 + d).clamp(0, 159) as u32, y)[0] > 0
                        || mask8.get_pixel(x, (y as i32 + d).clamp(0, 119) as u32)[0] > 0
                });
                if !near_object {
                    let k = (y * 160 + x) as usize;
                    sum += (0..3)
                        .map(|c| (srgb(img, k, c) - photo8.get_pixel(x, y)[c] as f64).abs())
                        .sum::<f64>();
                    n += 3;
                }
            }
        }
        sum / n.max(1) as f64
    };
    let (d_on, d_off) = (mean_diff(&on), mean_diff(&off));
    assert!(
        d_on < 4.0 && d_off > d_on + 4.0,
        "background against the photo: {d_on:.2}/255 with it as environment, {d_off:.2} without"
    );
}

/// A glass traced by the synthesizer from `elevation_deg` above its centre, as a PNG photo and
/// mask (the photo in sRGB, as a camera writes it).
fn elevated_glass(dir: &Path, elevation_deg: f32) -> (PathBuf, PathBuf) {
    let traced = dir.join("traced.exr");
    let ok = std::process::Command::new(env!("CARGO_BIN_EXE_tnvs-synth"))
        .args(["render", "--shape", "tumbler:231510814551816", "--env"])
        .arg(env_map())
        .args(["--angle", "0", "--elevation", &elevation_deg.to_string()])
        .args(["--size", "320x240", "--spp", "4", "-o"])
        .arg(&traced)
        .status()
        .unwrap()
        .success();
    assert!(ok);
    let p = tnvs::exrio::read(&traced).unwrap();
    let (w, h) = (p.width as u32, p.height as u32);
    let srgb = |v: f32| (tnvs::colour::linear_to_srgb(v.clamp(0.0, 1.0)) * 255.0).round() as u8;
    let plane = |n: &str| {
        p.planes
            .get(n)
            .unwrap_or_else(|| panic!("no {n} in {:?}", p.planes.keys()))
    };
    let (r, g, b, m) = (plane("R"), plane("G"), plane("B"), plane("mask.Y"));
    let photo = image::RgbImage::from_fn(w, h, |x, y| {
        let k = (y * w + x) as usize;
        image::Rgb([srgb(r[k]), srgb(g[k]), srgb(b[k])])
    });
    let mask = image::GrayImage::from_fn(w, h, |x, y| {
        image::Luma([(m[(y * w + x) as usize].clamp(0.0, 1.0) * 255.0).round() as u8])
    });
    let (pp, mp) = (dir.join("up.png"), dir.join("up_mask.png"));
    photo.save(&pp).unwrap();
    mask.save(&mp).unwrap();
    (pp, mp)
}

/// The camera's elevation (issue "Real photos", item 2): estimated from a glass's rim and base
/// when not given, taken as given, refused past ±45° with the flag's name, and level for the
/// fixture bottle, which was traced level.
#[test]
fn the_elevation_is_estimated_from_the_rim_and_base_or_taken_as_given() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = elevated_glass(dir.path(), 12.0);
    let out = dir.path().join("up.gif");
    let json = |extra: &[&str]| {
        let mut args = vec![
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--angles",
            "-6:6:6",
        ];
        args.extend_from_slice(extra);
        args.push("--json");
        let (ok, stdout, err) = run(&args);
        assert!(ok, "{err}");
        (
            serde_json::from_slice::<serde_json::Value>(&stdout).unwrap(),
            err,
        )
    };
    let (v, err) = json(&[]);
    assert_eq!(v["elevation"]["how"], "estimated", "{v}");
    let e = v["elevation"]["degrees"].as_f64().unwrap();
    assert!(
        (e - 12.0).abs() < 2.0,
        "estimated {e}° for a glass seen from 12°"
    );
    assert!(
        err.contains("above the object's centre, estimated"),
        "{err}"
    );
    assert_eq!(v["model"]["name"], "revolution", "{v}");
    let (v, _) = json(&["--elevation", "12"]);
    assert_eq!(v["elevation"]["how"], "given", "{v}");
    assert_eq!(v["elevation"]["degrees"], 12.0, "{v}");
    // The networks are warned about; copy runs none.
    let (_, err) = json(&["--elevation", "12", "--model", "photo"]);
    assert!(err.contains("trained with it level"), "{err}");
    let (_, err) = json(&["--elevation", "12", "--model", "copy"]);
    assert!(!err.contains("trained with it level"), "{err}");
    for bad in ["50", "-46", "nan"] {
        let (ok, _, err) = run(&[
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--elevation",
            bad,
        ]);
        assert!(
            !ok && err.contains("--elevation") && err.contains("±45"),
            "{bad}: {err}"
        );
    }
    let (fixture, fixture_mask) = fixture();
    let (ok, stdout, err) = run(&[
        s(&fixture),
        "--mask",
        s(&fixture_mask),
        "-o",
        s(&out),
        "--angles",
        "3",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    let e = v["elevation"]["degrees"].as_f64().unwrap();
    assert!(e.abs() < 2.0, "the level fixture: {}", v["elevation"]);
}

/// In the photo's own map a revolution frame is the photo changed as the fitted glass says it
/// changes (`src/revolution/from_photo.rs`): at the source view, on the pixels the glass
/// covers, it is the photo, as copy's is; at another view it is not.
#[test]
fn the_revolution_models_source_view_is_the_photo_on_the_glass() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    let env = env_map();
    let view = |model: &str, angle: &str| {
        let out = dir.path().join(format!("{model}{angle}.png"));
        let (ok, _, err) = run(&[
            s(&photo),
            "--mask",
            s(&mask),
            "--env",
            s(&env),
            "--model",
            model,
            "--angles",
            angle,
            "--size",
            "160x120",
            "-o",
            s(&out),
            "-q",
        ]);
        assert!(ok, "{err}");
        image::open(&out).unwrap().to_rgb8()
    };
    let m = image::open(&mask)
        .unwrap()
        .resize_exact(160, 120, image::imageops::FilterType::Triangle)
        .to_luma8();
    let worst = |a: &image::RgbImage, b: &image::RgbImage| {
        let (mut worst, mut n) = (0i32, 0);
        for ((p, q), c) in a.pixels().zip(b.pixels()).zip(m.pixels()) {
            if c[0] == 255 {
                n += 1;
                for k in 0..3 {
                    worst = worst.max((p[k] as i32 - q[k] as i32).abs());
                }
            }
        }
        assert!(n > 300, "{n} covered pixels");
        worst
    };
    let copy = view("copy", "0");
    let at0 = worst(&view("revolution", "0"), &copy);
    assert!(
        at0 <= 1,
        "the source view differs from the photo by {at0}/255 on the glass"
    );
    let at6 = worst(&view("revolution", "6"), &copy);
    assert!(
        at6 > 5,
        "the view at 6° is the photo to {at6}/255: the fit's change is lost"
    );
}

/// Issue "Real photos": a map that does not line up with the photo (here a green and magenta
/// checkerboard, nobody's room) is taken as it is, and the directions the object hid, and
/// those just past the frame, come from the photo's own surroundings instead; with the same
/// map given as the photo's own (`--env-rotate 0`) they come from the map. Counted: the
/// pixels of the view at 9° that show the map's colours.
#[test]
fn where_the_map_does_not_line_up_the_photo_fills_what_the_object_hid() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask) = fixture();
    let map = dir.path().join("checker.exr");
    exr::prelude::write_rgb_file(&map, 64, 32, |x, y| {
        if (x / 4 + y / 4) % 2 == 0 {
            (0.0, 1.0, 0.0)
        } else {
            (1.0, 0.0, 1.0)
        }
    })
    .unwrap();
    let view = |extra: &[&str]| {
        let out = dir.path().join(format!("{}.png", extra.len()));
        let mut args = vec![
            s(&photo),
            "--mask",
            s(&mask),
            "--env",
            s(&map),
            "--model",
            "copy",
            "--angles",
            "9",
            "--size",
            "160x120",
            "--exposure",
            "1",
            "-o",
            s(&out),
            "--json",
        ];
        args.extend(extra);
        let (ok, stdout, err) = run(&args);
        assert!(ok, "{err}");
        let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
        let img = image::open(&out).unwrap().to_rgb8();
        let map_coloured = img
            .pixels()
            .filter(|p| {
                let [r, g, b] = p.0.map(i32::from);
                (g - r).abs() > 120 && (g - b).abs() > 120
            })
            .count();
        (v, map_coloured)
    };
    let (auto, from_photo) = view(&[]);
    assert_eq!(auto["env_rotation"]["found"], false, "{auto}");
    assert_eq!(auto["hidden_directions_from"], "photo", "{auto}");
    let (given, from_map) = view(&["--env-rotate", "0"]);
    assert_eq!(given["hidden_directions_from"], "map", "{given}");
    assert!(
        from_map > 200 && from_photo * 20 < from_map,
        "pixels in the map's colours at 9°: {from_photo} filled from the photo, {from_map} from the map"
    );
}
