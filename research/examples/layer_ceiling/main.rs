//! The ceiling of the layered scene model (issue "Layered scene model", item 3): how close
//! the true layers of the source view (orbit angle 0°), meshed (`src/layers/mesh.rs`) and path
//! traced, come to the full-path truth at the other views — beside *copy* (the photo's object
//! pixels over the new view's background) and the two-bounce oracle (the rendering layer on the
//! true normals of that view) — and in a second environment the photo was not taken in, where
//! copy cannot go. Masked PSNR (docs/design.md "Metrics") over the truth's coverage at each view.
//!
//! Objects: the test split of the dataset `tnvs-synth dataset --count COUNT --seed SEED --envs
//! ENVS` (the same objects, maps, yaws and exposures; none is traced here but what is
//! measured), the first PER_FAMILY of each family; with `--meshes DIR`, every mesh file there
//! too (measuring only: the figurines are never trained on). Each view is traced at the
//! dataset's size with `--spp` samples in every pixel, truth and layers alike.
//!
//!     cargo run --release -p tnvs-research --example layer_ceiling -- --envs assets/envmaps [--count 1200]
//!         [--seed 1] [--per-family 3] [--meshes assets/meshes] [--size 256x192] [--spp 4]
//!         [--layer-scale 1] [--tracer mesh|ldi] [--layer-trace W:D:F:SPP:AA ...] [--source-only]
//!         [--predicted | --models DIR] [--truth-in-crop | --hybrid PART] [--mirror-mean] [--s2-step DEG] [--warp] [--blend] [--fit]
//!
//! "unseen %" is the share of each view's object pixels whose first surface the source layers
//! do not hold (disocclusion; see `unseen_percent`): the tracer lets such a ray pass through
//! the gap, on to whatever layer lies behind.
//!
//! `--layer-scale S` peels the layers at S× the output's resolution each way (the layer file
//! finer than the frames it renders). `--prior` also measures the balloon prior of the photo's
//! mask (`src/layers/prior.rs`): its normals' mean angle to the true first and last layers'
//! at the source view, and its two layers traced like the true ones.
//!
//! `--predicted` (the embedded networks) or `--models DIR` measures the *predicted* layers
//! instead (issue "Networks that predict the layers"): the layered S1 on the photo's crop, its
//! layers made a stack (`src/layers/predicted.rs`) and meshed in the crop's window — what
//! `tnvs --bounces layers` does — beside today's `--bounces 2` (S1, S2 and the rendering
//! layer on their normals, pasted into the frame as the clip does), both seen by the truth's
//! cameras (the orbit about the object's centre), and the source view against the photo.
//! A table of the new views (issue 14 item 7: does a per-angle S2 still help?) sets the
//! layers seen from each view — their first hit's normal and the N2 traced through them —
//! beside S2's normals there, against the truth's, and the share of the view's object each
//! covers (`Predicted::normal_errors`).
//! `--mirror-mean` averages the network's layers with its layers of the mirrored photo
//! (`Networks::s1_layers_mirror_mean`). `--source-only` measures the source view alone.
//! `--s2-step DEG` runs the "bounces 2" columns' S2 decoder at key angles DEG apart, the views
//! between blended, as a clip at whole degrees does (`tnvs --s2-step`, `src/key_angles.rs`:
//! with 2, ±3° and ±9° are keys, ±6° is blended from ±5° and ±7°); 0 (the default) decodes
//! every view at its own angle.
//!
//! "carried" is the photo's own residual carried to each view: copy plus the change the
//! layers make to what the object adds over its background, photo + R(θ) − R(0°) where the
//! object is (issue "Networks that predict the layers"); in the photo's environment only.
//!
//! `--warp` adds the photo warped along the refraction flow (`warp.rs`): each new view's
//! object pixel takes the photo's pixel whose exit direction through the layers is nearest its
//! own ("warped"; "warped ½" moves half the way), the same with the true shape's directions
//! ("warped truth": the method's ceiling), and the share of pixels that found one.
//!
//! `--hybrid n1|normals|depths|geometry|behind|tilt:DEG|tilt-all:DEG` (with `--predicted`) measures the true layers peeled
//! through the crop window with that part of them the network's (`hybrid.rs`): what each part
//! of the prediction's error costs.
//!
//! `--blend` adds copy and the layers' render blended pixel by pixel (a·copy + (1 − a)·layers,
//! a = 0.5, 0.7, 0.85; `BLENDS`): two estimates whose errors differ, averaged. In the photo's
//! environment only, as copy.
//!
//! `--fit` (with `--predicted`) fits the predicted layers to the photo through the tracer
//! before anything is measured (`fit.rs`: the tilt and spacing whose source view is nearest
//! the photo in its own environment); the fitted layers are then measured as the network's are.
//!
//! `--layer-trace W:D:F:SPP:AA` (repeatable) sets how the layers are traced, the truth staying
//! as it is: branch threshold W, depth D, faint branches F (`drop`, or `env`: read from the
//! environment, `trace::path::Faint`), SPP samples in every pixel (AA `all`) or on the
//! silhouette only (`edge`). The first is the main tables'; a last table gives each one's
//! error beside its cost (rays per object pixel, seconds per view). Default: the truth's own
//! `0.01:32:drop:SPP:all`.

use anyhow::Result;
use std::collections::BTreeMap;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::envmap::EnvMap;
use tnvs::quantity::{Exposure, Ior};
use tnvs::synth::dataset::{DATASET_DEPTH, DATASET_MIN_WEIGHT, MIX};
use tnvs::trace::bvh::MeshShape;
use tnvs::trace::path::TraceParams;
use tnvs::trace::shape::Shape;
use tnvs::trace::view::{render_view_sampled, ViewLayers};
use tnvs_research::objects::{test_objects, Sample};

mod fit;
mod hybrid;
mod options;
mod warp;
use options::{opts, Tracing};

const ANGLES: [f32; 6] = [-9.0, -6.0, -3.0, 3.0, 6.0, 9.0];

/// `--blend`: copy's weight in each blend of copy and the layers' render, by column.
const BLENDS: [(&str, f32); 3] = [("blend 0.5", 0.5), ("blend 0.7", 0.7), ("blend 0.85", 0.85)];
/// The blend whose SSIM is given too, and its column.
const BLEND_SSIM: (&str, &str) = ("blend 0.7", "SSIM blend 0.7");

fn trace(shape: &dyn Shape, cam: &Camera, env: &EnvMap, t: &Tracing, exposure: f32) -> ViewLayers {
    let p = TraceParams {
        ior: tnvs::render::DEFAULT_IOR,
        max_depth: t.depth,
        min_weight: t.min_weight,
        level: env.level_for_footprint(cam.pixel_footprint_rad()),
        faint: t.faint,
    };
    let mut v = render_view_sampled(shape, cam, env, &p, t.spp, 0, t.everywhere);
    for x in v.rgb.iter_mut().chain(v.twobounce.iter_mut()) {
        *x *= exposure;
    }
    v
}

/// Disocclusion: the share of the object's pixels in the view `cam` whose first surface (the
/// true shape's) the source layers do not hold — its point, projected into the source camera,
/// has no layer within three pixel widths in depth at that pixel or its eight neighbours.
fn unseen_percent(
    shape: &dyn Shape,
    cam: &Camera,
    mask: &[f32],
    layers: &tnvs::layers::Layers,
    source: &Camera,
) -> f64 {
    let (lw, lh) = (layers.width as i64, layers.height as i64);
    let (mut object, mut unseen) = (0usize, 0usize);
    for (p, _) in mask.iter().enumerate().filter(|(_, &m)| m >= 0.5) {
        let d = cam.to_world(cam.ray_cam(p % cam.width, p / cam.width));
        let Some(hit) = shape.intersect(cam.eye, d, 1e-4) else {
            continue;
        };
        object += 1;
        let x = cam.eye + hit.t * d;
        let r = (x - source.eye).length();
        let tol = 3.0 * source.pixel_footprint_rad() * r;
        let seen = source.project(x).is_some_and(|(u, v)| {
            (-1..=1).any(|dy| {
                (-1..=1).any(|dx| {
                    let (i, j) = (u as i64 + dx, v as i64 + dy);
                    i >= 0 && j >= 0 && i < lw && j < lh && {
                        let q = (j * lw + i) as usize;
                        (0..layers.count(q)).any(|k| (layers.depth[k][q] - r).abs() <= tol)
                    }
                })
            })
        });
        unseen += usize::from(!seen);
    }
    100.0 * unseen as f64 / object.max(1) as f64
}

/// The background the camera sees through each pixel centre (exposure applied).
fn background(cam: &Camera, env: &EnvMap, exposure: f32) -> Vec<f32> {
    let level = env.level_for_footprint(cam.pixel_footprint_rad());
    (0..cam.width * cam.height)
        .flat_map(|p| {
            env.lookup(
                level,
                cam.to_world(cam.ray_cam(p % cam.width, p / cam.width)),
            )
            .map(|c| c * exposure)
        })
        .collect()
}

#[derive(Default)]
struct Sums {
    n: usize,
    values: BTreeMap<&'static str, f64>,
}

impl Sums {
    fn add(&mut self, row: &[(&'static str, f64)]) {
        self.n += 1;
        for (k, v) in row {
            *self.values.entry(k).or_default() += v;
        }
    }
    fn mean(&self, k: &str) -> f64 {
        self.values.get(k).map_or(f64::NAN, |v| v / self.n as f64)
    }
}

/// A table cell: SSIM to three decimals, dB and percentages to two.
fn cell(column: &str, v: f64) -> String {
    if column.starts_with("SSIM") {
        format!("{v:.3}")
    } else {
        format!("{v:.2}")
    }
}

/// What the networks make of one object's photo (`--predicted`): the layered S1's layers as
/// a mesh, and S1's normals and S2's features for the two-bounce frames.
struct Predicted<'a> {
    nets: &'a tnvs::infer::Networks,
    mesh: MeshShape,
    window: tnvs::crop::CropWindow,
    crop_mask: Vec<f32>,
    s1: Vec<f32>,
    features: tnvs::infer::S2Features,
    photo_mask: Vec<f32>,
    /// `--s2-step`: the clip's key angles (`None`: each view decoded at its own angle).
    s2_step: Option<tnvs::key_angles::KeyStep>,
    /// The layer stack in the crop (what `mesh` was made from) and the crop pixels' rays.
    layers: tnvs::layers::Layers,
    rays: Vec<glam::Vec3>,
}

impl<'a> Predicted<'a> {
    /// With `truth` the true layers of `shape` peeled through the crop window replace the
    /// network's; with `hybrid` too, they keep the network's part of that name (`hybrid.rs`).
    fn new(
        nets: &'a tnvs::infer::Networks,
        photo: &ViewLayers,
        cam0: &Camera,
        truth: Option<&dyn Shape>,
        hybrid: Option<hybrid::Part>,
        mirror_mean: bool,
        s2_step: f32,
    ) -> Result<Self> {
        let (w, h) = (cam0.width, cam0.height);
        let mask = photo.normals.mask.clone();
        let window = tnvs::crop::CropWindow::from_mask(&mask, w, h, "the photo")?;
        let scene = tnvs::scene::Scene {
            width: w,
            height: h,
            rgb: photo.rgb.clone(),
            mask: mask.clone(),
            window,
            elevation: tnvs::camera::Elevation::LEVEL,
        };
        let (image, crop_mask) = scene.crop();
        let size = tnvs::infer::SIZE;
        let rays = window.rays(cam0, size);
        let peel = |shape: &dyn Shape| {
            let win = tnvs::trace::view::Window {
                x0: window.x0,
                y0: window.y0,
                scale: window.scale(size),
                width: size,
                height: size,
            };
            tnvs::layers::peel::peel_window(shape, cam0, &win, &crop_mask)
        };
        let predict = || -> Result<tnvs::layers::Layers> {
            let pred = if mirror_mean {
                nets.s1_layers_mirror_mean(&image, &crop_mask, &rays)?
            } else {
                nets.s1_layers(&image, &crop_mask, &rays)?
            };
            Ok(tnvs::layers::predicted::to_layers(&pred, &crop_mask, size)?.0)
        };
        let layers = match (truth, hybrid) {
            (Some(shape), None) => peel(shape),
            (Some(shape), Some(part)) => {
                let pred = if part.uses_prediction() {
                    predict()?
                } else {
                    tnvs::layers::Layers::empty(size, size, 0)
                };
                hybrid::merge(&peel(shape), &pred, part)?
            }
            (None, _) => predict()?,
        };
        let (mesh, _) = tnvs::layers::mesh::mesh_crop_layers(&layers, cam0, &window)?;
        let s1 = nets.s1(&image, &crop_mask)?;
        let features = nets.s2_encode(&s1, &crop_mask)?;
        let s2_step = tnvs::key_angles::KeyStep::new(s2_step, "--s2-step")?;
        Ok(Predicted {
            nets,
            mesh,
            window,
            crop_mask,
            s1,
            features,
            photo_mask: mask,
            s2_step,
            layers,
            rays,
        })
    }

    /// `--fit`: the layers replaced by the reshaping (`fit.rs`) whose mesh `score`s highest
    /// (the source view's PSNR against the photo).
    fn fit(&mut self, cam0: &Camera, score: impl Fn(&MeshShape) -> f64) -> Result<fit::Fitted> {
        let before = score(&self.mesh);
        let mut best = (before, 1.0f32, 1.0f32, None);
        for &tilt in &fit::TILTS {
            for &spacing in &fit::SPACINGS {
                if tilt == 1.0 && spacing == 1.0 {
                    continue;
                }
                let (mesh, _) = tnvs::layers::mesh::mesh_crop_layers(
                    &fit::reshape(&self.layers, &self.rays, tilt, spacing),
                    cam0,
                    &self.window,
                )?;
                let db = score(&mesh);
                if db > best.0 {
                    best = (db, tilt, spacing, Some(mesh));
                }
            }
        }
        if let Some(mesh) = best.3 {
            self.mesh = mesh;
        }
        Ok(fit::Fitted {
            tilt: best.1,
            spacing: best.2,
            before_db: before,
            after_db: best.0,
        })
    }

    /// The normal maps today's `--bounces 2` renders at orbit angle `theta`: S1's pasted with
    /// the photo's mask at the source view, S2's decoded (through the clip's key angles with
    /// `--s2-step`) elsewhere.
    fn two_bounce_maps(&self, theta: f32, w: usize, h: usize) -> Result<tnvs::normals::NormalMaps> {
        if theta == 0.0 {
            return Ok(tnvs::scene::paste(
                &self.window,
                &self.s1,
                &self.crop_mask,
                w,
                h,
                Some(&self.photo_mask),
            ));
        }
        use tnvs::key_angles::{blend, KeySource};
        let (n, m) = match self.s2_step.map(|s| s.source(theta)) {
            None | Some(KeySource::Exact) => self.nets.s2_decode(&self.features, theta)?,
            Some(KeySource::Between { a, b, w }) => {
                let ((na, ma), (nb, mb)) = (
                    self.nets.s2_decode(&self.features, a)?,
                    self.nets.s2_decode(&self.features, b)?,
                );
                blend(&na, &ma, &nb, &mb, w)
            }
        };
        Ok(tnvs::scene::paste(&self.window, &n, &m, w, h, None))
    }

    /// The paper's N1 and N2 at view `cam` (orbit angle `theta`) two ways, against `truth`'s
    /// (mean angles in degrees over the truth's object pixels where both ways give normals):
    /// the predicted layers seen from `cam` (the first hit's normal, and the inward normal
    /// where the ray refracted there leaves, traced through the layers: issue 14 items 1 and
    /// 7), and `--bounces 2`'s maps (S1's at the source view, S2's elsewhere, pasted as the
    /// clip does). Also the share (%) of the truth's object pixels each way covers: a view's
    /// pixels the source view did not see (disocclusion) are where a per-angle S2 could add
    /// what the layers lack.
    fn normal_errors(
        &self,
        truth: &ViewLayers,
        cam: &Camera,
        theta: f32,
        env: &EnvMap,
    ) -> Result<ViewNormals> {
        let (w, h) = (cam.width, cam.height);
        let maps = self.two_bounce_maps(theta, w, h)?;
        let p = TraceParams {
            ior: tnvs::render::DEFAULT_IOR,
            max_depth: DATASET_DEPTH,
            min_weight: DATASET_MIN_WEIGHT,
            level: 0,
            faint: tnvs::trace::path::Faint::Drop,
        };
        let ang =
            |a: glam::Vec3, b: glam::Vec3| (a.dot(b).clamp(-1.0, 1.0) as f64).acos().to_degrees();
        let (mut sums, mut both, mut object, mut by_layers, mut by_maps) =
            ([0.0f64; 4], 0usize, 0usize, 0usize, 0usize);
        for k in 0..w * h {
            let (t1, t2) = (truth.normals.n1_at(k), truth.normals.n2_at(k));
            if truth.normals.mask[k] < 0.5 || t1 == glam::Vec3::ZERO || t2 == glam::Vec3::ZERO {
                continue;
            }
            object += 1;
            let d = cam.to_world(cam.ray_cam(k % w, k / w));
            let tb = tnvs::trace::path::two_bounce(&self.mesh, env, cam.eye, d, &p);
            let (p1, p2) = (maps.n1_at(k), maps.n2_at(k));
            let mapped = p1 != glam::Vec3::ZERO && p2 != glam::Vec3::ZERO;
            by_layers += usize::from(tb.is_some());
            by_maps += usize::from(mapped);
            let Some(tb) = tb.filter(|_| mapped) else {
                continue;
            };
            let e = [
                ang(cam.to_camera(tb.n1), t1),
                ang(cam.to_camera(tb.n2), t2),
                ang(p1.normalize(), t1),
                ang(p2.normalize(), t2),
            ];
            for (s, e) in sums.iter_mut().zip(e) {
                *s += e;
            }
            both += 1;
        }
        let [l1, l2, m1, m2] = sums.map(|s| s / both.max(1) as f64);
        let share = |n: usize| 100.0 * n as f64 / object.max(1) as f64;
        Ok(ViewNormals {
            layers: (l1, l2),
            maps: (m1, m2),
            layers_cover: share(by_layers),
            maps_cover: share(by_maps),
        })
    }

    /// Today's `--bounces 2` frame at `cam` (orbit angle `theta`) in `env`.
    fn two_bounce(
        &self,
        cam: &Camera,
        theta: f32,
        env: &EnvMap,
        exposure: f32,
    ) -> Result<Vec<f32>> {
        let maps = self.two_bounce_maps(theta, cam.width, cam.height)?;
        let params = tnvs::render::ShadeParams::new(Ior::DEFAULT, Exposure::new(exposure).unwrap());
        let mut frame = tnvs::render::Frame::new(cam.width, cam.height);
        tnvs::render::render(
            &tnvs::render::RenderInputs::new(&maps, cam, env, params),
            &mut frame,
            0,
        )?;
        Ok(frame.rgb)
    }
}

/// [`Predicted::normal_errors`] at one view: (N1, N2) mean errors in degrees of the layers'
/// and of `--bounces 2`'s maps, and the share (%) of the truth's object pixels each covers.
struct ViewNormals {
    layers: (f64, f64),
    maps: (f64, f64),
    layers_cover: f64,
    maps_cover: f64,
}

impl ViewNormals {
    /// As a table row's cells.
    fn cells(&self) -> [(&'static str, f64); 6] {
        [
            ("layers N1", self.layers.0),
            ("layers N2", self.layers.1),
            ("S2 N1", self.maps.0),
            ("S2 N2", self.maps.1),
            ("layers cover %", self.layers_cover),
            ("S2 cover %", self.maps_cover),
        ]
    }
}

fn main() -> Result<()> {
    let o = opts()?;
    let objects = test_objects(&Sample {
        envs: &o.envs,
        count: o.count,
        seed: o.seed,
        size: o.size,
        spp: o.spp,
        per_family: o.per_family,
        meshes: o.meshes.as_deref(),
    })?;
    let families: Vec<String> = MIX
        .iter()
        .map(|(f, _)| f.to_string())
        .chain(["mesh files".to_string()])
        .collect();
    let mut by_family: BTreeMap<String, Sums> = BTreeMap::new();
    let mut by_angle: BTreeMap<i32, Sums> = BTreeMap::new();
    let mut source: BTreeMap<String, Sums> = BTreeMap::new();
    let t0 = std::time::Instant::now();
    let (w, h) = o.size;
    // Time spent meshing, and tracing the layers in the photo's environment (for speed).
    let (mut build_s, mut trace_s, mut traced) = (0.0f64, 0.0f64, 0usize);
    let truth_tracing = Tracing::truth(o.spp);
    let coding = o.warp.then(warp::direction_maps).transpose()?;
    // Per `--layer-trace`: source view, layers and relit layers (dB), rays per object pixel and
    // seconds per view (the photo's environment).
    let mut per_tracing: Vec<Sums> = o.layer_traces.iter().map(|_| Sums::default()).collect();
    let nets = match &o.predicted {
        None => None,
        Some(None) => Some(tnvs::infer::Networks::embedded()?),
        Some(Some(dir)) => Some(tnvs::infer::Networks::from_dir(dir)?),
    };
    for ob in &objects {
        let cam0 = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG)?;
        let photo = trace(&ob.shape, &cam0, &ob.env, &truth_tracing, ob.exposure);
        // The layers at `layer_scale` × the output's resolution (coverage is not needed to mesh).
        let (lw, lh) = (w * o.layer_scale, h * o.layer_scale);
        let cam_l = Camera::orbit(0.0, lw, lh, DEFAULT_FOV_DEG)?;
        let layers = tnvs::layers::peel::peel(&ob.shape, &cam_l, &vec![1.0; lw * lh]);
        let tb = std::time::Instant::now();
        let (mesh, stats) = tnvs::layers::mesh::mesh_layers(&layers, &cam_l)?;
        let ldi = if o.ldi {
            Some(tnvs_research::ldi::LdiShape::new(&layers, &cam_l)?)
        } else {
            None
        };
        let truth_in_crop =
            (o.truth_in_crop || o.hybrid.is_some()).then_some(&ob.shape as &dyn Shape);
        let mut predicted = nets
            .as_ref()
            .map(|n| {
                Predicted::new(
                    n,
                    &photo,
                    &cam0,
                    truth_in_crop,
                    o.hybrid,
                    o.mirror_mean,
                    o.s2_step,
                )
            })
            .transpose()?;
        let fitted = match predicted.as_mut().filter(|_| o.fit) {
            Some(p) => {
                let score = |mesh: &MeshShape| {
                    tnvs::metrics::psnr(
                        &trace(mesh, &cam0, &ob.env, &o.layer_traces[0], ob.exposure).rgb,
                        &photo.rgb,
                        Some(&photo.normals.mask),
                    )
                };
                let f = p.fit(&cam0, score)?;
                println!(
                    "{}: fitted tilt {} spacing {}: source view {:.2} -> {:.2} dB",
                    ob.name, f.tilt, f.spacing, f.before_db, f.after_db
                );
                Some(f)
            }
            None => None,
        };
        let layered: &dyn Shape = match &predicted {
            Some(p) => &p.mesh,
            None => match &ldi {
                Some(ldi) => ldi,
                None => &mesh,
            },
        };
        build_s += if o.ldi {
            0.0
        } else {
            tb.elapsed().as_secs_f64()
        };
        let again: Vec<ViewLayers> = o
            .layer_traces
            .iter()
            .map(|t| trace(layered, &cam0, &ob.env, t, ob.exposure))
            .collect();
        let src_dbs: Vec<f64> = again
            .iter()
            .map(|a| tnvs::metrics::psnr(&a.rgb, &photo.rgb, Some(&photo.normals.mask)))
            .collect();
        let src_db = src_dbs[0];
        let again = &again[0];
        // The same away from the silhouette: pixels whose 3×3 neighbourhood is all object.
        let m = &photo.normals.mask;
        let inner: Vec<f32> = (0..w * h)
            .map(|p| {
                let (x, y) = ((p % w) as i64, (p / w) as i64);
                let all = (-1..=1).all(|dy| {
                    (-1..=1).all(|dx| {
                        let (u, v) = (x + dx, y + dy);
                        u >= 0
                            && v >= 0
                            && u < w as i64
                            && v < h as i64
                            && m[v as usize * w + u as usize] >= 1.0
                    })
                });
                if all {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let src_inner = tnvs::metrics::psnr(&again.rgb, &photo.rgb, Some(&inner));
        let bg0 = background(&cam0, &ob.env, ob.exposure);
        // Exit directions at the source view, of the layers and of the truth (`--warp`).
        let dirs = |shape: &dyn Shape, cam: &Camera, t: &Tracing| {
            let (coded, white) = coding.as_ref().expect("--warp");
            warp::exit_directions(
                &trace(shape, cam, coded, t, 1.0).rgb,
                &trace(shape, cam, white, t, 1.0).rgb,
            )
        };
        let source_dirs = o.warp.then(|| {
            (
                dirs(layered, &cam0, &o.layer_traces[0]),
                dirs(&ob.shape, &cam0, &truth_tracing),
            )
        });
        let mut src_row = vec![("source", src_db), ("source inside", src_inner)];
        if let Some(p) = &predicted {
            let v = p.normal_errors(&photo, &cam0, 0.0, &ob.env)?;
            src_row.extend([
                ("layers N1", v.layers.0),
                ("layers N2", v.layers.1),
                ("S1 N1", v.maps.0),
                ("S1 N2", v.maps.1),
            ]);
        }
        let k_max = (0..lw * lh).map(|p| layers.count(p)).max().unwrap_or(0);
        // The balloon prior of the photo's mask, and its normals' error against the truth's
        // first and last layers at the source view (degrees, over the object).
        let prior = if o.prior {
            let truth1 = tnvs::layers::peel::peel(&ob.shape, &cam0, &photo.normals.mask);
            let balloon = tnvs::layers::prior::balloon(&photo.normals.mask, &cam0);
            let (mut e1, mut e2, mut n) = (0.0f64, 0.0f64, 0usize);
            for p in 0..w * h {
                let c = truth1.count(p);
                if photo.normals.mask[p] >= 0.5 && c >= 2 && balloon.count(p) == 2 {
                    let ang = |a: glam::Vec3, b: glam::Vec3| {
                        (a.dot(b).clamp(-1.0, 1.0) as f64).acos().to_degrees()
                    };
                    e1 += ang(balloon.normal[0][p], truth1.normal[0][p]);
                    e2 += ang(balloon.normal[1][p], truth1.normal[c - 1][p]);
                    n += 1;
                }
            }
            let (mesh, _) = tnvs::layers::mesh::mesh_layers(&balloon, &cam0)?;
            src_row.extend([
                ("prior first", e1 / n.max(1) as f64),
                ("prior last", e2 / n.max(1) as f64),
            ]);
            Some(mesh)
        } else {
            None
        };
        if let Some(f) = fitted {
            src_row.extend([
                ("fit tilt", f.tilt as f64),
                ("fit spacing", f.spacing as f64),
                ("source before fit", f.before_db),
            ]);
        }
        source.entry(ob.family.clone()).or_default().add(&src_row);
        let mut line = format!(
            "{:<28} K={k_max:<2} {:>6} tris  source {src_db:5.1} dB (inside {src_inner:5.1}) |",
            ob.name, stats.triangles
        );
        let angles: &[f32] = if o.source_only { &[] } else { &ANGLES };
        for &theta in angles {
            let cam = Camera::orbit(theta, w, h, DEFAULT_FOV_DEG)?;
            let truth = trace(&ob.shape, &cam, &ob.env, &truth_tracing, ob.exposure);
            let re_truth = trace(&ob.shape, &cam, &ob.relight, &truth_tracing, ob.exposure);
            let mask = Some(&truth.normals.mask[..]);
            let re_mask = Some(&re_truth.normals.mask[..]);
            let object_px = truth
                .normals
                .mask
                .iter()
                .map(|&m| m as f64)
                .sum::<f64>()
                .max(1.0);
            let mut layered_views = Vec::new();
            for (k, t) in o.layer_traces.iter().enumerate() {
                let tt = std::time::Instant::now();
                let ours = trace(layered, &cam, &ob.env, t, ob.exposure);
                let seconds = tt.elapsed().as_secs_f64();
                let re_ours = trace(layered, &cam, &ob.relight, t, ob.exposure);
                per_tracing[k].add(&[
                    ("source", src_dbs[k]),
                    ("layers", tnvs::metrics::psnr(&ours.rgb, &truth.rgb, mask)),
                    (
                        "relit",
                        tnvs::metrics::psnr(&re_ours.rgb, &re_truth.rgb, re_mask),
                    ),
                    ("rays", ours.rays as f64 / object_px),
                    ("seconds", seconds),
                ]);
                layered_views.push((ours, re_ours, seconds));
            }
            let (ours, re_ours, seconds) = layered_views.swap_remove(0);
            trace_s += seconds;
            traced += 1;
            let bg = background(&cam, &ob.env, ob.exposure);
            let m0 = &photo.normals.mask;
            let copy: Vec<f32> = (0..w * h * 3)
                .map(|k| m0[k / 3] * photo.rgb[k] + (1.0 - m0[k / 3]) * bg[k])
                .collect();
            // The photo's own residual carried to the view (issue 14): copy plus the change
            // the layers make to what the object adds over its background, photo + R(θ) − R(0°)
            // where the object is.
            let carried: Vec<f32> = (0..w * h * 3)
                .map(|k| (copy[k] + (ours.rgb[k] - bg[k]) - (again.rgb[k] - bg0[k])).max(0.0))
                .collect();
            let mut warped = Vec::new();
            if let Some((pred0, true0)) = &source_dirs {
                let views = |source_dirs, dirs, cover| warp::Views {
                    width: w,
                    height: h,
                    photo: &photo.rgb,
                    photo_mask: m0,
                    source_dirs,
                    dirs,
                    cover,
                    background: &bg,
                };
                let (pred, truth_dirs) = (
                    dirs(layered, &cam, &o.layer_traces[0]),
                    dirs(&ob.shape, &cam, &truth_tracing),
                );
                let full = warp::warp(&views(pred0, &pred, &ours.normals.mask), &copy, 1.0);
                let half = warp::warp(&views(pred0, &pred, &ours.normals.mask), &copy, 0.5);
                let ceiling =
                    warp::warp(&views(true0, &truth_dirs, &truth.normals.mask), &copy, 1.0);
                warped = vec![
                    ("warped", tnvs::metrics::psnr(&full.rgb, &truth.rgb, mask)),
                    ("warped ½", tnvs::metrics::psnr(&half.rgb, &truth.rgb, mask)),
                    (
                        "warped truth",
                        tnvs::metrics::psnr(&ceiling.rgb, &truth.rgb, mask),
                    ),
                    ("matched %", 100.0 * full.matched),
                    ("truth matched %", 100.0 * ceiling.matched),
                ];
            }
            let (two, re_two) = match &predicted {
                Some(p) => (
                    Some(p.two_bounce(&cam, theta, &ob.env, ob.exposure)?),
                    Some(p.two_bounce(&cam, theta, &ob.relight, ob.exposure)?),
                ),
                None => (None, None),
            };
            let db = |x: &Option<Vec<f32>>, truth: &ViewLayers, m: Option<&[f32]>| {
                x.as_ref()
                    .map_or(f64::NAN, |x| tnvs::metrics::psnr(x, &truth.rgb, m))
            };
            let two_ssim = two
                .as_ref()
                .map_or(f64::NAN, |x| tnvs::metrics::ssim(x, &truth.rgb, w, h, mask));
            let prior_db = prior.as_ref().map_or(f64::NAN, |m| {
                tnvs::metrics::psnr(
                    &trace(m, &cam, &ob.env, &o.layer_traces[0], ob.exposure).rgb,
                    &truth.rgb,
                    mask,
                )
            });
            let mut row = vec![
                (
                    "unseen %",
                    unseen_percent(&ob.shape, &cam, &truth.normals.mask, &layers, &cam_l),
                ),
                ("prior", prior_db),
                ("layers", tnvs::metrics::psnr(&ours.rgb, &truth.rgb, mask)),
                ("copy", tnvs::metrics::psnr(&copy, &truth.rgb, mask)),
                ("carried", tnvs::metrics::psnr(&carried, &truth.rgb, mask)),
                (
                    "oracle",
                    tnvs::metrics::psnr(&truth.twobounce, &truth.rgb, mask),
                ),
                (
                    "relit layers",
                    tnvs::metrics::psnr(&re_ours.rgb, &re_truth.rgb, re_mask),
                ),
                (
                    "relit oracle",
                    tnvs::metrics::psnr(&re_truth.twobounce, &re_truth.rgb, re_mask),
                ),
                (
                    "SSIM layers",
                    tnvs::metrics::ssim(&ours.rgb, &truth.rgb, w, h, mask),
                ),
                (
                    "SSIM copy",
                    tnvs::metrics::ssim(&copy, &truth.rgb, w, h, mask),
                ),
                (
                    "SSIM oracle",
                    tnvs::metrics::ssim(&truth.twobounce, &truth.rgb, w, h, mask),
                ),
                (
                    "SSIM relit layers",
                    tnvs::metrics::ssim(&re_ours.rgb, &re_truth.rgb, w, h, re_mask),
                ),
                (
                    "SSIM relit oracle",
                    tnvs::metrics::ssim(&re_truth.twobounce, &re_truth.rgb, w, h, re_mask),
                ),
                ("bounces 2", db(&two, &truth, mask)),
                ("relit bounces 2", db(&re_two, &re_truth, re_mask)),
                ("SSIM bounces 2", two_ssim),
            ];
            line += &format!(
                " {theta:+}°: {:.1}/{:.1}/{:.1}",
                row[2].1, row[3].1, row[4].1
            );
            if let Some(&(_, db)) = warped.first() {
                line += &format!("/w{db:.1}");
            }
            row.extend(warped);
            if o.blend {
                for &(name, a) in &BLENDS {
                    let mixed: Vec<f32> = copy
                        .iter()
                        .zip(&ours.rgb)
                        .map(|(c, l)| a * c + (1.0 - a) * l)
                        .collect();
                    row.push((name, tnvs::metrics::psnr(&mixed, &truth.rgb, mask)));
                    if name == BLEND_SSIM.0 {
                        row.push((
                            BLEND_SSIM.1,
                            tnvs::metrics::ssim(&mixed, &truth.rgb, w, h, mask),
                        ));
                    }
                }
            }
            if let Some(p) = &predicted {
                row.extend(p.normal_errors(&truth, &cam, theta, &ob.env)?.cells());
            }
            by_family.entry(ob.family.clone()).or_default().add(&row);
            by_angle.entry(theta as i32).or_default().add(&row);
        }
        println!("{line}");
    }
    let cols: Vec<&str> = [
        "unseen %",
        "prior",
        "layers",
        "copy",
        "carried",
        "oracle",
        "relit layers",
        "relit oracle",
        "SSIM layers",
        "SSIM copy",
        "SSIM oracle",
        "SSIM relit layers",
        "SSIM relit oracle",
        "bounces 2",
        "relit bounces 2",
        "SSIM bounces 2",
        "warped",
        "warped ½",
        "warped truth",
        "matched %",
        "truth matched %",
        BLENDS[0].0,
        BLENDS[1].0,
        BLENDS[2].0,
        BLEND_SSIM.1,
    ]
    .into_iter()
    .filter(|c| o.prior || *c != "prior")
    .filter(|c| o.warp || !(c.starts_with("warped") || c.contains("matched")))
    .filter(|c| o.blend || !c.contains("blend"))
    .filter(|c| o.predicted.is_some() || !c.contains("bounces 2"))
    .filter(|_| !o.source_only)
    .collect();
    println!(
        "\nmasked PSNR (dB) and masked SSIM against full paths, |θ| ≥ 3°, {} objects, {}×{} at {} spp everywhere, {:.0} s",
        objects.len(),
        w,
        h,
        o.spp,
        t0.elapsed().as_secs_f64()
    );
    if let Some(m) = &o.predicted {
        println!(
            "layers: {} (\"layers\", \"source view\" columns); \"bounces 2\": S1 + S2 + the rendering layer of {}",
            match (o.truth_in_crop, o.hybrid) {
                (_, Some(part)) => format!("TRUE, peeled through the network's crop window, with the layered S1's {}", part.label()),
                (true, None) => "TRUE, peeled through the network's crop window".to_string(),
                (false, None) => "PREDICTED by the layered S1".to_string(),
            },
            m.as_ref().map_or("the embedded networks".to_string(), |d| d.display().to_string())
        );
    }
    println!(
        "tracer: {}; meshing {:.3} s per object; tracing the layers {:.3} s per view ({} views, machine's all cores)",
        if o.ldi { "layered depth image (research/src/ldi.rs)" } else { "mesh + BVH (src/layers/mesh.rs)" },
        build_s / objects.len().max(1) as f64,
        trace_s / traced.max(1) as f64,
        traced
    );
    println!("| family | n | source view | source, inside | prior N1 error ° | prior last-layer error ° | {} |", cols.join(" | "));
    println!("|---|---|---|---|---|---|{}", "---|".repeat(cols.len()));
    let mut all = Sums::default();
    let no_views = Sums::default();
    for f in &families {
        let Some(sf) = source.get(f) else { continue };
        // Empty (NaN cells) with --source-only.
        let s = by_family.get(f).unwrap_or(&no_views);
        let vals: Vec<String> = cols.iter().map(|c| cell(c, s.mean(c))).collect();
        println!(
            "| {f} | {} | {:.2} | {:.2} | {:.1} | {:.1} | {} |",
            sf.n,
            sf.mean("source"),
            sf.mean("source inside"),
            sf.mean("prior first"),
            sf.mean("prior last"),
            vals.join(" | ")
        );
    }
    for s in by_family.values() {
        all.n += s.n;
        for (k, v) in &s.values {
            *all.values.entry(k).or_default() += v;
        }
    }
    let vals: Vec<String> = cols.iter().map(|c| cell(c, all.mean(c))).collect();
    let src_n = source.values().map(|s| s.n).sum::<usize>() as f64;
    let src_all: f64 = source.values().map(|s| s.values["source"]).sum::<f64>() / src_n;
    let src_inside: f64 = source
        .values()
        .map(|s| s.values["source inside"])
        .sum::<f64>()
        / src_n;
    let mean_of = |k: &str| {
        source
            .values()
            .map(|s| s.values.get(k).copied().unwrap_or(f64::NAN))
            .sum::<f64>()
            / src_n
    };
    println!(
        "| all | {} | {src_all:.2} | {src_inside:.2} | {:.1} | {:.1} | {} |",
        src_n,
        mean_of("prior first"),
        mean_of("prior last"),
        vals.join(" | ")
    );
    if o.predicted.is_some() {
        println!("\n| family | layers N1 ° | layers N2 (traced) ° | S1 N1 ° | S1 N2 ° |");
        println!("|---|---|---|---|---|");
        for f in &families {
            let Some(sf) = source.get(f) else { continue };
            println!(
                "| {f} | {:.2} | {:.2} | {:.2} | {:.2} |",
                sf.mean("layers N1"),
                sf.mean("layers N2"),
                sf.mean("S1 N1"),
                sf.mean("S1 N2")
            );
        }
        println!(
            "| all | {:.2} | {:.2} | {:.2} | {:.2} |",
            mean_of("layers N1"),
            mean_of("layers N2"),
            mean_of("S1 N1"),
            mean_of("S1 N2")
        );
    }
    if o.fit {
        println!(
            "\n| family | source view before the fit | after | tilt γ (mean) | spacing s (mean) |"
        );
        println!("|---|---|---|---|---|");
        for f in &families {
            let Some(sf) = source.get(f) else { continue };
            println!(
                "| {f} | {:.2} | {:.2} | {:.2} | {:.2} |",
                sf.mean("source before fit"),
                sf.mean("source"),
                sf.mean("fit tilt"),
                sf.mean("fit spacing")
            );
        }
        println!(
            "| all | {:.2} | {src_all:.2} | {:.2} | {:.2} |",
            mean_of("source before fit"),
            mean_of("fit tilt"),
            mean_of("fit spacing")
        );
    }
    if o.source_only {
        return Ok(());
    }
    if o.predicted.is_some() {
        // Issue 14 item 7: at the new views, the layers seen from there against a per-angle S2.
        println!("\nAt the new views (|θ| ≥ 3°): N1 and N2 of the layers seen from there (traced) and of S2 (`--bounces 2`), mean ° over pixels both cover; share of the truth's object pixels covered");
        let view_cols = [
            "layers N1",
            "S2 N1",
            "layers N2",
            "S2 N2",
            "layers cover %",
            "S2 cover %",
        ];
        println!("| family | {} |", view_cols.join(" | "));
        println!("|---|{}", "---|".repeat(view_cols.len()));
        for f in &families {
            let Some(s) = by_family.get(f) else { continue };
            println!(
                "| {f} | {} |",
                view_cols
                    .iter()
                    .map(|c| cell(c, s.mean(c)))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
        }
        println!(
            "| all | {} |",
            view_cols
                .iter()
                .map(|c| cell(c, all.mean(c)))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        println!("| θ | {} |", view_cols.join(" | "));
        println!("|---|{}", "---|".repeat(view_cols.len()));
        for (theta, s) in &by_angle {
            println!(
                "| {theta:+}° | {} |",
                view_cols
                    .iter()
                    .map(|c| cell(c, s.mean(c)))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
        }
    }
    println!("\n| θ | {} |", cols.join(" | "));
    println!("|---|{}", "---|".repeat(cols.len()));
    for (theta, s) in &by_angle {
        let vals: Vec<String> = cols.iter().map(|c| cell(c, s.mean(c))).collect();
        println!("| {theta:+}° | {} |", vals.join(" | "));
    }
    println!("\n| layer tracing W:D:F:SPP:AA | source view | layers, |θ| ≥ 3° | relit layers | rays per object pixel | s per view |");
    println!("|---|---|---|---|---|---|");
    for (t, s) in o.layer_traces.iter().zip(&per_tracing) {
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.1} | {:.3} |",
            t.label(),
            s.mean("source"),
            s.mean("layers"),
            s.mean("relit"),
            s.mean("rays"),
            s.mean("seconds")
        );
    }
    Ok(())
}
