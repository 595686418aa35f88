//! What a renderer uploads for the material layers: every layer's textures (all
//! mips), the splat maps, and the `Materials` uniform of `shaders/materials.wgsl`.
//! Terrane's wgpu renderer and the Bevy plugin upload the same bytes and run the same
//! WGSL ([`MATERIALS_WGSL`]), so a terrain's layers look the same in both.

use super::{layer_texture, LayerSource, LayerTexture, LookError, Materials, SplatMap, MAX_LAYERS};
use bytemuck::{Pod, Zeroable};

/// WGSL of the material layers (`shaders/materials.wgsl`): the `Layer` and
/// `Materials` structs, `band`, `Surface` and `materials()`. The including shader
/// declares the bindings it reads: `mats` (uniform [`MaterialsUniform`]),
/// `albedo_tex` and `normal_tex` (2D arrays, one layer per material layer),
/// `repeat_sampler`, `splat_tex` (2D array) and `clamp_sampler`.
pub const MATERIALS_WGSL: &str = include_str!("../../shaders/materials.wgsl");

/// One layer of the `Materials` uniform (80 bytes).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Debug, PartialEq)]
pub struct LayerUniform {
    /// rgb: tint (linear); w: 1 / repeat size (1/m).
    pub tint: [f32; 4],
    /// x, y: height band (m); z: soft edge (m); w: 1 if measured from the water.
    pub height: [f32; 4],
    /// x, y: slope band (deg); z: soft edge (deg); w: weight.
    pub slope: [f32; 4],
    /// x, y: curvature band; z: soft edge; w: unused.
    pub curv: [f32; 4],
    /// rgb: mean albedo (linear), what the layer is from afar.
    pub mean: [f32; 4],
}

/// The `Materials` uniform of materials.wgsl (688 bytes).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Debug, PartialEq)]
pub struct MaterialsUniform {
    /// The layers; those past `params[0]` are zero.
    pub layers: [LayerUniform; MAX_LAYERS],
    /// x: layers; y: height-blend depth; z: border noise (m); w: cos of the
    /// triplanar slope.
    pub params: [f32; 4],
    /// x: full detail up to (m); y: no detail beyond (m); z: splat layers (0: none).
    pub detail: [f32; 4],
    /// xy: 1 / the terrain's extent (1/m), for splat coordinates.
    pub extent: [f32; 4],
}

/// A material set's textures, ready to upload: `layers[i]` is layer `i`'s albedo +
/// height (an `Rgba8UnormSrgb` array layer) and normal (`Rgba8Unorm`), every mip; the
/// splat maps (an `Rgba8Unorm` array, a 1×1 empty one without).
#[derive(Clone, Debug)]
pub struct MaterialTextures {
    /// Per material layer, its textures.
    pub layers: Vec<LayerTexture>,
    /// Side of mip 0, texels.
    pub size: u32,
    /// Mip levels of every layer texture.
    pub mips: u32,
    /// Splat maps' texels along X and Z.
    pub splat_size: [u32; 2],
    /// One RGBA8 image per splat file (one empty texel without splat maps).
    pub splat_images: Vec<Vec<[u8; 4]>>,
    /// Splat layers the shader reads (0: none).
    pub splat_layers: u32,
    /// 1 / the terrain's extent along X and Z (1/m).
    pub inv_extent: [f32; 2],
    made_from: (Vec<LayerSource>, u64, u32),
}

impl MaterialTextures {
    /// Generate (or load) `m`'s layer textures, in parallel (one seed per layer, so
    /// deterministic), with `splat` the user's weights over a terrain `extent_m` metres
    /// along X and Z. Errors: invalid rules, unreadable layer images, more splat
    /// layers than [`MAX_LAYERS`].
    pub fn build(
        m: &Materials,
        splat: Option<&SplatMap>,
        extent_m: [f32; 2],
    ) -> Result<Self, LookError> {
        m.validate()?;
        if let Some(s) = splat {
            if s.layers() > MAX_LAYERS {
                return Err(LookError::Invalid(format!(
                    "{} splat layers: at most {MAX_LAYERS}",
                    s.layers()
                )));
            }
        }
        let layers: Vec<LayerTexture> = {
            use rayon::prelude::*;
            m.layers
                .par_iter()
                .enumerate()
                .map(|(i, l)| {
                    layer_texture(
                        &l.source,
                        m.seed.wrapping_add(i as u64 * 1013),
                        m.texture_size,
                    )
                })
                .collect::<Result<_, _>>()?
        };
        let (splat_size, splat_images) = match splat {
            Some(s) => ([s.width, s.height], s.images.clone()),
            None => ([1, 1], vec![vec![[0; 4]]]),
        };
        Ok(Self {
            mips: layers[0].albedo_height.len() as u32,
            layers,
            size: m.texture_size,
            splat_size,
            splat_images,
            splat_layers: splat.map_or(0, |s| s.layers().min(m.layers.len().div_ceil(4) * 4))
                as u32,
            inv_extent: [1.0 / extent_m[0].max(1e-3), 1.0 / extent_m[1].max(1e-3)],
            made_from: (
                m.layers.iter().map(|l| l.source.clone()).collect(),
                m.seed,
                m.texture_size,
            ),
        })
    }

    /// The uniform for `m`'s rules over these textures. Errors: invalid rules, or
    /// layers that differ in source, number, seed or texture size from those the
    /// textures were made from (rules may change without new textures; layers not).
    pub fn uniform(&self, m: &Materials) -> Result<MaterialsUniform, LookError> {
        m.validate()?;
        let from: Vec<_> = m.layers.iter().map(|l| l.source.clone()).collect();
        if (from, m.seed, m.texture_size) != self.made_from {
            return Err(LookError::Invalid(
                "these layers' textures differ from the ones made".into(),
            ));
        }
        let mut u = MaterialsUniform::zeroed();
        for (i, (l, t)) in m.layers.iter().zip(&self.layers).enumerate() {
            let r = &l.rule;
            let mean = t.mean_linear;
            u.layers[i] = LayerUniform {
                tint: [l.tint[0], l.tint[1], l.tint[2], 1.0 / l.scale_m],
                height: [
                    finite(r.height_m[0]),
                    finite(r.height_m[1]),
                    r.height_soft_m,
                    r.above_water as u32 as f32,
                ],
                slope: [r.slope_deg[0], r.slope_deg[1], r.slope_soft_deg, r.weight],
                curv: [
                    finite(r.curvature[0]),
                    finite(r.curvature[1]),
                    r.curvature_soft,
                    0.0,
                ],
                mean: [mean[0], mean[1], mean[2], 1.0],
            };
        }
        u.params = [
            m.layers.len() as f32,
            m.blend_depth,
            m.border_noise,
            m.triplanar_deg.to_radians().cos(),
        ];
        u.detail = [
            m.detail_near_m,
            m.detail_far_m,
            self.splat_layers as f32,
            0.0,
        ];
        u.extent = [self.inv_extent[0], self.inv_extent[1], 0.0, 0.0];
        Ok(u)
    }

    /// Side of mip `mip`, texels.
    pub fn mip_side(&self, mip: u32) -> u32 {
        (self.size >> mip).max(1)
    }

    /// GPU memory of the layer textures and splat maps, bytes.
    pub fn bytes(&self) -> u64 {
        let layers: u64 = self
            .layers
            .iter()
            .flat_map(|t| t.albedo_height.iter().chain(&t.normal))
            .map(|m| m.len() as u64 * 4)
            .sum();
        let [w, h] = self.splat_size;
        layers + w as u64 * h as u64 * 4 * self.splat_images.len() as u64
    }
}

/// A clamp to the f32 range WGSL's uniforms can hold without infinities.
fn finite(v: f32) -> f32 {
    v.clamp(-1e30, 1e30)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_follows_rules_and_refuses_other_layers() {
        let m = Materials {
            texture_size: 16,
            ..Default::default()
        };
        let t = MaterialTextures::build(&m, None, [100.0, 200.0]).unwrap();
        assert_eq!(std::mem::size_of::<MaterialsUniform>(), 688);
        let u = t.uniform(&m).unwrap();
        assert_eq!(u.params[0], m.layers.len() as f32);
        assert_eq!(u.layers[2].tint[3], 1.0 / m.layers[2].scale_m);
        assert_eq!(u.layers[0].height[0], -1e30);
        assert_eq!(u.extent[..2], [0.01, 0.005]);
        assert_eq!(u.layers[1].mean[..3], t.layers[1].mean_linear);
        assert_eq!(t.mips, 5);
        assert_eq!(t.splat_layers, 0);
        let mut other = m.clone();
        other.seed = 2;
        assert!(t.uniform(&other).is_err());
        let mut rules = m.clone();
        rules.blend_depth = 0.5;
        assert_eq!(t.uniform(&rules).unwrap().params[1], 0.5);
    }
}
