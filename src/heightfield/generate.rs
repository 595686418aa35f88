//! Seeded procedural terrain: a blend of fBm and ridged multifractal gradient noise.

use super::field::{check_size, check_spacing};
use super::{Heightfield, HeightfieldError, Noise2, DEFAULT_MAX_SAMPLES};
use crate::rng::SplitMix64;
use glam::DVec3;
use rayon::prelude::*;

/// Parameters of [`Heightfield::generate`]. The same parameters give the same heights,
/// bit for bit, on every run and thread count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GenerateParams {
    /// Samples along X (≥ 2).
    pub width: u32,
    /// Samples along Z (≥ 2).
    pub depth: u32,
    /// Seed of the noise.
    pub seed: u64,
    /// Sample spacing, metres (default 1).
    pub spacing: f32,
    /// Height span in metres: heights lie in about `[0, amplitude]` (default 600).
    pub amplitude: f32,
    /// Wavelength of the coarsest octave in metres (default 2048).
    pub feature_size: f32,
    /// Octaves; `None` (default) adds octaves until the wavelength reaches 2 samples.
    pub octaves: Option<u32>,
    /// 0 = pure fBm (rolling hills), 1 = pure ridged (sharp mountain ridges); default 0.6.
    pub ridged: f32,
    /// World position of sample (0, 0).
    pub origin: DVec3,
    /// Largest accepted `width × depth` (default [`DEFAULT_MAX_SAMPLES`]).
    pub max_samples: u64,
}

impl Default for GenerateParams {
    fn default() -> Self {
        Self {
            width: 1025,
            depth: 1025,
            seed: 1,
            spacing: 1.0,
            amplitude: 600.0,
            feature_size: 2048.0,
            octaves: None,
            ridged: 0.6,
            origin: DVec3::ZERO,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

impl GenerateParams {
    /// Defaults for a `width × depth` map with `seed`.
    pub fn new(width: u32, depth: u32, seed: u64) -> Self {
        Self {
            width,
            depth,
            seed,
            ..Self::default()
        }
    }
}

struct Octave {
    noise: Noise2,
    /// Cycles per sample.
    freq: f64,
    amp: f32,
    offset: (f64, f64),
}

/// The noise of a [`GenerateParams`], evaluated at any sample position: what
/// [`Heightfield::generate`] stores, and what the streaming writer samples tile by tile
/// (a level-`k` overview sample `(i, j)` is the generator at `(i·2ᵏ, j·2ᵏ)`).
pub(crate) struct Generator {
    oct: Vec<Octave>,
    amp_sum: f32,
    ridged: f32,
    amplitude: f32,
}

impl Generator {
    /// Validate the noise parameters (not the size) and build the octaves.
    pub(crate) fn new(p: &GenerateParams) -> Result<Self, HeightfieldError> {
        check_spacing(p.spacing)?;
        let finite_pos = |v: f32| v.is_finite() && v > 0.0;
        if !p.amplitude.is_finite() || !finite_pos(p.feature_size) || !p.ridged.is_finite() {
            return Err(HeightfieldError::InvalidParameter(
                "amplitude, feature_size and ridged must be finite, feature_size > 0".into(),
            ));
        }
        let ridged = p.ridged.clamp(0.0, 1.0);
        let base_freq = p.spacing as f64 / p.feature_size as f64;
        let octaves = p.octaves.unwrap_or_else(|| {
            // Stop when the wavelength drops below 2 samples.
            let n = (0.5 / base_freq).log2().ceil();
            n.clamp(1.0, 20.0) as u32
        });
        let mut rng = SplitMix64::new(p.seed);
        let mut amp = 1.0f32;
        let mut freq = base_freq;
        let mut oct = Vec::new();
        for _ in 0..octaves.max(1) {
            oct.push(Octave {
                noise: Noise2::new(rng.next_u64() as u32),
                freq,
                amp,
                offset: (rng.range_f64(0.0, 4096.0), rng.range_f64(0.0, 4096.0)),
            });
            amp *= 0.5;
            freq *= 2.0;
        }
        let amp_sum: f32 = oct.iter().map(|o| o.amp).sum();
        Ok(Self {
            oct,
            amp_sum,
            ridged,
            amplitude: p.amplitude,
        })
    }

    /// `out[i]` = the height of sample `(x0 + i·step, z)`, metres.
    pub(crate) fn fill(&self, out: &mut [f32], x0: u64, z: u64, step: u64) {
        let z = z as f64;
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.sample((x0 + i as u64 * step) as f64, z);
        }
    }

    #[inline]
    fn sample(&self, x: f64, z: f64) -> f32 {
        let mut fbm = 0.0f32;
        let mut ridge = 0.0f32;
        let mut weight = 1.0f32;
        for o in &self.oct {
            let n = o
                .noise
                .sample(x * o.freq + o.offset.0, z * o.freq + o.offset.1);
            fbm += n * o.amp;
            // Ridged multifractal: sharp crests where the noise crosses zero; finer
            // octaves are weighted by the coarser ridge so valleys stay smoother.
            let r = 1.0 - n.abs();
            let r = r * r * weight;
            weight = (r * 2.0).clamp(0.0, 1.0);
            ridge += r * o.amp;
        }
        let fbm01 = 0.5 + 0.5 * fbm / self.amp_sum;
        let ridge01 = ridge / self.amp_sum;
        self.amplitude * (fbm01 * (1.0 - self.ridged) + ridge01 * self.ridged)
    }
}

impl Heightfield {
    /// Generate seeded fBm/ridged terrain. Uses all available cores (row bands); the
    /// result does not depend on the thread count.
    pub fn generate(p: &GenerateParams) -> Result<Self, HeightfieldError> {
        check_size(p.width as u64, p.depth as u64, p.max_samples)?;
        let gen = Generator::new(p)?;
        let (w, d) = (p.width as usize, p.depth as usize);
        let mut heights = vec![0f32; w * d];
        // Rows in parallel (each row depends only on its z).
        heights
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(z, row)| gen.fill(row, 0, z as u64, 1));
        Self::new(p.width, p.depth, p.spacing, p.origin, heights)
    }
}
