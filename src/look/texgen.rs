//! Procedural, tileable layer textures (albedo + height, and a normal map), with
//! mipmaps: generated at start-up from a seed, so the repository holds no art.

use super::{LayerSource, LookError, Pattern};

/// One layer's textures, every mip level of a square power-of-two size.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerTexture {
    /// Side of mip 0, texels.
    pub size: u32,
    /// Per mip (mip 0 first): RGBA8 texels, RGB albedo (sRGB), A the detail height
    /// (0 low, 255 high) the height blend reads.
    pub albedo_height: Vec<Vec<[u8; 4]>>,
    /// Per mip: RGBA8, the tangent-space normal in RG (`n = 2·v/255 − 1`, Z
    /// reconstructed), B and A 255.
    pub normal: Vec<Vec<[u8; 4]>>,
    /// The mean albedo (linear RGB, 0–1): what the layer looks like from afar.
    pub mean_linear: [f32; 3],
}

/// Hash of a lattice point (wrapped to `period`) and a seed, to 0..1.
fn lattice(x: i64, y: i64, period: i64, seed: u64) -> f32 {
    lattice2(x, y, [period, period], seed)
}

/// [`lattice`] with a period per axis.
fn lattice2(x: i64, y: i64, period: [i64; 2], seed: u64) -> f32 {
    let (x, y) = (
        x.rem_euclid(period[0]) as u64,
        y.rem_euclid(period[1]) as u64,
    );
    let mut h =
        seed ^ x.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ y.wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    h ^= h >> 33;
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Tileable value noise at `(u, v)` in [0, 1)² with `period` cells per side, 0..1.
fn value(u: f32, v: f32, period: i64, seed: u64) -> f32 {
    value2(u, v, [period, period], seed)
}

/// [`value`] with `period[0]` cells along u and `period[1]` along v (streaks).
fn value2(u: f32, v: f32, period: [i64; 2], seed: u64) -> f32 {
    let (x, y) = (u * period[0] as f32, v * period[1] as f32);
    let (xi, yi) = (x.floor() as i64, y.floor() as i64);
    let (fx, fy) = (x - xi as f32, y - yi as f32);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let a = lattice2(xi, yi, period, seed);
    let b = lattice2(xi + 1, yi, period, seed);
    let c = lattice2(xi, yi + 1, period, seed);
    let d = lattice2(xi + 1, yi + 1, period, seed);
    let ab = a + (b - a) * sx;
    let cd = c + (d - c) * sx;
    ab + (cd - ab) * sy
}

/// Tileable fBm: `octaves` of value noise from `period` cells, 0..1.
fn fbm(u: f32, v: f32, period: i64, octaves: u32, seed: u64) -> f32 {
    let (mut sum, mut amp, mut norm, mut p) = (0.0, 1.0, 0.0, period);
    for o in 0..octaves {
        sum += amp * value(u, v, p, seed.wrapping_add(o as u64 * 7919));
        norm += amp;
        amp *= 0.5;
        p *= 2;
    }
    sum / norm
}

/// Tileable cells (distance to the nearest jittered point of `period²` cells), 0..1.
fn cells(u: f32, v: f32, period: i64, seed: u64) -> f32 {
    let (x, y) = (u * period as f32, v * period as f32);
    let (xi, yi) = (x.floor() as i64, y.floor() as i64);
    let mut best = f32::MAX;
    for dy in -1..=1 {
        for dx in -1..=1 {
            let (cx, cy) = (xi + dx, yi + dy);
            let px = cx as f32 + lattice(cx, cy, period, seed);
            let py = cy as f32 + lattice(cx, cy, period, seed ^ 0xABCD);
            best = best.min((px - x).powi(2) + (py - y).powi(2));
        }
    }
    best.sqrt().min(1.0)
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Albedo (sRGB 0..1) and height (0..1) of `pattern` at `(u, v)`.
fn texel(pattern: Pattern, u: f32, v: f32, seed: u64) -> ([f32; 3], f32) {
    let mix = |a: [f32; 3], b: [f32; 3], t: f32| {
        [
            a[0] + (b[0] - a[0]) * t,
            a[1] + (b[1] - a[1]) * t,
            a[2] + (b[2] - a[2]) * t,
        ]
    };
    match pattern {
        Pattern::Grass => {
            // Short streaks (more cells along u than v), clumps and patches.
            let blades =
                0.6 * value2(u, v, [96, 24], seed) + 0.4 * value2(u, v, [192, 48], seed ^ 7);
            let clumps = fbm(u, v, 16, 3, seed ^ 2);
            let patches = fbm(u, v, 4, 3, seed ^ 1);
            let c = mix([0.30, 0.36, 0.17], [0.44, 0.45, 0.25], patches);
            let c = mix(
                c,
                [0.20, 0.27, 0.11],
                ((blades - 0.4) * 1.8).clamp(0.0, 1.0),
            );
            let c = mix(
                c,
                [0.38, 0.34, 0.22],
                ((clumps - 0.62) * 3.0).clamp(0.0, 1.0),
            );
            (c, blades * 0.6 + clumps * 0.4)
        }
        Pattern::Dirt => {
            let n = fbm(u, v, 8, 5, seed);
            let pebbles = 1.0 - cells(u, v, 24, seed ^ 2);
            let c = mix([0.33, 0.25, 0.17], [0.47, 0.37, 0.26], n);
            let p = ((pebbles - 0.6) * 3.0).clamp(0.0, 1.0);
            (mix(c, [0.52, 0.47, 0.40], p), n * 0.5 + p * 0.5)
        }
        Pattern::Rock => {
            let r = 1.0 - (fbm(u, v, 4, 6, seed) * 2.0 - 1.0).abs();
            let strata = ((v * 24.0 + fbm(u, v, 4, 3, seed ^ 3) * 6.0).sin() * 0.5 + 0.5) * 0.25;
            let n = (r * 0.75 + strata).clamp(0.0, 1.0);
            (mix([0.24, 0.23, 0.22], [0.47, 0.45, 0.42], n), n)
        }
        Pattern::Snow => {
            let n = fbm(u, v, 4, 5, seed);
            (
                mix([0.82, 0.86, 0.92], [0.96, 0.97, 0.99], n),
                0.4 + n * 0.6,
            )
        }
        Pattern::Sand => {
            let warp = fbm(u, v, 4, 3, seed) * 4.0;
            let ripples = ((v * 64.0 + warp * 6.0) * std::f32::consts::TAU / 8.0).sin() * 0.5 + 0.5;
            let grain = fbm(u, v, 64, 2, seed ^ 4);
            let c = mix(
                [0.70, 0.61, 0.43],
                [0.84, 0.76, 0.58],
                grain * 0.6 + ripples * 0.4,
            );
            (c, ripples * 0.6 + grain * 0.4)
        }
        Pattern::Gravel => {
            let c1 = 1.0 - cells(u, v, 32, seed);
            let tone = lattice((u * 32.0) as i64, (v * 32.0) as i64, 32, seed ^ 5);
            let c = mix([0.36, 0.34, 0.31], [0.55, 0.52, 0.47], tone);
            (mix([0.22, 0.20, 0.18], c, (c1 * 2.0).min(1.0)), c1)
        }
    }
}

/// The textures of one layer: `pattern` generated from `seed` at `size²` (a power
/// of two, 16–2048), or the user's PNGs resized to it.
pub fn layer_texture(
    source: &LayerSource,
    seed: u64,
    size: u32,
) -> Result<LayerTexture, LookError> {
    if !(16..=2048).contains(&size) || !size.is_power_of_two() {
        return Err(LookError::Invalid(format!(
            "layer texture size {size}: a power of two from 16 to 2048"
        )));
    }
    let n = size as usize;
    let mut given_normals: Option<Vec<[f32; 2]>> = None;
    let (albedo, height): (Vec<[f32; 3]>, Vec<f32>) = match source {
        LayerSource::Procedural(p) => {
            let mut a = Vec::with_capacity(n * n);
            let mut h = Vec::with_capacity(n * n);
            for y in 0..n {
                for x in 0..n {
                    let (c, ht) = texel(*p, x as f32 / n as f32, y as f32 / n as f32, seed);
                    a.push(c);
                    h.push(ht.clamp(0.0, 1.0));
                }
            }
            (a, h)
        }
        LayerSource::Png {
            albedo,
            height,
            normal,
        } => {
            if let Some(p) = normal {
                let nm = load_png(p, size)?;
                given_normals = Some(
                    nm.iter()
                        .map(|t| [t[0] as f32 / 127.5 - 1.0, t[1] as f32 / 127.5 - 1.0])
                        .collect(),
                );
            }
            let img = load_png(albedo, size)?;
            let hmap = match height {
                Some(p) => Some(load_png(p, size)?),
                None => None,
            };
            let a = img
                .iter()
                .map(|p| {
                    [
                        p[0] as f32 / 255.0,
                        p[1] as f32 / 255.0,
                        p[2] as f32 / 255.0,
                    ]
                })
                .collect();
            let h = match hmap {
                Some(hm) => hm.iter().map(|p| p[0] as f32 / 255.0).collect(),
                // No height map: the albedo's luminance stands in.
                None => img
                    .iter()
                    .map(|p| (0.3 * p[0] as f32 + 0.59 * p[1] as f32 + 0.11 * p[2] as f32) / 255.0)
                    .collect(),
            };
            (a, h)
        }
    };
    // Normals from the height (wrapping), as if the texture spans 1 m with 4 cm of
    // relief.
    let relief = 0.04 * n as f32;
    let hat = |x: isize, y: isize| {
        height[(y.rem_euclid(n as isize) as usize) * n + x.rem_euclid(n as isize) as usize]
    };
    let normal0 = match given_normals {
        Some(g) => g,
        None => {
            let mut v = Vec::with_capacity(n * n);
            for y in 0..n as isize {
                for x in 0..n as isize {
                    let dx = (hat(x + 1, y) - hat(x - 1, y)) * relief * 0.5;
                    let dy = (hat(x, y + 1) - hat(x, y - 1)) * relief * 0.5;
                    let l = (dx * dx + dy * dy + 1.0).sqrt();
                    v.push([-dx / l, -dy / l]);
                }
            }
            v
        }
    };
    let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    let mut albedo_mips = vec![albedo
        .iter()
        .zip(&height)
        .map(|(c, &h)| [q(c[0]), q(c[1]), q(c[2]), q(h)])
        .collect::<Vec<_>>()];
    let mut normal_mips = vec![normal0
        .iter()
        .map(|v| [q(v[0] * 0.5 + 0.5), q(v[1] * 0.5 + 0.5), 255, 255])
        .collect::<Vec<_>>()];
    // Mips: 2×2 means (albedo in linear light), normals averaged (shorter when they
    // disagree, which fades the detail with distance).
    let mut lin: Vec<[f32; 4]> = albedo
        .iter()
        .zip(&height)
        .map(|(c, &h)| {
            [
                srgb_to_linear(c[0]),
                srgb_to_linear(c[1]),
                srgb_to_linear(c[2]),
                h,
            ]
        })
        .collect();
    let mut nrm = normal0;
    let mut side = n;
    while side > 1 {
        let half = side / 2;
        let mut nl = Vec::with_capacity(half * half);
        let mut nn = Vec::with_capacity(half * half);
        for y in 0..half {
            for x in 0..half {
                let idx = [
                    (2 * y) * side + 2 * x,
                    (2 * y) * side + 2 * x + 1,
                    (2 * y + 1) * side + 2 * x,
                    (2 * y + 1) * side + 2 * x + 1,
                ];
                let mut a = [0.0f32; 4];
                let mut b = [0.0f32; 2];
                for &i in &idx {
                    for c in 0..4 {
                        a[c] += lin[i][c] * 0.25;
                    }
                    b[0] += nrm[i][0] * 0.25;
                    b[1] += nrm[i][1] * 0.25;
                }
                nl.push(a);
                nn.push(b);
            }
        }
        let enc = |c: f32| {
            let s = if c <= 0.003_130_8 {
                12.92 * c
            } else {
                1.055 * c.powf(1.0 / 2.4) - 0.055
            };
            q(s)
        };
        albedo_mips.push(
            nl.iter()
                .map(|a| [enc(a[0]), enc(a[1]), enc(a[2]), q(a[3])])
                .collect(),
        );
        normal_mips.push(
            nn.iter()
                .map(|v| [q(v[0] * 0.5 + 0.5), q(v[1] * 0.5 + 0.5), 255, 255])
                .collect(),
        );
        lin = nl;
        nrm = nn;
        side = half;
    }
    Ok(LayerTexture {
        size,
        albedo_height: albedo_mips,
        normal: normal_mips,
        mean_linear: [lin[0][0], lin[0][1], lin[0][2]],
    })
}

/// A PNG resized to `size²` RGBA8 texels.
fn load_png(path: &std::path::Path, size: u32) -> Result<Vec<[u8; 4]>, LookError> {
    let err = |message: String| LookError::File {
        path: path.display().to_string(),
        message,
    };
    let img = image::ImageReader::open(path)
        .map_err(|e| err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?;
    let (w, h) = img.into_dimensions().map_err(|e| err(e.to_string()))?;
    if w as u64 * h as u64 > super::MAX_IMAGE_TEXELS {
        return Err(err(format!(
            "{w}×{h} is larger than {} texels",
            super::MAX_IMAGE_TEXELS
        )));
    }
    let img = image::ImageReader::open(path)
        .map_err(|e| err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?
        .decode()
        .map_err(|e| err(e.to_string()))?
        .to_rgba8();
    let img = if img.dimensions() == (size, size) {
        img
    } else {
        image::imageops::resize(&img, size, size, image::imageops::FilterType::Triangle)
    };
    Ok(img.pixels().map(|p| p.0).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textures_tile_and_have_every_mip() {
        for p in Pattern::ALL {
            let t = layer_texture(&LayerSource::Procedural(p), 7, 64).unwrap();
            assert_eq!(t.albedo_height.len(), 7, "{p:?}: 64, 32, ..., 1");
            assert_eq!(t.albedo_height.last().unwrap().len(), 1);
            // Tileable: the noise at u = 1 equals u = 0, so the texels across the
            // seam differ no more than neighbours inside do.
            let a = &t.albedo_height[0];
            let d = |i: usize, j: usize| {
                (0..3)
                    .map(|c| a[i][c].abs_diff(a[j][c]) as u32)
                    .sum::<u32>()
            };
            let seam: u32 = (0..64).map(|y| d(y * 64 + 63, y * 64)).sum();
            let inner: u32 = (0..64).map(|y| d(y * 64 + 31, y * 64 + 32)).sum();
            assert!(
                seam <= inner * 3 + 64 * 6,
                "{p:?}: seam {seam}, inner {inner}"
            );
            // Deterministic.
            assert_eq!(
                t,
                layer_texture(&LayerSource::Procedural(p), 7, 64).unwrap()
            );
        }
        assert!(layer_texture(&LayerSource::Procedural(Pattern::Rock), 1, 100).is_err());
    }

    /// A layer from PNGs: the albedo as given (resized), the height from its own PNG,
    /// the normals from the normal map when there is one.
    #[test]
    fn png_layers_take_the_users_albedo_height_and_normals() {
        let dir = std::env::temp_dir().join(format!("terrane-layer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, h, nm) = (dir.join("a.png"), dir.join("h.png"), dir.join("n.png"));
        image::RgbaImage::from_pixel(32, 32, image::Rgba([200, 100, 50, 255]))
            .save(&a)
            .unwrap();
        image::RgbaImage::from_fn(32, 32, |x, _| image::Rgba([(x * 8) as u8, 0, 0, 255]))
            .save(&h)
            .unwrap();
        image::RgbaImage::from_pixel(32, 32, image::Rgba([200, 60, 255, 255]))
            .save(&nm)
            .unwrap();
        let src = |normal: Option<std::path::PathBuf>| LayerSource::Png {
            albedo: a.clone(),
            height: Some(h.clone()),
            normal,
        };
        let t = layer_texture(&src(None), 1, 16).unwrap();
        let px = t.albedo_height[0][5 * 16 + 3];
        assert_eq!(&px[..3], &[200, 100, 50]);
        // The height ramps along x, so the derived normals lean towards −x.
        assert!(
            t.normal[0][5 * 16 + 8][0] < 126,
            "{:?}",
            t.normal[0][5 * 16 + 8]
        );
        let t = layer_texture(&src(Some(nm.clone())), 1, 16).unwrap();
        let n = t.normal[0][5 * 16 + 8];
        assert!(n[0].abs_diff(200) <= 1 && n[1].abs_diff(60) <= 1, "{n:?}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_missing_png_names_the_file() {
        let e = layer_texture(
            &LayerSource::Png {
                albedo: "/nonexistent/rock.png".into(),
                height: None,
                normal: None,
            },
            1,
            64,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("/nonexistent/rock.png"), "{e}");
    }
}
