//! The shared signal of the version-2 and version-3 marks: a periodic tile of keyed cells that
//! both the embedder ([`super::invisible`]) and the detector ([`super::detect`]) derive from
//! the key alone, the geometry hypotheses the detector searches (scale × cyclic shift), and
//! the search over a frame's folded tiles ([`super::fold`] makes them).
//!
//! Geometry: at embedding, the cell size is the frame's short side / [`cells_short`] and the
//! pattern repeats every [`Version::side`] cells in both directions (16 for v2, 32 for v3), so a
//! crop only shifts the tile (cyclically) and makes the short side smaller (the cell, in units
//! of the attacked frame's short side, grows by up to 1/0.8 for 10 % per side); a uniform
//! rescale changes nothing in those units. The detector tries [`N_SCALES`] cell sizes from
//! [`F_MIN`] to about 1.3 times the nominal one and, for each, all `(2·side)²` half-cell
//! shifts of both versions: [`HYPOTHESES`] in all. The frame is folded once modulo the v3
//! period ([`FOLD_VALUES`] per scale); the v2 tile is the sum of its four quadrants.
//!
//! Every tile cell carries `PILOT_WEIGHT·p + PAYLOAD_WEIGHT·q·b`, with `p` and `q`
//! independent keyed ±1 chips and `b` the code bit (±1) assigned to that cell: the pilot
//! finds the geometry and decides; the payload is read at the geometry found. The pilot's
//! normalized correlation `Σ p·t / √Σ t²` is at most √(cells per tile), 16 for v2: clean v2
//! frames score 12–14, near that ceiling, so the mark's own energy fills much of the
//! denominator. v3's 1024 chips (ceiling 32) spend the same energy over 4 times as many
//! independent cells (see docs/watermark.md, "v3").
//!
//! Must not embed or decide: tiles to scores, keys to layouts.

use std::sync::OnceLock;

use rayon::prelude::*;

use super::ecc::CODED_BITS;
use super::prng::SplitMix64;

/// Cells across the frame's short side at embedding: [`FINE_CELLS`] when the short side is
/// at least [`FINE_FROM`] pixels (cells of 6.4 px or more, 3.2 px in a half-scale copy), else
/// [`COARSE_CELLS`] (cells of 4 px at 256², 2 px in its half-scale copy: more cells make a
/// stronger mark, larger ones a more robust one; measured on clip-b, 64 cells beat 48 on every
/// attack, its half scale included).
pub(crate) const COARSE_CELLS: usize = 64;
pub(crate) const FINE_CELLS: usize = 80;
pub(crate) const FINE_FROM: u32 = 512;

/// Cells across the short side of a frame marked at `short` pixels.
pub(crate) fn cells_short(short: u32) -> usize {
    if short >= FINE_FROM {
        FINE_CELLS
    } else {
        COARSE_CELLS
    }
}
/// Cells per v2 tile side (the v2 pattern's period in cells).
pub(crate) const TILE: usize = 16;
/// Samples per v2 tile side in the detector (two per cell).
pub(crate) const TS: usize = 2 * TILE;
/// Values of one folded v2 tile.
pub(crate) const TILE_VALUES: usize = TS * TS;
/// Cells per v3 tile side.
pub(crate) const TILE3: usize = 32;
/// Samples per v3 tile side in the detector: the fold's period.
pub(crate) const TS3: usize = 2 * TILE3;
/// Values of one scale's fold (a v3 tile; its four quadrants sum to the v2 tile).
pub(crate) const FOLD_VALUES: usize = TS3 * TS3;
/// Values of one frame's folds, all scales.
pub(crate) const FOLDED: usize = N_SCALES * FOLD_VALUES;
/// Scale hypotheses: per family (coarse, fine), cell sizes `F_MIN·F_STEP^k` times the nominal
/// `short side / cells`, `k < SCALES_PER_FAMILY`.
pub(crate) const SCALES_PER_FAMILY: usize = 15;
pub(crate) const N_SCALES: usize = 2 * SCALES_PER_FAMILY;
pub(crate) const F_MIN: f64 = 1.0 / (1.02 * 1.02);
pub(crate) const F_STEP: f64 = 1.02;
/// Geometry hypotheses the detector searches: scales × half-cell cyclic shifts, v2 and v3.
pub(crate) const HYPOTHESES: usize = N_SCALES * (TILE_VALUES + FOLD_VALUES);
/// Share of the cell amplitude on the pilot and on the payload (squares sum to 1).
pub(crate) const PILOT_WEIGHT: f32 = 0.95;
pub(crate) const PAYLOAD_WEIGHT: f32 = 0.312;
/// Smallest short side (pixels) marked or sampled: coarse cells of at least 2 pixels.
pub(crate) const MIN_SHORT_SIDE: u32 = 2 * COARSE_CELLS as u32;
/// Smallest short side (pixels) the detector samples: a 10 % crop of a 256² frame at half
/// scale is 102 px, its cells 2 px (coarse cells of at least 1.5 px at the largest scale).
pub(crate) const MIN_SAMPLED_SIDE: u32 = 96;
/// The v2 key ("retakeW2").
const KEY_V2: u64 = 0x7265_7461_6B65_5732;
/// The v3 key ("retakeW3").
const KEY_V3: u64 = 0x7265_7461_6B65_5733;

/// The periodic mark's versions (v1, the grid mark, is [`super::grid`]'s).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Version {
    /// 16 × 16 cells per tile, key "retakeW2" (exports of issue 26's first sessions).
    V2,
    /// 32 × 32 cells per tile, key "retakeW3" (every export since).
    V3,
}

impl Version {
    /// Cells per tile side.
    pub(crate) const fn side(self) -> usize {
        match self {
            Version::V2 => TILE,
            Version::V3 => TILE3,
        }
    }
}

/// Local luma RMS (8-bit levels, over about one cell) up to which an area counts as flat.
pub(crate) const MASK_FLOOR: f32 = 3.0;
/// Peak amplitude (8-bit levels) of the pattern on flat areas.
pub(crate) const FLAT_AMPLITUDE: f32 = 2.1;
/// Extra peak amplitude per level of local RMS above [`MASK_FLOOR`].
pub(crate) const TEXTURE_GAIN: f32 = 0.12;
/// Largest peak amplitude.
pub(crate) const MAX_AMPLITUDE: f32 = 4.0;

/// The perceptual mask: the pattern's peak amplitude where the host's local luma RMS is
/// `texture` (before the frame's energy budget scales it down), for flat-area amplitude
/// `flat` ([`FLAT_AMPLITUDE`] now; 2.0 in the first v2 exports).
pub(crate) fn mask_amplitude(flat: f32, texture: f32) -> f32 {
    (flat + TEXTURE_GAIN * (texture - MASK_FLOOR).max(0.0)).min(MAX_AMPLITUDE)
}

/// The amplitudes of one v2 mark: the pilot's and the payload's share of the cell value
/// (squares sum to 1) and the flat-area peak amplitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Weights {
    pub(crate) pilot: f32,
    pub(crate) payload: f32,
    pub(crate) flat: f32,
}

impl Weights {
    /// What every export embeds now.
    pub(crate) const NOW: Weights = Weights {
        pilot: PILOT_WEIGHT,
        payload: PAYLOAD_WEIGHT,
        flat: FLAT_AMPLITUDE,
    };
    /// The first v2 exports (same tile, keys and cells; less pilot, more payload, 2.0 levels
    /// on flat areas): the detector reads both alike, tests check that they still verify.
    #[cfg(test)]
    pub(crate) const FIRST: Weights = Weights {
        pilot: 0.9,
        payload: 0.436,
        flat: 2.0,
    };
}

/// The keyed tile of one version: pilot chips, payload chips and the code bit of every cell
/// (row-major, `side²` cells).
#[derive(Debug)]
pub(crate) struct TileLayout {
    pub(crate) side: usize,
    pub(crate) pilot: Vec<i8>,
    pub(crate) chip: Vec<i8>,
    pub(crate) role: Vec<u8>,
}

impl TileLayout {
    pub(crate) fn get(version: Version) -> &'static TileLayout {
        static V2: OnceLock<TileLayout> = OnceLock::new();
        static V3: OnceLock<TileLayout> = OnceLock::new();
        match version {
            Version::V2 => V2.get_or_init(|| Self::keyed(KEY_V2, version.side())),
            Version::V3 => V3.get_or_init(|| Self::keyed(KEY_V3, version.side())),
        }
    }

    /// The layout drawn from `key` (v2's draws are unchanged: chips cell by cell, then the
    /// code bits' shuffle).
    fn keyed(key: u64, side: usize) -> TileLayout {
        let cells = side * side;
        let mut rng = SplitMix64::new(key);
        let mut pilot = vec![0i8; cells];
        let mut chip = vec![0i8; cells];
        for (p, c) in pilot.iter_mut().zip(chip.iter_mut()) {
            *p = rng.chip();
            *c = rng.chip();
        }
        let mut order: Vec<usize> = (0..cells).collect();
        for i in (1..cells).rev() {
            order.swap(i, rng.below(i + 1));
        }
        let mut role = vec![0u8; cells];
        for (k, &cell) in order.iter().enumerate() {
            role[cell] = (k % CODED_BITS) as u8;
        }
        TileLayout {
            side,
            pilot,
            chip,
            role,
        }
    }

    /// The cell's amplitude (before scaling) for a payload's code bits.
    pub(crate) fn value(&self, cell: usize, code: &[i8; CODED_BITS], w: Weights) -> f32 {
        w.pilot * f32::from(self.pilot[cell])
            + w.payload * f32::from(self.chip[cell]) * f32::from(code[usize::from(self.role[cell])])
    }
}

/// Cell size of scale hypothesis `k` in a frame whose short side is `short` pixels.
pub(crate) fn cell_size(k: usize, short: f64) -> f64 {
    let cells = if k < SCALES_PER_FAMILY {
        COARSE_CELLS
    } else {
        FINE_CELLS
    };
    short * F_MIN * F_STEP.powi((k % SCALES_PER_FAMILY) as i32) / cells as f64
}

/// Luma (BT.601) of an RGBA8 frame.
pub(crate) fn luma(rgba: &[u8]) -> Vec<f32> {
    rgba.chunks_exact(4)
        .map(|p| 0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]))
        .collect()
}

/// Summed-area table of `plane` (`(w+1)×(h+1)`, first row and column zero).
pub(crate) struct Integral {
    w: usize,
    h: usize,
    sum: Vec<f64>,
}

impl Integral {
    /// The table of `plane` (`w`×`h`, row-major): the rows' prefix sums in parallel, then
    /// each table row plus the one above it (the same additions, in the same order, as the
    /// textbook recurrence).
    pub(crate) fn new(plane: &[f32], w: usize, h: usize) -> Self {
        let stride = w + 1;
        let mut sum = vec![0f64; stride * (h + 1)];
        if w > 0 && h > 0 {
            sum[stride..]
                .par_chunks_exact_mut(stride)
                .zip(plane.par_chunks_exact(w))
                .for_each(|(out, row)| {
                    let mut acc = 0f64;
                    for (o, &v) in out[1..].iter_mut().zip(row) {
                        acc += f64::from(v);
                        *o = acc;
                    }
                });
            for y in 2..=h {
                let (above, rest) = sum.split_at_mut(y * stride);
                let above = &above[(y - 1) * stride..];
                for (o, &a) in rest[..stride].iter_mut().zip(above) {
                    *o += a;
                }
            }
        }
        Self { w, h, sum }
    }

    /// The table's row `y` (`w + 1` values).
    pub(crate) fn row(&self, y: usize) -> &[f64] {
        let s = self.w + 1;
        &self.sum[y * s..(y + 1) * s]
    }

    /// The integral up to the real point (x, y) (bilinear between the table's points, which
    /// is exact for a piecewise-constant image).
    #[cfg(test)]
    fn at(&self, x: f64, y: f64) -> f64 {
        let x = x.clamp(0.0, self.w as f64);
        let y = y.clamp(0.0, self.h as f64);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.w), (y0 + 1).min(self.h));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let s = self.w + 1;
        let a = self.sum[y0 * s + x0];
        let b = self.sum[y0 * s + x1];
        let c = self.sum[y1 * s + x0];
        let d = self.sum[y1 * s + x1];
        a + (b - a) * fx + (c - a) * fy + (a - b - c + d) * fx * fy
    }

    /// Into `out`, the integral at every point `(xs[i], ys[j])` (row-major by `j`).
    pub(crate) fn lattice_into(&self, xs: &[f64], ys: &[f64], out: &mut Vec<f64>) {
        let s = self.w + 1;
        let split = |v: f64, max: usize| {
            let v = v.clamp(0.0, max as f64);
            let i0 = (v.floor() as usize).min(max);
            ((i0, (i0 + 1).min(max)), v - i0 as f64)
        };
        let cx: Vec<_> = xs.iter().map(|&x| split(x, self.w)).collect();
        out.clear();
        out.reserve(xs.len() * ys.len());
        for &y in ys {
            let ((y0, y1), fy) = split(y, self.h);
            let (r0, r1) = (
                &self.sum[y0 * s..(y0 + 1) * s],
                &self.sum[y1 * s..(y1 + 1) * s],
            );
            out.extend(cx.iter().map(|&((x0, x1), fx)| {
                let top = r0[x0] + (r0[x1] - r0[x0]) * fx;
                let bottom = r1[x0] + (r1[x1] - r1[x0]) * fx;
                top + (bottom - top) * fy
            }));
        }
    }

    /// Sum over the whole-pixel box `[x0, x1) × [y0, y1)`.
    #[cfg(test)]
    pub(crate) fn rect(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> f64 {
        let s = self.w + 1;
        self.sum[y1 * s + x1] - self.sum[y0 * s + x1] - self.sum[y1 * s + x0]
            + self.sum[y0 * s + x0]
    }

    /// Mean over the box `[x0, x1) × [y0, y1)` (real coordinates, inside the plane).
    #[cfg(test)]
    pub(crate) fn mean(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> f32 {
        let area = (x1 - x0) * (y1 - y0);
        if area <= 0.0 {
            return 0.0;
        }
        ((self.at(x1, y1) - self.at(x0, y1) - self.at(x1, y0) + self.at(x0, y0)) / area) as f32
    }
}

/// One geometry hypothesis: version, scale index and shift (in samples) of the tile's cell
/// (0, 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Hypothesis {
    pub(crate) version: Version,
    pub(crate) scale: usize,
    pub(crate) sx: usize,
    pub(crate) sy: usize,
}

/// The v2 tile (`TS`², the fold modulo the v2 period) of one scale's fold (`TS3`²): the sum
/// of its four quadrants.
pub(crate) fn v2_tile(fold: &[f32]) -> Vec<f32> {
    let mut t = vec![0f32; TILE_VALUES];
    for (y, row) in fold.chunks_exact(TS3).enumerate() {
        let out = &mut t[(y % TS) * TS..(y % TS + 1) * TS];
        for half in row.chunks_exact(TS) {
            for (o, &v) in out.iter_mut().zip(half) {
                *o += v;
            }
        }
    }
    t
}

/// The tile of `version` that hypothesis scale `scale` of `folds` (scale-major) gives.
fn tile_of(folds: &[f32], version: Version, scale: usize) -> Option<Vec<f32>> {
    let fold = folds.chunks_exact(FOLD_VALUES).nth(scale)?;
    Some(match version {
        Version::V2 => v2_tile(fold),
        Version::V3 => fold.to_vec(),
    })
}

/// The sample of a tile of `side` cells that cell `(u, v)` lands on under shift `(sx, sy)`.
#[inline]
fn at(side: usize, u: usize, v: usize, sx: usize, sy: usize) -> usize {
    let ts = 2 * side;
    ((2 * v + sy) % ts) * ts + (2 * u + sx) % ts
}

/// Pilot correlation and norm² of one tile of `layout`'s version at one shift.
pub(crate) fn pilot_at(layout: &TileLayout, tile: &[f32], sx: usize, sy: usize) -> (f64, f64) {
    let side = layout.side;
    let (mut corr, mut norm2) = (0f64, 0f64);
    for v in 0..side {
        for u in 0..side {
            let t = f64::from(tile[at(side, u, v, sx, sy)]);
            corr += f64::from(layout.pilot[v * side + u]) * t;
            norm2 += t * t;
        }
    }
    (corr, norm2)
}

/// The best hypothesis over both versions, all scales and shifts of `folds` (scale-major,
/// [`FOLD_VALUES`] per scale) and its score (scales are searched in parallel; ties go to the
/// lowest scale, v2 before v3, then the first shift).
pub(crate) fn search(folds: &[f32]) -> (Hypothesis, f32) {
    let none = (
        Hypothesis {
            version: Version::V2,
            scale: 0,
            sx: 0,
            sy: 0,
        },
        f32::NEG_INFINITY,
    );
    let mut best = folds
        .par_chunks_exact(FOLD_VALUES)
        .enumerate()
        .map(|(scale, fold)| {
            let v2 = search_scale(scale, &v2_tile(fold));
            let v3 = super::fft::search_v3(scale, fold);
            if v3.1 > v2.1 {
                v3
            } else {
                v2
            }
        })
        .reduce(|| none, |a, b| if b.1 > a.1 { b } else { a });
    if !best.1.is_finite() {
        best.1 = 0.0;
    }
    best
}

/// The best v2 shift of one scale's v2 tile.
fn search_scale(scale: usize, tile: &[f32]) -> (Hypothesis, f32) {
    let layout = TileLayout::get(Version::V2);
    let mut best = (
        Hypothesis {
            version: Version::V2,
            scale,
            sx: 0,
            sy: 0,
        },
        f32::NEG_INFINITY,
    );
    // One parity class at a time: the 16×16 sub-tile the cells land on, stored twice in both
    // directions so that every cyclic shift reads contiguous rows (vectorizes).
    let mut sub2 = [0f32; 4 * TILE * TILE];
    let mut pilot = [0f32; TILE * TILE];
    for (p, &chip) in pilot.iter_mut().zip(&layout.pilot) {
        *p = f32::from(chip);
    }
    for py in 0..2 {
        for px in 0..2 {
            let mut norm2 = 0f64;
            for v in 0..2 * TILE {
                for u in 0..2 * TILE {
                    let t = tile[(2 * (v % TILE) + py) * TS + 2 * (u % TILE) + px];
                    sub2[v * 2 * TILE + u] = t;
                    if v < TILE && u < TILE {
                        norm2 += f64::from(t * t);
                    }
                }
            }
            if norm2 <= 1e-9 {
                continue;
            }
            let inv = 1.0 / norm2.sqrt() as f32;
            for b in 0..TILE {
                for a in 0..TILE {
                    let mut acc = [0f32; TILE];
                    for v in 0..TILE {
                        let row = &sub2[(v + b) * 2 * TILE + a..(v + b) * 2 * TILE + a + TILE];
                        let prow = &pilot[v * TILE..(v + 1) * TILE];
                        for ((x, &p), &t) in acc.iter_mut().zip(prow).zip(row) {
                            *x += p * t;
                        }
                    }
                    let z = acc.iter().sum::<f32>() * inv;
                    if z > best.1 {
                        best = (
                            Hypothesis {
                                version: Version::V2,
                                scale,
                                sx: 2 * a + px,
                                sy: 2 * b + py,
                            },
                            z,
                        );
                    }
                }
            }
        }
    }
    best
}

/// Soft code-bit values of `folds` (scale-major) under hypothesis `h`.
pub(crate) fn soft_at(folds: &[f32], h: Hypothesis) -> Vec<f32> {
    let layout = TileLayout::get(h.version);
    let side = layout.side;
    let mut soft = vec![0f32; CODED_BITS];
    let Some(tile) = tile_of(folds, h.version, h.scale) else {
        return soft;
    };
    for v in 0..side {
        for u in 0..side {
            let cell = v * side + u;
            soft[usize::from(layout.role[cell])] +=
                f32::from(layout.chip[cell]) * tile[at(side, u, v, h.sx, h.sy)];
        }
    }
    soft
}

/// Pilot correlation and norm² of `folds` (scale-major) under hypothesis `h`.
pub(crate) fn pilot_of(folds: &[f32], h: Hypothesis) -> (f64, f64) {
    tile_of(folds, h.version, h.scale).map_or((0.0, 0.0), |t| {
        pilot_at(TileLayout::get(h.version), &t, h.sx, h.sy)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_balanced_and_covers_every_code_bit() {
        for (version, cells_per_bit, max_sum) in
            [(Version::V2, 1..=2, 40), (Version::V3, 7..=8, 80)]
        {
            let l = TileLayout::get(version);
            assert_eq!(l.pilot.len(), version.side() * version.side());
            let sum: i32 = l.pilot.iter().map(|&p| i32::from(p)).sum();
            assert!(sum.abs() <= max_sum, "{version:?} pilot sum {sum}");
            let mut per_bit = [0usize; CODED_BITS];
            for &r in &l.role {
                per_bit[usize::from(r)] += 1;
            }
            assert!(
                per_bit.iter().all(|n| cells_per_bit.contains(n)),
                "{version:?} {per_bit:?}"
            );
        }
        // v2's chips are the ones its exports carry (the first cells' pilot and payload).
        let v2 = TileLayout::get(Version::V2);
        let v3 = TileLayout::get(Version::V3);
        assert_ne!(v2.pilot[..64], v3.pilot[..64]);
        for w in [Weights::NOW, Weights::FIRST] {
            assert!(
                (w.pilot.powi(2) + w.payload.powi(2) - 1.0).abs() < 1e-3,
                "{w:?}"
            );
        }
    }

    #[test]
    fn scale_grid_contains_the_nominal_and_the_cropped_cell() {
        // Hypothesis 2 of each family is the nominal cell exactly (uncropped, any rescale).
        assert!((cell_size(2, 480.0) - 7.5).abs() < 1e-9);
        assert!((cell_size(SCALES_PER_FAMILY + 2, 512.0) - 6.4).abs() < 1e-9);
        // A 10 % crop on each side of the short side (cell 1.25× the nominal) is within half
        // a step of a hypothesis.
        let want = 1.25 * 6.4;
        let nearest = (SCALES_PER_FAMILY..N_SCALES)
            .map(|k| (cell_size(k, 512.0) / want).ln().abs())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest <= F_STEP.ln() / 2.0 + 1e-9, "{nearest}");
        assert_eq!(cells_short(511), COARSE_CELLS);
        assert_eq!(cells_short(512), FINE_CELLS);
        assert_eq!(HYPOTHESES, 30 * (1024 + 4096));
    }

    #[test]
    fn integral_box_means_are_exact() {
        let (w, h) = (13usize, 9usize);
        let plane: Vec<f32> = (0..w * h).map(|i| ((i * 37) % 101) as f32).collect();
        let ii = Integral::new(&plane, w, h);
        // Brute force over a fractional box by sub-sampling each pixel 100×100.
        let (x0, y0, x1, y1) = (1.3f64, 2.7f64, 7.45f64, 6.2f64);
        let mut s = 0f64;
        let n = 100;
        for y in 0..h {
            for x in 0..w {
                let ox = ((x as f64 + 1.0).min(x1) - (x as f64).max(x0)).max(0.0);
                let oy = ((y as f64 + 1.0).min(y1) - (y as f64).max(y0)).max(0.0);
                s += f64::from(plane[y * w + x]) * ox * oy;
            }
        }
        let _ = n;
        let want = s / ((x1 - x0) * (y1 - y0));
        assert!((f64::from(ii.mean(x0, y0, x1, y1)) - want).abs() < 1e-3);
        assert_eq!(
            ii.rect(0, 0, w, h),
            plane.iter().map(|&v| f64::from(v)).sum::<f64>()
        );
    }
}
