//! The GIF palette of a clip with more than 256 colours: every pixel of every frame counted
//! as it arrives in a `Histogram` of 5-bit-per-channel cells that keep their colour sums
//! (so a cell's mean colour is exact), then at the end 256 colours chosen from the cells —
//! median cut (the box of largest squared error split at its weighted median along its
//! widest axis), refined by Lloyd (k-means) rounds over the cells weighted by their counts.
//! A clip whose cells each held one colour, at most 256 of them, keeps its colours exactly
//! (`Histogram::exact_colours`). Counting is a few additions per pixel while the pipeline runs; the palette is then a few
//! milliseconds however long the clip, where NeuQuant over a pixel sample was 70 ms after
//! the last frame (`benches/README.md`, "GIF palette").

/// Bits per channel of a histogram cell.
const BITS: u32 = 5;
const CELLS: usize = 1 << (3 * BITS);

/// Lloyd rounds after the median cut: each moves every entry to the mean of the cells
/// nearest it; measured on the main job's clip, the GIF's PSNR stops rising after about four.
const LLOYD_ROUNDS: usize = 5;

/// Every pixel of the clip counted in its 5-bit cell, with the cell's colour sums.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Clone)]
pub(crate) struct Histogram {
    /// Per cell: the sums of R, G and B, and the count.
    cells: Vec<[u64; 4]>,
    /// Per cell: the one colour it has held (0xRRGGBB), or [`MIXED`] once it has held two.
    only: Vec<u32>,
}

/// [`Histogram::only`] of a cell that has held more than one colour.
const MIXED: u32 = u32::MAX;

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            cells: vec![[0; 4]; CELLS],
            only: vec![MIXED; CELLS],
        }
    }
}

impl std::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Histogram")
            .field("pixels", &self.cells.iter().map(|c| c[3]).sum::<u64>())
            .finish()
    }
}

impl Histogram {
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn new() -> Histogram {
        Histogram::default()
    }

    /// Counts the pixels of one interleaved 8-bit RGB image.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn add(&mut self, rgb8: &[u8]) {
        let s = 8 - BITS;
        for p in rgb8.chunks_exact(3) {
            let (r, g, b) = (p[0] as usize, p[1] as usize, p[2] as usize);
            let i = ((r >> s) << (2 * BITS)) | ((g >> s) << BITS) | (b >> s);
            let cell = &mut self.cells[i];
            let colour = ((r as u32) << 16) | ((g as u32) << 8) | b as u32;
            if cell[3] == 0 {
                self.only[i] = colour;
            } else if self.only[i] != colour {
                self.only[i] = MIXED;
            }
            cell[0] += r as u64;
            cell[1] += g as u64;
            cell[2] += b as u64;
            cell[3] += 1;
        }
    }

    /// Every colour counted, if there are at most `max` (each cell then holds one), in the
    /// order of their cells.
    pub(crate) fn exact_colours(&self, max: usize) -> Option<Vec<[u8; 3]>> {
        let mut colours = Vec::new();
        for (cell, &only) in self.cells.iter().zip(&self.only) {
            if cell[3] > 0 {
                if only == MIXED || colours.len() == max {
                    return None;
                }
                colours.push([(only >> 16) as u8, (only >> 8) as u8, only as u8]);
            }
        }
        Some(colours)
    }

    /// The occupied cells: mean colour and count.
    fn occupied(&self) -> Vec<Cell> {
        self.cells
            .iter()
            .filter(|c| c[3] > 0)
            .map(|c| {
                let n = c[3] as f64;
                Cell {
                    rgb: [c[0] as f64 / n, c[1] as f64 / n, c[2] as f64 / n],
                    weight: n,
                }
            })
            .collect()
    }

    /// At most `max` colours (RGB triples) for the counted pixels; none if nothing was added.
    pub(crate) fn palette(&self, max: usize) -> Vec<u8> {
        let cells = self.occupied();
        let mut entries = median_cut(&cells, max);
        for _ in 0..LLOYD_ROUNDS {
            lloyd_round(&cells, &mut entries);
        }
        entries
            .iter()
            .flat_map(|e| e.map(|v| v.round().clamp(0.0, 255.0) as u8))
            .collect()
    }
}

/// One occupied histogram cell.
#[derive(Debug, Clone, Copy)]
struct Cell {
    rgb: [f64; 3],
    weight: f64,
}

/// A box of cells: its weighted mean and squared error about it.
struct Box3 {
    cells: Vec<Cell>,
    mean: [f64; 3],
    error: f64,
}

impl Box3 {
    fn new(cells: Vec<Cell>) -> Box3 {
        let w: f64 = cells.iter().map(|c| c.weight).sum();
        let mean: [f64; 3] =
            std::array::from_fn(|k| cells.iter().map(|c| c.weight * c.rgb[k]).sum::<f64>() / w);
        let error = cells.iter().map(|c| c.weight * dist2(&c.rgb, &mean)).sum();
        Box3 { cells, mean, error }
    }

    /// The box cut in two at the weighted median along the axis of largest weighted variance
    /// (`None` for a box of one cell, which cannot be cut).
    fn split(mut self) -> Result<(Box3, Box3), Box3> {
        if self.cells.len() < 2 {
            return Err(self);
        }
        let var = |k: usize| {
            self.cells
                .iter()
                .map(|c| c.weight * (c.rgb[k] - self.mean[k]).powi(2))
                .sum::<f64>()
        };
        let axis = (0..3)
            .max_by(|&a, &b| var(a).total_cmp(&var(b)))
            .unwrap_or(0);
        self.cells
            .sort_by(|a, b| a.rgb[axis].total_cmp(&b.rgb[axis]));
        let half = self.cells.iter().map(|c| c.weight).sum::<f64>() / 2.0;
        let mut acc = 0.0;
        // The first cell past half the weight starts the second box; both keep at least one.
        let at = self.cells.iter().position(|c| {
            acc += c.weight;
            acc > half
        });
        let at = at
            .unwrap_or(self.cells.len() - 1)
            .clamp(1, self.cells.len() - 1);
        let hi = self.cells.split_off(at);
        Ok((Box3::new(self.cells), Box3::new(hi)))
    }
}

fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum()
}

/// Up to `max` entries by median cut: the box of largest squared error is split until there
/// are `max` boxes or none can be split; each box gives its weighted mean.
fn median_cut(cells: &[Cell], max: usize) -> Vec<[f64; 3]> {
    if cells.is_empty() || max == 0 {
        return Vec::new();
    }
    let mut done: Vec<Box3> = Vec::new();
    let mut open = vec![Box3::new(cells.to_vec())];
    while open.len() + done.len() < max {
        let Some(i) = (0..open.len()).max_by(|&a, &b| open[a].error.total_cmp(&open[b].error))
        else {
            break;
        };
        match open.swap_remove(i).split() {
            Ok((a, b)) => open.extend([a, b]),
            Err(single) => done.push(single),
        }
    }
    open.iter().chain(&done).map(|b| b.mean).collect()
}

/// One Lloyd round: every cell to its nearest entry, every entry with cells to their
/// weighted mean (an entry no cell chose stays where it is).
fn lloyd_round(cells: &[Cell], entries: &mut [[f64; 3]]) {
    let mut sums = vec![[0.0f64; 4]; entries.len()];
    for c in cells {
        let nearest = (0..entries.len())
            .min_by(|&a, &b| dist2(&c.rgb, &entries[a]).total_cmp(&dist2(&c.rgb, &entries[b])));
        let Some(k) = nearest else { return };
        let s = &mut sums[k];
        for (s, v) in s.iter_mut().zip(c.rgb) {
            *s += c.weight * v;
        }
        s[3] += c.weight;
    }
    for (e, s) in entries.iter_mut().zip(&sums) {
        if s[3] > 0.0 {
            *e = std::array::from_fn(|j| s[j] / s[3]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn few_cells_each_get_their_own_entry() {
        let mut h = Histogram::new();
        h.add(&[255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 0, 0]);
        let mut p: Vec<[u8; 3]> = h
            .palette(256)
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        p.sort();
        assert_eq!(p, vec![[0, 0, 255], [0, 255, 0], [255, 0, 0]]);
        assert!(Histogram::new().palette(256).is_empty());
    }

    #[test]
    fn exact_colours_are_found_only_where_they_fit() {
        let mut h = Histogram::new();
        h.add(&[255, 0, 0, 0, 255, 0, 255, 0, 0]);
        assert_eq!(h.exact_colours(256), Some(vec![[0, 255, 0], [255, 0, 0]]));
        assert_eq!(h.exact_colours(1), None);
        // Two colours in one cell: not exact, however few.
        h.add(&[254, 0, 0]);
        assert_eq!(h.exact_colours(256), None);
        assert_eq!(Histogram::new().exact_colours(256), Some(vec![]));
    }

    #[test]
    fn a_cell_keeps_its_exact_mean_colour() {
        // Two colours of one 5-bit cell, three to one: one entry at their weighted mean.
        let mut h = Histogram::new();
        h.add(&[100, 100, 100, 100, 100, 100, 100, 100, 100, 103, 100, 100]);
        assert_eq!(h.palette(256), vec![101, 100, 100]);
    }
}
