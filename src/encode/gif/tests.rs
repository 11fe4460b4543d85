//! Tests of `src/encode/gif.rs`.

use super::*;

#[test]
fn delays_keep_the_average_rate() {
    let d: Vec<u16> = (0..6).map(|i| delay_cs(i, 30.0)).collect();
    assert_eq!(d.iter().map(|&x| x as u32).sum::<u32>(), 20);
    assert!(d.iter().all(|&x| x == 3 || x == 4), "{d:?}");
    assert!((0..10).all(|i| delay_cs(i, 10.0) == 10));
    assert_eq!(delay_cs(0, 100.0), 2);
}

#[test]
fn few_colours_are_kept_exactly() {
    let mut h = Histogram::new();
    let rgb = [255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 0, 0];
    h.add(&rgb);
    let mut p = Palette::for_clip(&h);
    // In the order of their histogram cells.
    assert_eq!(p.rgb(), vec![0, 0, 255, 0, 255, 0, 255, 0, 0]);
    let mut idx = Vec::new();
    p.indices_into(&rgb, &mut idx);
    assert_eq!(idx, vec![2, 1, 0, 2]);
}

#[test]
fn frames_encoded_on_threads_equal_frames_encoded_in_turn() {
    // Colourful frames (more than 256 colours: a quantised palette and dithering).
    let (w, h) = (40, 30);
    let frames: Vec<Vec<u8>> = (0..5u32)
        .map(|f| {
            (0..w * h)
                .flat_map(|i| {
                    [
                        (i * 7 + f * 31) as u8,
                        (i / 3 + f * 5) as u8,
                        (i * i + f) as u8,
                    ]
                })
                .collect()
        })
        .collect();
    let mut hist = Histogram::new();
    frames.iter().for_each(|f| hist.add(f));
    let mut one = Palette::for_clip(&hist);
    assert!(matches!(one, Palette::Quantized(_)));
    let in_turn: Vec<Vec<u8>> = frames
        .iter()
        .map(|f| encode_frame(&mut one, f, w as usize, h as usize))
        .collect();
    let mut workers = vec![Palette::for_clip(&hist); 3];
    let mut threaded = Vec::new();
    let feed = |send: &mut dyn FnMut(Vec<u8>) -> Result<()>| {
        frames.iter().try_for_each(|f| send(f.clone()))
    };
    let written = encode_on_threads(&mut workers, w as usize, h as usize, feed, |k, lzw| {
        assert_eq!(k, threaded.len(), "in order");
        threaded.push(lzw);
        Ok(())
    })
    .unwrap();
    assert_eq!(written, frames.len());
    assert_eq!(threaded, in_turn);
}

#[test]
fn an_error_on_any_side_stops_the_encoding_threads() {
    let frames: Vec<Vec<u8>> = (0..9u8).map(|f| vec![f; 3 * 8 * 4]).collect();
    let mut hist = Histogram::new();
    frames.iter().for_each(|f| hist.add(f));
    let mut workers = vec![Palette::for_clip(&hist); 2];
    // The writer fails at frame 3: the feeder and the workers stop (no hang), the error is its.
    let feed = |send: &mut dyn FnMut(Vec<u8>) -> Result<()>| {
        frames.iter().try_for_each(|f| send(f.clone()))
    };
    let e = encode_on_threads(&mut workers, 8, 4, feed, |k, _| {
        if k == 3 {
            Err(anyhow!("disk full"))
        } else {
            Ok(())
        }
    })
    .unwrap_err();
    assert_eq!(e.to_string(), "disk full");
    // The feeder fails after two frames: those two are written, then its error.
    let mut written = 0;
    let feed = |send: &mut dyn FnMut(Vec<u8>) -> Result<()>| {
        send(frames[0].clone())?;
        send(frames[1].clone())?;
        Err(anyhow!("spool is short"))
    };
    let e = encode_on_threads(&mut workers, 8, 4, feed, |_, _| {
        written += 1;
        Ok(())
    })
    .unwrap_err();
    assert_eq!((e.to_string(), written), ("spool is short".to_string(), 2));
}

#[test]
fn many_colours_are_approximated_closely() {
    let mut h = Histogram::new();
    let rgb: Vec<u8> = (0..64 * 64)
        .flat_map(|i| [(i % 64 * 4) as u8, (i / 64 * 4) as u8, 128])
        .collect();
    h.add(&rgb);
    let mut p = Palette::for_clip(&h);
    let pal = p.rgb();
    let mut idx = Vec::new();
    p.indices_into(&rgb, &mut idx);
    let errs: Vec<i32> = rgb
        .chunks_exact(3)
        .zip(&idx)
        .map(|(c, &k)| {
            (0..3)
                .map(|j| (c[j] as i32 - pal[3 * k as usize + j] as i32).abs())
                .max()
                .unwrap()
        })
        .collect();
    let worst = *errs.iter().max().unwrap();
    let mean = errs.iter().sum::<i32>() as f64 / errs.len() as f64;
    // 4096 colours in 256 entries: a perfect 16×16 grid would be off by up to 8.
    assert!(
        worst <= 20 && mean <= 7.0,
        "worst channel error {worst}, mean {mean}"
    );
}

#[test]
fn dithering_keeps_the_local_mean_of_a_gradient() {
    let (w, h) = (256, 32);
    // A slow ramp in red over more levels than a sparse palette can hold flat.
    let rgb: Vec<u8> = (0..w * h).flat_map(|i| [(i % w) as u8, 60, 90]).collect();
    let mut h = Histogram::new();
    h.add(&rgb);
    let many: Vec<u8> = (0..64 * 64)
        .flat_map(|i| [(i % 64 * 4) as u8, (i / 64 * 4) as u8, 200])
        .collect();
    h.add(&many); // more than 256 colours: quantized
    let mut p = Palette::for_clip(&h);
    let pal = p.rgb();
    let (mut plain, mut dith) = (Vec::new(), Vec::new());
    p.indices_into(&rgb, &mut plain);
    p.dithered_indices_into(&rgb, w, &mut dith);
    // Mean red over 16×16 blocks against the original's.
    let block_err = |idx: &[u8]| {
        let mut worst: f64 = 0.0;
        for bx in (0..w).step_by(16) {
            let (mut got, mut want) = (0.0, 0.0);
            for y in 0..16 {
                for x in bx..bx + 16 {
                    got += pal[3 * idx[y * w + x] as usize] as f64;
                    want += rgb[3 * (y * w + x)] as f64;
                }
            }
            worst = worst.max((got - want).abs() / 256.0);
        }
        worst
    };
    let (e_plain, e_dith) = (block_err(&plain), block_err(&dith));
    assert!(
        e_dith < 1.5 && e_dith <= e_plain,
        "dithered {e_dith}, plain {e_plain}"
    );
}
