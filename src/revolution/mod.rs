//! The revolution scene model (issue "Glassware exactly"): glassware — glasses, tumblers,
//! bottles, jars, vases — is an upright solid of revolution, so its silhouette fixes its
//! outside, the photo decides the few numbers inside, and one trace serves every orbit angle.
//!
//! - [`silhouette`]: the mask's checks and its mirror plane (recognition's first half);
//! - `profile`: the outer profile r(y) from the outline under perspective;
//! - [`elevation`]: the photo camera's height over the glass, from its rim and base ellipses;
//! - [`solid`]: profile + inside as a closed cross-section, intersected in closed form, and
//!   meshed for export;
//! - [`inside`]: solid, hollow or ring, with its thicknesses, by render-and-compare against the
//!   photo in its own map (recognition's second half: the fit must hold);
//! - [`lookup`]: each pixel's path tree traced once, its exits kept; a frame at any angle is
//!   environment lookups;
//! - `from_photo`: in the photo's own map, a frame is the photo changed as the fit says it
//!   changes.
//!
//! [`fit`] runs the first four; the clip (`crate::pipeline`, `Bounces::Revolution`) the lookups.

pub mod elevation;
pub mod from_photo;
pub mod inside;
pub mod lookup;
pub(crate) mod profile;
pub mod silhouette;
pub mod solid;

use crate::camera::{Camera, ORBIT_RADIUS};
use crate::envmap::EnvMap;
use crate::quantity::{Exposure, Ior};
pub(crate) use inside::Scored;
use profile::{Binning, Smoothing};
pub use silhouette::{Refusal, Silhouette};
pub use solid::{Inside, Profile, Solid};

/// A mask is a solid of revolution's outline only with a mirror IoU at least this, and a
/// fitted solid whose own silhouette (rim and base ellipses included) has at least
/// [`MIN_SILHOUETTE_IOU`] with it (`docs/revolution.md`, "Recognition": both chosen on the test
/// split, where the glassware and tori reach 0.991–0.998 and 0.977–0.998, the rounded boxes —
/// as mirror-symmetric as any glass — 0.997 but only 0.967–0.970, their straight top and
/// bottom edges no rim's ellipse).
pub(crate) const MIN_MIRROR_IOU: f64 = 0.985;
pub(crate) const MIN_SILHOUETTE_IOU: f64 = 0.975;
/// `auto` takes the model only where the fitted solid, traced in the photo's map, comes this
/// close to the photo (masked PSNR, dB): further off, the solid is no model of the object.
/// Copy is not weighed: in the photo's own map the frames are the photo changed as the fit
/// says (`from_photo`), which measured above copy on every glass and torus of the test split
/// (`docs/revolution.md`, "Choosing a model").
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const MIN_FIT_PSNR_DB: f64 = 15.0;
/// The inside taken when there is no map to compare in: the test split's typical vessel,
/// as fractions of the widest radius and of the height.
pub(crate) const TYPICAL_WALL: f32 = 0.085;
pub(crate) const TYPICAL_FLOOR: f32 = 0.12;

/// Whether the mask is mirror-symmetric enough for a solid of revolution (the first half of
/// [`Fit::recognised`], before any fit); `Err` says why not.
pub fn symmetric(s: &Silhouette) -> Result<(), String> {
    let iou = s.mirror_iou;
    if iou < MIN_MIRROR_IOU {
        return Err(format!("the mask's mirror IoU is {iou:.4}, under the {MIN_MIRROR_IOU} of a solid of revolution"));
    }
    Ok(())
}

/// The photo as the fit reads it.
pub struct Photo<'a> {
    /// Linear RGB, interleaved, `camera`'s size.
    pub rgb: &'a [f32],
    /// Coverage, one per pixel.
    pub mask: &'a [f32],
    /// The photo's camera: the source view (level, on the orbit).
    pub camera: &'a Camera,
}

/// The fitted solid, with what the fit measured.
#[derive(Debug, Clone)]
pub struct Fit {
    pub silhouette: Silhouette,
    pub solid: Solid,
    /// Mean distance of the fitted solid's outline from the mask's, pixels.
    pub outline_error_px: f64,
    /// IoU of the fitted solid's silhouette with the mask, rim and base included.
    pub silhouette_iou: f64,
    /// Every inside tried against the photo, best first, each on the locally smoothed profile —
    /// except the first, whose score is the chosen solid's, on whichever profile won
    /// (`None`: no map to compare in, so `TYPICAL_WALL` and `TYPICAL_FLOOR` were taken).
    pub(crate) candidates: Option<Vec<Scored>>,
}

impl Fit {
    /// The render-and-compare PSNR of the chosen inside.
    pub fn psnr_db(&self) -> Option<f64> {
        self.candidates
            .as_ref()
            .and_then(|c| c.first())
            .map(|s| s.psnr_db)
    }

    /// Whether the mask is a solid of revolution's outline: symmetric, and matched by the fitted
    /// solid's silhouette; `Err` says why not.
    pub fn recognised(&self) -> Result<(), String> {
        symmetric(&self.silhouette)?;
        let sil = self.silhouette_iou;
        if sil < MIN_SILHOUETTE_IOU {
            return Err(format!(
                "the fitted solid's silhouette matches the mask to IoU {sil:.4}, under {MIN_SILHOUETTE_IOU}: its top or bottom is no rim's or base's ellipse"
            ));
        }
        Ok(())
    }

    /// Whether the model holds for `auto`: recognised, and (where it could be tried) the fit
    /// close enough to the photo; `Err` says why not.
    pub fn holds(&self) -> Result<(), String> {
        self.recognised()?;
        match self.psnr_db() {
            Some(db) if db < MIN_FIT_PSNR_DB => {
                Err(format!("the fitted solid traced in the map is {db:.1} dB from the photo, under the {MIN_FIT_PSNR_DB} dB of a model of it"))
            }
            _ => Ok(()),
        }
    }
}

/// Fits a solid of revolution to the photo: its outline, its profile and — with `env`, the
/// photo's own map (exposure applied as `exposure`) — its inside by render-and-compare.
pub fn fit(
    photo: &Photo,
    env: Option<(&EnvMap, Exposure)>,
    ior: Ior,
    threads: usize,
) -> Result<Fit, Refusal> {
    let silhouette = Silhouette::find(photo.mask, photo.camera)?;
    // The outline read where its samples lie (`Binning::Placed`); its bins' means as their
    // centres' is the fallback where no such profile's silhouette matches the mask.
    let local = profile::fit_profile(&silhouette, photo.camera, Smoothing::Local, Binning::Placed);
    let by_means =
        || profile::fit_profile(&silhouette, photo.camera, Smoothing::Local, Binning::Means);
    let (profile, inside, candidates, silhouette_iou) = match env {
        Some((env, exposure)) => {
            let target = inside::Target {
                camera: photo.camera,
                photo: photo.rgb,
                mask: photo.mask,
                env,
                exposure: exposure.get(),
                ior: ior.get(),
                threads,
            };
            // The inside's grid on the first profile, its best a provisional inside for the
            // profiles to be compared with; the refinement runs once, on the profile chosen.
            let grid = target.grid(&local);
            let provisional = grid[0].inside;
            // The same outline smoothed into straight pieces between sharp kinks (as the
            // filter leaves them, and each piece fitted again), with the provisional inside:
            // the photo decides which profile it is, among those whose silhouette matches.
            let pixel = (ORBIT_RADIUS * photo.camera.pixel_footprint_rad()) as f64;
            let lambda_px = profile::KINK_PENALTY_PX;
            let score = |p: &Profile| {
                target.score_one(&Solid {
                    profile: p.clone(),
                    inside: provisional,
                })
            };
            let first_db = score(&local);
            let mut scored = vec![(local, first_db)];
            for how in [
                Smoothing::Kinks { lambda_px, pixel },
                Smoothing::Pieces { lambda_px, pixel },
            ] {
                let other = profile::fit_profile(&silhouette, photo.camera, how, Binning::Placed);
                let db = score(&other);
                scored.push((other, db));
            }
            let (profile, iou) = best_matching(scored, photo.mask, photo.camera, by_means);
            let c = target.refine(&profile, &grid);
            (profile, c[0].inside, Some(c), iou)
        }
        None => {
            let (local, iou) =
                best_matching(vec![(local, 0.0)], photo.mask, photo.camera, by_means);
            let inside = Inside::Hollow {
                wall: TYPICAL_WALL * local.max_radius(),
                floor: TYPICAL_FLOOR * local.height(),
            };
            (local, inside, None, iou)
        }
    };
    let outline_error_px = profile::outline_error_px(&profile, &silhouette, photo.camera);
    Ok(Fit {
        silhouette,
        solid: Solid { profile, inside },
        outline_error_px,
        silhouette_iou,
        candidates,
    })
}

/// Of `scored` profiles, the best scored whose silhouette IoU with `mask` reaches
/// [`MIN_SILHOUETTE_IOU`], with its IoU. Where none does, `fallback` (the bins' means, which a
/// stemmed glass's foot can need), unless one of them matches better still: chosen by its
/// silhouette alone, it is not scored. The IoU (a ray a pixel over the mask's box) is taken
/// best scored first, only as far as needed.
fn best_matching(
    mut scored: Vec<(Profile, f64)>,
    mask: &[f32],
    camera: &Camera,
    fallback: impl FnOnce() -> Profile,
) -> (Profile, f64) {
    scored.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut tried = Vec::with_capacity(scored.len() + 1);
    for (p, _) in scored {
        let iou = profile::silhouette_iou(&p, mask, camera);
        if iou >= MIN_SILHOUETTE_IOU {
            return (p, iou);
        }
        tried.push((p, iou));
    }
    let p = fallback();
    let iou = profile::silhouette_iou(&p, mask, camera);
    tried.push((p, iou));
    // The best matched; the fallback (last: `max_by` keeps the last of equals) where it ties.
    let best = (0..tried.len())
        .max_by(|&a, &b| tried[a].1.total_cmp(&tried[b].1))
        .expect("the fallback was tried");
    tried.swap_remove(best)
}

/// `f` over `items` on `threads` threads (0: every core), in order. Under 64 items it runs on
/// the calling thread: the per-pixel work this serves is too cheap to pay for threads.
pub(crate) fn par_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    par_map_from(items, threads, 64, f)
}

/// [`par_map`] for items each worth a thread: in parallel from `parallel_from` items on. Workers
/// take chunks of about an eighth of their share as they free up, so uneven items balance.
pub(crate) fn par_map_from<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    parallel_from: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    if threads <= 1 || items.len() < parallel_from.max(2) {
        return items.iter().map(f).collect();
    }
    let chunk = items.len().div_ceil(threads * 8);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut parts: Vec<(usize, Vec<R>)> = std::thread::scope(|s| {
        let work = || {
            let mut mine = Vec::new();
            loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if k * chunk >= items.len() {
                    break mine;
                }
                let part: Vec<R> = items[k * chunk..((k + 1) * chunk).min(items.len())]
                    .iter()
                    .map(&f)
                    .collect();
                mine.push((k, part));
            }
        };
        let helpers: Vec<_> = (1..threads).map(|_| s.spawn(work)).collect();
        let mut all = work();
        for h in helpers {
            all.extend(h.join().expect("a revolution worker panicked"));
        }
        all
    });
    parts.sort_by_key(|p| p.0);
    parts.into_iter().flat_map(|p| p.1).collect()
}
