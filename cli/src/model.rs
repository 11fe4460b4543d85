//! `--model`: which scene model a clip renders, and — for `auto`, the default — the choice
//! made from the photo and the request, with its reasons (printed on stderr, and in `--json`
//! as `"model"`).
//!
//! `auto` fits a solid of revolution to the photo (`tnvs::revolution`) and takes it where the
//! mask is a solid of revolution's outline and the fit holds against the photo (in the
//! photo's own map its frames are then the photo changed as the fit says, measured above copy
//! on every glass of the test split). Otherwise it takes the model measured best for the
//! request (`docs/revolution.md`, "Choosing a model"): copy (the photo's object over each
//! view's background) when the clip stays in the photo's environment, the layered model when
//! it relights or sweeps the IoR.

use crate::flags::ModelArg;
use std::sync::Arc;
use tnvs::envmap::EnvMap;
use tnvs::pipeline::Bounces;
use tnvs::quantity::{Exposure, Ior};
use tnvs::revolution::{Fit, Inside, Photo, Solid};
use tnvs::scene::Scene;

/// What was chosen, and why.
#[derive(Debug, Clone)]
pub struct Choice {
    pub bounces: Bounces,
    /// The fitted solid ([`Bounces::Revolution`]).
    pub solid: Option<Arc<Solid>>,
    /// Why, in a sentence.
    pub reason: String,
    /// What the revolution fit measured, where it ran.
    pub fit: Option<Fit>,
    /// Why the revolution model was not taken, where it was tried and refused.
    pub refused: Option<String>,
}

impl Choice {
    pub fn name(&self) -> &'static str {
        match self.bounces {
            Bounces::Two => "paper",
            Bounces::All => "photo",
            Bounces::Layers => "layers",
            Bounces::Revolution => "revolution",
            Bounces::Copy => "copy",
        }
    }

    /// Whether the model runs networks (trained with the camera level, at elevation 0).
    pub fn uses_networks(&self) -> bool {
        matches!(self.bounces, Bounces::Two | Bounces::All | Bounces::Layers)
    }

    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::json!({ "name": self.name(), "reason": self.reason });
        if let Some(r) = &self.refused {
            v["revolution_refused"] = r.clone().into();
        }
        if let Some(f) = &self.fit {
            v["mirror_iou"] = f.silhouette.mirror_iou.into();
            v["outline_error_px"] = f.outline_error_px.into();
            v["silhouette_iou"] = f.silhouette_iou.into();
            if let Some(db) = f.psnr_db() {
                v["fit_psnr_db"] = db.into();
            }
            v["inside"] = inside_json(&f.solid.inside);
            let p = &f.solid.profile;
            v["axis"] = serde_json::json!([p.axis.x, p.axis.y]);
            v["height"] = p.height().into();
            v["max_radius"] = p.max_radius().into();
        }
        v
    }
}

fn inside_json(i: &Inside) -> serde_json::Value {
    match *i {
        Inside::Solid => serde_json::json!({ "kind": "solid" }),
        Inside::Hollow { wall, floor } => {
            serde_json::json!({ "kind": "hollow", "wall": wall, "floor": floor })
        }
        Inside::Ring { centre } => serde_json::json!({ "kind": "ring", "centre": centre }),
    }
}

/// One line on the inside, for stderr.
pub fn inside_text(i: &Inside) -> String {
    match *i {
        Inside::Solid => "solid".into(),
        Inside::Hollow { wall, floor } => format!("hollow, wall {wall:.3}, floor {floor:.3}"),
        Inside::Ring { centre } => format!("ring about radius {centre:.3}"),
    }
}

/// The request as the choice needs it.
pub struct Request<'a> {
    pub model: ModelArg,
    pub scene: &'a Scene,
    /// The map the photo was taken in, with the exposure that matches it, when `--env` gave one.
    pub photo_env: Option<(&'a EnvMap, Exposure)>,
    pub fov: f32,
    pub ior: Ior,
    /// Several IoRs or several maps: the photo's own light cannot show them.
    pub sweep: bool,
    /// The clip's view angles, degrees.
    pub angles: &'a [f32],
    pub threads: usize,
}

/// Chooses the model. `revolution` forced on a photo it does not fit is an error naming why.
pub fn choose(r: &Request) -> anyhow::Result<Choice> {
    if let Some(bounces) = r.model.fixed() {
        return Ok(Choice {
            bounces,
            solid: None,
            reason: "chosen with --model or --bounces".into(),
            fit: None,
            refused: None,
        });
    }
    let camera = r.scene.camera(r.fov)?;
    let photo = Photo {
        rgb: &r.scene.rgb,
        mask: &r.scene.mask,
        camera: &camera,
    };
    // A mask that is not mirror-symmetric is no solid of revolution's: auto spares the fit
    // (the inside's render-and-compare costs most of a second); a forced one still runs it.
    if r.model == ModelArg::Auto {
        let why = match tnvs::revolution::Silhouette::find(photo.mask, &camera) {
            Ok(sil) => tnvs::revolution::symmetric(&sil).err(),
            Err(refusal) => Some(refusal.to_string()),
        };
        if let Some(why) = why {
            return Ok(fallback(r, why, None));
        }
    }
    let fitted = tnvs::revolution::fit(&photo, r.photo_env, r.ior, r.threads);
    let (fit, why) = match fitted {
        Ok(f) => match f.holds() {
            Ok(()) => {
                let mut reason = format!(
                    "the mask is a solid of revolution's outline (mirror IoU {:.4})",
                    f.silhouette.mirror_iou
                );
                match f.psnr_db() {
                    Some(db) => {
                        reason.push_str(&format!(" and the fitted glass ({}) is {db:.1} dB from the photo in its map", inside_text(&f.solid.inside)));
                    }
                    None => reason.push_str(&format!(
                        "; no --env, so the inside could not be compared against the photo: the typical vessel taken ({})",
                        inside_text(&f.solid.inside)
                    )),
                }
                let solid = Some(Arc::new(f.solid.clone()));
                return Ok(Choice {
                    bounces: Bounces::Revolution,
                    solid,
                    reason,
                    fit: Some(f),
                    refused: None,
                });
            }
            Err(why) if r.model == ModelArg::Revolution => {
                // Forced: the fit exists, it only does not hold; the user asked for it.
                let reason = format!("--model revolution, although {why}");
                return Ok(Choice {
                    bounces: Bounces::Revolution,
                    solid: Some(Arc::new(f.solid.clone())),
                    reason,
                    fit: Some(f),
                    refused: None,
                });
            }
            Err(why) => (Some(f), why),
        },
        Err(refusal) => (None, refusal.to_string()),
    };
    if r.model == ModelArg::Revolution {
        anyhow::bail!("--model revolution: {why}; expected the photo of an upright solid of revolution (a glass, a bottle, a vase), or another --model");
    }
    Ok(fallback(r, why, fit))
}

/// The model measured best for the request without the revolution model, which was not
/// taken because `why`.
fn fallback(r: &Request, why: String, fit: Option<Fit>) -> Choice {
    let (bounces, reason) = if r.sweep {
        (Bounces::Layers, "an IoR sweep or a relighting sequence needs a model that renders in any light: the layered model".to_string())
    } else {
        (Bounces::Copy, "the photo's object over each view's background: the measured best where no solid of revolution fits".to_string())
    };
    Choice {
        bounces,
        solid: None,
        reason,
        fit,
        refused: Some(why),
    }
}
