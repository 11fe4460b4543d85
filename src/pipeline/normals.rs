//! The "s2" stage of the paper's model ([`Bounces::Two`]): S1 once, the S2 encoder once, the
//! decoder per distinct angle or at key angles (`src/key_angles.rs`), the frames between blended;
//! every decoder call but the first on a helper thread, the decoded keys kept while the clip's
//! frames move along the orbit.

use super::*;
/// The S2 decoder's normals and coverage at one angle, shared by the frames that use them.
pub(super) type Decoded = (Arc<Vec<f32>>, Arc<Vec<f32>>);

/// Decoded key angles kept for the frames between them: the last few, as a clip's frames
/// move along the orbit.
pub(super) struct DecodedKeys(Vec<(f32, Decoded)>);

impl DecodedKeys {
    const KEPT: usize = 4;

    /// The decoder's normals and coverage at `angle`, decoded by `decode` unless kept.
    fn get(&mut self, angle: f32, decode: impl FnOnce() -> Result<Decoded>) -> Result<Decoded> {
        if let Some((_, d)) = self.0.iter().find(|k| k.0 == angle) {
            return Ok(d.clone());
        }
        let d = decode()?;
        if self.0.len() == Self::KEPT {
            self.0.remove(0);
        }
        self.0.push((angle, d.clone()));
        Ok(d)
    }
}

/// The angles whose decoded normals a frame at `theta` (not the source view) is made from:
/// its own, or the two keys around it, in the order [`normals_stage`] asks for them.
pub(super) fn frame_keys(step: Option<KeyStep>, theta: f32) -> Vec<f32> {
    match step.map(|s| s.source(theta)) {
        None | Some(KeySource::Exact) => vec![theta],
        Some(KeySource::Between { a, b, .. }) => vec![a, b],
    }
}

/// The S2 decoder calls of a clip, in the order [`normals_stage`] makes them: the same walk
/// over the frames and the same [`DecodedKeys`] rule, so that the calls can be made ahead,
/// on two threads ([`DecoderCalls`]).
pub(super) fn decoder_calls(frames: &[FramePlan], step: Option<KeyStep>) -> Vec<f32> {
    let mut kept = DecodedKeys(Vec::new());
    let mut calls = Vec::new();
    let mut last = None;
    for plan in frames {
        if last.replace(plan.angle) == Some(plan.angle) || plan.angle == 0.0 {
            continue;
        }
        for angle in frame_keys(step, plan.angle) {
            let _ = kept.get(angle, || {
                calls.push(angle);
                Ok((Arc::default(), Arc::default()))
            });
        }
    }
    calls
}

/// A clip's decoder calls ([`decoder_calls`]) made as they are asked for: the even-numbered
/// ones on the asking thread, the odd-numbered ones by a helper thread that runs ahead of it
/// (`helper`, in order; none where it could not start). Decoder calls are independent given
/// the encoder's features, and the stage was the clip's critical path while the second core
/// waited for frames (`benches/README.md`, "Speed").
pub(super) struct DecoderCalls<'a> {
    calls: &'a [f32],
    next: usize,
    helper: Option<Receiver<Result<Decoded>>>,
    decode: &'a (dyn Fn(f32) -> Result<Decoded> + Sync),
}

impl DecoderCalls<'_> {
    /// The next call's result, which must be at `angle`.
    fn next(&mut self, angle: f32) -> Result<Decoded> {
        let i = self.next;
        self.next += 1;
        if self.calls.get(i) != Some(&angle) {
            return Err(anyhow!(
                "internal: S2 decoder call {i} asked at {angle}°, planned at {:?}°",
                self.calls.get(i)
            ));
        }
        match &self.helper {
            Some(rx) if i % 2 == 1 => rx
                .recv()
                .map_err(|_| anyhow!("the S2 decoder's helper thread stopped"))?,
            _ => (self.decode)(angle),
        }
    }
}

/// The "s2" stage of a [`Bounces::Two`] clip: S1 once, the S2 encoder once (only if a frame
/// leaves the source view), the S2 decoder per distinct angle — or, with
/// [`ClipConfig::s2_step`], at the key angles around each frame, blended
/// (`src/key_angles.rs`) — with every other decoder call on a helper thread; the source view
/// takes S1's normals and the photo's mask. Stops quietly when the renderer has gone.
pub(super) fn normals_stage(
    nets: &Networks,
    cfg: &ClipConfig,
    crop: &Crop,
    tx: Sender<CropFrame>,
) -> Result<S2Times> {
    let mut times = S2Times::default();
    let t = Instant::now();
    fault::check(Stage::S1, 0)?;
    let n_src = Arc::new(nets.s1(crop.image, crop.mask).context("S1")?);
    let src_mask = Arc::new(crop.mask.to_vec());
    times.s1 = t.elapsed();
    let angles: Vec<f32> = cfg.frames.iter().map(|f| f.angle).collect();
    let step = cfg.s2_step.filter(|s| s.saves_calls(&angles));
    let calls = decoder_calls(&cfg.frames, step);
    let t = Instant::now();
    let features = if calls.is_empty() {
        None
    } else {
        Some(nets.s2_encode(&n_src, crop.mask).context("S2 encoder")?)
    };
    times.s2 += t.elapsed();
    let decode = |angle: f32| -> Result<Decoded> {
        let f = features.as_ref().ok_or_else(|| {
            anyhow!("internal: an S2 decoder call without the encoder's features")
        })?;
        let (n, m) = nets
            .s2_decode(f, angle)
            .with_context(|| format!("S2 decoder at {angle}°"))?;
        Ok((Arc::new(n), Arc::new(m)))
    };
    std::thread::scope(|s| {
        let two_cores = std::thread::available_parallelism().is_ok_and(|n| n.get() > 1);
        let helper = (two_cores && calls.len() > 1)
            .then(|| {
                let (htx, hrx) = bounded::<Result<Decoded>>(1);
                let (calls, decode) = (&calls, &decode);
                let run = move || {
                    for &angle in calls.iter().skip(1).step_by(2) {
                        let r = decode(angle);
                        let failed = r.is_err();
                        if htx.send(r).is_err() || failed {
                            break; // the stage has stopped, or has this error to report
                        }
                    }
                };
                // Where the thread cannot start, this one makes every call.
                std::thread::Builder::new()
                    .name("s2-decoder".into())
                    .spawn_scoped(s, run)
                    .ok()
                    .map(|_| hrx)
            })
            .flatten();
        let mut made = DecoderCalls {
            calls: &calls,
            next: 0,
            helper,
            decode: &decode,
        };
        let mut keys = DecodedKeys(Vec::new());
        let mut last: Option<CropFrame> = None;
        for (k, plan) in cfg.frames.iter().enumerate() {
            fault::check(Stage::S2, k)?;
            let frame = match &last {
                // An IoR sweep or a relighting sequence repeats the angle: reuse its normals.
                Some(f) if f.plan.angle == plan.angle => CropFrame {
                    plan: *plan,
                    ..f.clone()
                },
                _ if plan.angle == 0.0 => CropFrame {
                    plan: *plan,
                    normals: n_src.clone(),
                    mask: src_mask.clone(),
                    source: true,
                    residual: None,
                    mesh: None,
                    table: None,
                },
                _ => {
                    let t = Instant::now();
                    let mut get = |angle: f32| keys.get(angle, || made.next(angle));
                    let (n, m) = match step.map(|s| s.source(plan.angle)) {
                        None | Some(KeySource::Exact) => get(plan.angle)?,
                        Some(KeySource::Between { a, b, w }) => {
                            let (na, ma) = get(a)?;
                            let (nb, mb) = get(b)?;
                            let (n, m) = key_angles::blend(&na, &ma, &nb, &mb, w);
                            (Arc::new(n), Arc::new(m))
                        }
                    };
                    times.s2 += t.elapsed();
                    CropFrame {
                        plan: *plan,
                        normals: n,
                        mask: m,
                        source: false,
                        residual: None,
                        mesh: None,
                        table: None,
                    }
                }
            };
            last = Some(frame.clone());
            if tx.send(frame).is_err() {
                break; // the renderer stopped; its error (or the encoder's) is the one to report
            }
        }
        // Dropping `made` here closes the helper's channel, so it stops if it is still ahead.
        Ok(times)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plans(angles: &[f32]) -> Vec<FramePlan> {
        angles
            .iter()
            .map(|&angle| FramePlan {
                angle,
                ior: crate::quantity::Ior::new(1.5).unwrap(),
                env: 0,
            })
            .collect()
    }

    #[test]
    fn the_decoder_calls_are_the_keys_in_the_order_first_needed() {
        let step = KeyStep::new(2.0, "key step").unwrap();
        let clip: Vec<f32> = (-9..=9).map(|a| a as f32).collect();
        // The odd degrees are keys; the even ones blend the keys either side; 0° is S1's.
        let odd: Vec<f32> = (-9..=9).filter(|a| a % 2 != 0).map(|a| a as f32).collect();
        assert_eq!(decoder_calls(&plans(&clip), step), odd);
        // Without keys: every angle but the source's, once.
        let own: Vec<f32> = clip.iter().copied().filter(|&a| a != 0.0).collect();
        assert_eq!(decoder_calls(&plans(&clip), None), own);
        // A repeated angle (an IoR sweep) is one call; the source view none.
        assert_eq!(decoder_calls(&plans(&[4.0, 4.0, 4.0]), None), vec![4.0]);
        assert!(decoder_calls(&plans(&[0.0, 0.0]), step).is_empty());
    }

    #[test]
    fn a_key_decoded_again_after_it_left_the_kept_ones_is_called_again() {
        let step = KeyStep::new(2.0, "key step").unwrap();
        // Out to 9° and back: the keys near 0° were dropped on the way out.
        let angles: Vec<f32> = (1..=9).chain((1..9).rev()).map(|a| a as f32).collect();
        let calls = decoder_calls(&plans(&angles), step);
        assert_eq!(&calls[..5], &[1.0, 3.0, 5.0, 7.0, 9.0]);
        // Back at 2°, 1° is decoded again, which drops 3° (the oldest kept) just before it is
        // asked for too.
        assert_eq!(&calls[5..], &[1.0, 3.0]);
    }
}
