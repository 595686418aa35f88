//! Seeded 2D gradient noise (Perlin-style, quintic fade, hashed lattice gradients).

/// 2D gradient noise for one seed. Output is in about `[-1, 1]`, 0 at lattice points,
/// continuous with continuous first derivatives. Deterministic across platforms.
#[derive(Clone, Copy, Debug)]
pub struct Noise2 {
    seed: u32,
}

const GRADIENTS: [(f32, f32); 8] = [
    (1.0, 0.0),
    (-1.0, 0.0),
    (0.0, 1.0),
    (0.0, -1.0),
    (
        std::f32::consts::FRAC_1_SQRT_2,
        std::f32::consts::FRAC_1_SQRT_2,
    ),
    (
        -std::f32::consts::FRAC_1_SQRT_2,
        std::f32::consts::FRAC_1_SQRT_2,
    ),
    (
        std::f32::consts::FRAC_1_SQRT_2,
        -std::f32::consts::FRAC_1_SQRT_2,
    ),
    (
        -std::f32::consts::FRAC_1_SQRT_2,
        -std::f32::consts::FRAC_1_SQRT_2,
    ),
];

impl Noise2 {
    /// Noise for `seed`.
    pub fn new(seed: u32) -> Self {
        Self { seed }
    }

    #[inline(always)]
    fn grad(&self, ix: i32, iy: i32, fx: f32, fy: f32) -> f32 {
        let mut h = (ix as u32).wrapping_mul(0x8DA6_B343)
            ^ (iy as u32).wrapping_mul(0xD816_3841)
            ^ self.seed.wrapping_mul(0x9E37_79B9);
        h = (h ^ (h >> 16)).wrapping_mul(0x7FEB_352D);
        h = (h ^ (h >> 15)).wrapping_mul(0x846C_A68B);
        h ^= h >> 16;
        let (gx, gy) = GRADIENTS[(h & 7) as usize];
        gx * fx + gy * fy
    }

    /// Noise at lattice cell `(ix, iy)` with fractional position `(fx, fy)` in `[0, 1)`.
    /// Splitting the coordinate this way keeps precision for huge coordinates.
    #[inline]
    pub fn sample_split(&self, ix: i32, iy: i32, fx: f32, fy: f32) -> f32 {
        let u = fade(fx);
        let v = fade(fy);
        let n00 = self.grad(ix, iy, fx, fy);
        let n10 = self.grad(ix.wrapping_add(1), iy, fx - 1.0, fy);
        let n01 = self.grad(ix, iy.wrapping_add(1), fx, fy - 1.0);
        let n11 = self.grad(ix.wrapping_add(1), iy.wrapping_add(1), fx - 1.0, fy - 1.0);
        let a = n00 + (n10 - n00) * u;
        let b = n01 + (n11 - n01) * u;
        (a + (b - a) * v) * std::f32::consts::SQRT_2
    }

    /// Noise at `(x, y)` (lattice spacing 1).
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> f32 {
        let xf = fast_floor(x);
        let yf = fast_floor(y);
        self.sample_split(
            xf as i32,
            yf as i32,
            (x - xf as f64) as f32,
            (y - yf as f64) as f32,
        )
    }
}

/// `floor` without a libm call (baseline x86-64 has no rounding instruction); exact for
/// |x| < 2⁶³, saturating beyond.
#[inline(always)]
fn fast_floor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

#[inline(always)]
fn fade(t: f32) -> f32 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}
