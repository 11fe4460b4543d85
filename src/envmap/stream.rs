//! Reading an OpenEXR environment map at the mip level the output reads, without holding
//! the full-resolution map: a 16000×8000 map is 2 GB of texels, while a 480×360 clip reads a
//! level 4–8 times smaller each way. The file's rows are decoded block by block and pass
//! through a cascade of row halvers, one pending row per level, so memory is the reduced
//! map plus a few rows (and the blocks in flight).
//!
//! The result is the map [`EnvMap::build`] would make, with its finer levels dropped, to the
//! bit: the same sanitising ([`Survey`] over every texel first — which is why the file is
//! decoded twice — then [`Sanitiser`]), and the same 2×2 filter ([`halve_rows`]) in the same
//! order. `load_for_footprint` in `load.rs` decides when this pays.
//!
//! The survey, the sanitiser and the cascade ([`reduce_rows`]) take rows from any source:
//! Radiance `.hdr` and PNG maps come through them too, row by row (`rows.rs`).

use super::{halve_rows, EnvLevel, EnvMap, Sanitized, Survey};
use anyhow::{bail, ensure, Context, Result};
use exr::block::reader::ChunksReader;
use exr::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Where R, G and B (or Y) are in the one part that holds them.
struct Layout {
    /// The part (header) that holds the colour channels.
    part: usize,
    width: usize,
    height: usize,
    /// Channel index in the part's list → colour slot 0..3 (Y fills all three).
    slots: Vec<Option<Vec<usize>>>,
    /// Samples a row needs before it is complete.
    per_row: usize,
}

/// The layout of a plain RGB (or Y) image in `path`, or `None` when the file is arranged in
/// a way only the whole-file reader handles (several parts with colour, a layer name,
/// subsampled or deep channels): the caller then reads it whole.
fn layout(meta: &exr::meta::MetaData) -> Option<Layout> {
    let mut found = None;
    for (i, h) in meta.headers.iter().enumerate() {
        let names: Vec<String> = h.channels.list.iter().map(|c| c.name.to_string()).collect();
        let has = |n: &str| names.iter().any(|c| c == n);
        if has("R") || has("G") || has("B") || has("Y") {
            if found.is_some() || h.own_attributes.layer_name.is_some() || h.deep {
                return None;
            }
            found = Some(i);
        }
    }
    let part = found?;
    let h = &meta.headers[part];
    if h.channels.list.iter().any(|c| c.sampling != Vec2(1, 1)) {
        return None;
    }
    let rgb = ["R", "G", "B"]
        .iter()
        .all(|n| h.channels.list.iter().any(|c| c.name.to_string() == *n));
    let slots: Vec<Option<Vec<usize>>> = h
        .channels
        .list
        .iter()
        .map(|c| match (c.name.to_string().as_str(), rgb) {
            ("R", true) => Some(vec![0]),
            ("G", true) => Some(vec![1]),
            ("B", true) => Some(vec![2]),
            ("Y", false) => Some(vec![0, 1, 2]),
            _ => None,
        })
        .collect();
    if slots.iter().all(Option::is_none) {
        return None;
    }
    let (width, height) = (h.layer_size.width(), h.layer_size.height());
    Some(Layout {
        part,
        width,
        height,
        slots,
        per_row: width * if rgb { 3 } else { 1 },
    })
}

/// Calls `each(row)` for every row of the image in order (interleaved RGB), decoding the
/// file block by block; a row is handed on as soon as it and those above it are complete.
fn for_each_row(
    path: &Path,
    lay: &Layout,
    each: &mut dyn FnMut(&[f32]) -> Result<()>,
) -> Result<()> {
    let file = std::io::BufReader::new(
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?,
    );
    let reader = exr::block::read(file, false)
        .with_context(|| format!("{}: not a readable OpenEXR file", path.display()))?;
    let reader = reader
        .filter_chunks(false, |_, tile, block| {
            block.layer == lay.part && tile.is_largest_resolution_level()
        })
        .with_context(|| format!("{}: could not read the OpenEXR block table", path.display()))?;
    // Rows in progress: RGB values and how many samples have arrived.
    let mut pending: BTreeMap<usize, (Vec<f32>, usize)> = BTreeMap::new();
    let mut next_y = 0;
    let mut failure: Option<anyhow::Error> = None;
    let mut samples = Vec::new();
    reader
        .decompress_sequential(false, |meta, block| {
            let header = &meta.headers[block.index.layer];
            for line in block.lines(&header.channels) {
                let Some(slots) = &lay.slots[line.location.channel] else {
                    continue;
                };
                let (x0, y, n) = (
                    line.location.position.x(),
                    line.location.position.y(),
                    line.location.sample_count,
                );
                samples.clear();
                match header.channels.list[line.location.channel].sample_type {
                    SampleType::F16 => samples.extend(
                        line.read_samples::<f16>()
                            .map(|v| v.map(f16::to_f32))
                            .collect::<exr::error::Result<Vec<f32>>>()?,
                    ),
                    SampleType::F32 => samples.extend(
                        line.read_samples::<f32>()
                            .collect::<exr::error::Result<Vec<f32>>>()?,
                    ),
                    SampleType::U32 => samples.extend(
                        line.read_samples::<u32>()
                            .map(|v| v.map(|u| u as f32))
                            .collect::<exr::error::Result<Vec<f32>>>()?,
                    ),
                }
                // The reader checks blocks against the data window; a line that still falls
                // outside the image is refused here rather than indexed.
                if y >= lay.height || x0 + samples.len() > lay.width || samples.len() != n {
                    return Err(exr::error::Error::Invalid(
                        "a pixel line outside the image".into(),
                    ));
                }
                let row = pending
                    .entry(y)
                    .or_insert_with(|| (vec![0.0; 3 * lay.width], 0));
                for (i, &v) in samples.iter().enumerate() {
                    for &c in slots {
                        row.0[3 * (x0 + i) + c] = v;
                    }
                }
                row.1 += n;
            }
            // Hand on the rows that are complete, in order.
            while pending.get(&next_y).is_some_and(|r| r.1 >= lay.per_row) {
                let (row, _) = pending.remove(&next_y).unwrap_or_default();
                if let Err(e) = each(&row) {
                    failure = Some(e);
                    return Err(exr::error::Error::Aborted);
                }
                next_y += 1;
            }
            Ok(())
        })
        .map_err(|e| match (e, failure.take()) {
            (exr::error::Error::Aborted, Some(f)) => f,
            (e, _) => anyhow::Error::new(e).context(format!(
                "{}: could not decode the OpenEXR pixels",
                path.display()
            )),
        })?;
    ensure!(
        next_y == lay.height,
        "{}: the OpenEXR file holds {next_y} complete rows of {}; expected all of them",
        path.display(),
        lay.height
    );
    Ok(())
}

/// Halves rows as they arrive: `levels` stages of [`halve_rows`], each holding the top row
/// of its next pair; what leaves the last stage is a row of the reduced map.
struct Cascade {
    pending: Vec<Option<Vec<[f32; 4]>>>,
    out: Vec<[f32; 4]>,
    width: usize,
    height: usize,
}

impl Cascade {
    fn new(levels: usize) -> Cascade {
        Cascade {
            pending: vec![None; levels],
            out: Vec::new(),
            width: 0,
            height: 0,
        }
    }

    fn push(&mut self, row: Vec<[f32; 4]>, stage: usize) {
        if stage == self.pending.len() {
            self.width = row.len();
            self.height += 1;
            self.out.extend(row);
            return;
        }
        match self.pending[stage].take() {
            None => self.pending[stage] = Some(row),
            Some(top) => {
                let mut half = Vec::with_capacity(top.len().div_ceil(2));
                halve_rows(&top, &row, &mut half);
                self.push(half, stage + 1);
            }
        }
    }

    /// Flushes an odd last row at every stage, paired with itself as the mip filter does.
    fn finish(mut self) -> EnvLevel {
        for stage in 0..self.pending.len() {
            if let Some(top) = self.pending[stage].take() {
                let mut half = Vec::with_capacity(top.len().div_ceil(2));
                halve_rows(&top, &top, &mut half);
                self.push(half, stage + 1);
            }
        }
        EnvLevel {
            width: self.width,
            height: self.height,
            texels: self.out,
        }
    }
}

/// The map at `path` with its `skip` finest mip levels never held, or `None` when the file's
/// arrangement needs the whole-file reader.
pub(crate) fn load_reduced(path: &Path, skip: usize) -> Result<Option<(EnvMap, Sanitized)>> {
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .with_context(|| format!("{}: not a readable OpenEXR file", path.display()))?;
    crate::exrio::check_declared_sizes(&meta, path)?;
    let Some(lay) = layout(&meta) else {
        return Ok(None);
    };
    if lay.width == 0 || lay.height == 0 {
        bail!(
            "{}: expected at least 1×1 texels, got {}×{}",
            path.display(),
            lay.width,
            lay.height
        );
    }
    reduce_rows(skip, |each| for_each_row(path, &lay, each)).map(Some)
}

/// The map whose rows `rows` hands, in order, to the function it is given (interleaved
/// linear RGB, every row as wide), with its `skip` finest mip levels never held: `rows` is
/// called twice, once to survey the texels for sanitising and once to reduce them. Any
/// format that can be read row by row (`rows.rs`) comes through here.
pub(super) fn reduce_rows(
    skip: usize,
    mut rows: impl FnMut(&mut dyn FnMut(&[f32]) -> Result<()>) -> Result<()>,
) -> Result<(EnvMap, Sanitized)> {
    let mut survey = Survey::default();
    rows(&mut |row| {
        row.chunks_exact(3)
            .for_each(|p| survey.add([p[0], p[1], p[2]]));
        Ok(())
    })?;
    let mut sanitiser = survey.sanitiser();
    let mut cascade = Cascade::new(skip);
    rows(&mut |row| {
        cascade.push(
            row.chunks_exact(3)
                .map(|p| sanitiser.texel([p[0], p[1], p[2]]))
                .collect(),
            0,
        );
        Ok(())
    })?;
    let level = cascade.finish();
    ensure!(
        level.width >= 1 && level.height >= 1,
        "environment map: expected at least 1×1 texels, got none"
    );
    let mut env = EnvMap::from_level(level);
    env.first_level = skip;
    Ok((env, sanitiser.report))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map with every texel different, odd sides, and texels the sanitiser must replace.
    fn planes(w: usize, h: usize) -> [Vec<f32>; 3] {
        let mut p: [Vec<f32>; 3] = std::array::from_fn(|c| {
            (0..w * h)
                .map(|k| ((k * 7 + c * 13) % 97) as f32 / 9.0)
                .collect()
        });
        p[0][5] = f32::NAN;
        p[1][w + 3] = f32::INFINITY;
        p[2][2 * w + 1] = -4.0;
        // A pure-blue sun texel.
        p[0][3 * w + 7] = 0.0;
        p[1][3 * w + 7] = 0.0;
        p[2][3 * w + 7] = 5000.0;
        p
    }

    /// Reading a map reduced is the whole map with its finer levels dropped, to the bit:
    /// odd and even sides, half and full floats, every skip up to the coarsest level.
    #[test]
    fn a_map_read_reduced_is_the_whole_map_without_its_finest_levels() {
        let dir = tempfile::tempdir().unwrap();
        for (w, h, half) in [(203, 101, false), (64, 32, true), (37, 18, false)] {
            let p = planes(w, h);
            let path = dir.path().join(format!("m{w}.exr"));
            crate::exrio::write_as(
                &path,
                w,
                h,
                &[("R", &p[0]), ("G", &p[1]), ("B", &p[2])],
                exr::prelude::Compression::ZIP16,
                half,
            )
            .unwrap();
            let (whole, report) = super::super::load(&path).unwrap();
            for skip in 1..whole.levels().len() {
                let (reduced, r2) = load_reduced(&path, skip)
                    .unwrap()
                    .expect("a plain RGB file streams");
                assert_eq!(
                    report, r2,
                    "{w}×{h} skip {skip}: the same texels are reported"
                );
                let mut expect = whole.clone();
                expect.keep_from_level(skip);
                assert_eq!(
                    expect.levels().len(),
                    reduced.levels().len(),
                    "{w}×{h} skip {skip}"
                );
                for (a, b) in expect.levels().iter().zip(reduced.levels()) {
                    assert_eq!(
                        (a.width, a.height),
                        (b.width, b.height),
                        "{w}×{h} skip {skip}"
                    );
                    assert!(a.texels == b.texels, "{w}×{h} skip {skip}: texels differ");
                }
            }
        }
    }

    #[test]
    fn a_grey_map_streams_and_layered_files_are_left_to_the_whole_reader() {
        let dir = tempfile::tempdir().unwrap();
        let y: Vec<f32> = (0..40 * 20).map(|k| k as f32 / 100.0).collect();
        let grey = dir.path().join("y.exr");
        crate::exrio::write(&grey, 40, 20, &[("Y", &y)]).unwrap();
        let (whole, _) = super::super::load(&grey).unwrap();
        let (reduced, _) = load_reduced(&grey, 1).unwrap().unwrap();
        assert!(whole.level(1).texels == reduced.level(0).texels);
        let layered = dir.path().join("l.exr");
        crate::exrio::write(
            &layered,
            40,
            20,
            &[("env.R", &y), ("env.G", &y), ("env.B", &y)],
        )
        .unwrap();
        assert!(load_reduced(&layered, 1).unwrap().is_none());
    }
}
