//! The GPU half of drawing terrain from height pages: an `R32Float` 2D-array texture of
//! page slots (the atlas), the indirection table `(level, tile) → slot` as a storage
//! buffer, and the levels' sizes as a uniform; [`PageAtlas`] decides which page lives
//! in which slot.
//!
//! Where a slot lives and its packed table entry: [`AtlasLayout`] (the core's, shared
//! with the Bevy plugin). Pages carry no
//! border: every fetch finds its own page through the table, so normals and morph
//! targets read across page borders directly (see ARCHITECTURE.md, "Drawing pages").

use super::RenderError;
use crate::heightfield::Heightfield;
use crate::stream::{PageAtlas, SourceInfo, TileKey};
use crate::terrain::draw::{level_records, AtlasLayout, MAX_DRAW_LEVELS as MAX_LEVELS};

/// Atlas texture, table and level uniforms for one source layout.
pub(crate) struct GpuPages {
    pub(crate) atlas: PageAtlas,
    texture: wgpu::Texture,
    pub(crate) view: wgpu::TextureView,
    /// The light pages (sun visibility, ambient: `Rg8Unorm`), slot for slot with the
    /// heights.
    light: wgpu::Texture,
    pub(crate) light_view: wgpu::TextureView,
    pub(crate) table: wgpu::Buffer,
    pub(crate) levels: wgpu::Buffer,
    pub(crate) tile: (u32, u32),
    /// Where each slot lives.
    pub(crate) layout: AtlasLayout,
    /// Index of the coarsest level.
    pub(crate) coarsest: u32,
    /// Samples per level.
    pub(crate) level_dims: Vec<(u32, u32)>,
}

impl GpuPages {
    /// An atlas of `slots` pages for `info`'s layout on `device`, in layers of at most
    /// `side_cap` texels a side (`None`: the device's limit; tests use a small cap to
    /// spread few pages over rows and layers).
    ///
    /// Errors: more levels than [`MAX_LEVELS`], a tile larger than the device's
    /// texture side, or more slots than the device's array layers hold.
    pub(crate) fn new(
        device: &wgpu::Device,
        info: &SourceInfo,
        slots: u32,
        side_cap: Option<u32>,
    ) -> Result<Self, RenderError> {
        if info.levels.len() > MAX_LEVELS {
            return Err(RenderError::Setup(format!(
                "a source with {} levels: at most {MAX_LEVELS}",
                info.levels.len()
            )));
        }
        let lim = device.limits();
        let (tw, th) = (info.tile_width, info.tile_height);
        let side = lim
            .max_texture_dimension_2d
            .min(side_cap.unwrap_or(u32::MAX));
        if tw > side || th > side {
            return Err(RenderError::Setup(format!(
                "{tw}×{th} tiles exceed this device's {side}-texel texture side"
            )));
        }
        let slots = slots.max(1);
        let layout = AtlasLayout::new((tw, th), slots, side, lim.max_texture_array_layers)
            .map_err(|_| RenderError::TooLarge {
                pages: slots as u64,
                max: (side / tw).min(1024) as u64
                    * (side / th).min(1024) as u64
                    * lim.max_texture_array_layers.min(4095) as u64,
            })?;
        let [width, height, layers] = layout.extent();
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("terrane height pages"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: layers,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::R32Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let light = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("terrane light pages"),
            size: texture.size(),
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rg8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let light_view = light.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let atlas = PageAtlas::new(info, slots);
        let table = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane page table"),
            size: (atlas.table().len().max(1) * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let lv = level_records(info, &atlas);
        let levels = wgpu::util::DeviceExt::create_buffer_init(
            device,
            &wgpu::util::BufferInitDescriptor {
                label: Some("terrane page levels"),
                contents: bytemuck::cast_slice(&lv),
                usage: wgpu::BufferUsages::UNIFORM,
            },
        );
        Ok(Self {
            atlas,
            texture,
            view,
            light,
            light_view,
            table,
            levels,
            tile: (tw, th),
            layout,
            coarsest: info.levels.len() as u32 - 1,
            level_dims: info.levels.iter().map(|l| (l.width, l.depth)).collect(),
        })
    }

    /// Texel origin and layer of `slot`.
    fn slot_origin(&self, slot: u32) -> wgpu::Origin3d {
        let [x, y, z] = self.layout.slot_origin(slot);
        wgpu::Origin3d { x, y, z }
    }

    /// Write `w × h` samples (`rows`, row-major) at `(x, z)` inside the page in `slot`.
    /// Returns the bytes written.
    pub(crate) fn write(
        &self,
        queue: &wgpu::Queue,
        slot: u32,
        (x, z): (u32, u32),
        (w, h): (u32, u32),
        rows: &[f32],
    ) -> u64 {
        debug_assert!(x + w <= self.tile.0 && z + h <= self.tile.1);
        debug_assert_eq!(rows.len(), (w * h) as usize);
        let o = self.slot_origin(slot);
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.texture,
                mip_level: 0,
                origin: wgpu::Origin3d {
                    x: o.x + x,
                    y: o.y + z,
                    z: o.z,
                },
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(rows),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(w * 4),
                rows_per_image: None,
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        rows.len() as u64 * 4
    }

    /// Write a whole page's light texels (`tile_width × tile_height`, row by row) into
    /// `slot`. Returns the bytes written.
    pub(crate) fn write_light(
        &self,
        queue: &wgpu::Queue,
        slot: u32,
        texels: &[crate::look::LightTexel],
    ) -> u64 {
        let (tw, th) = self.tile;
        debug_assert_eq!(texels.len(), (tw * th) as usize);
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.light,
                mip_level: 0,
                origin: self.slot_origin(slot),
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(texels),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(tw * 2),
                rows_per_image: None,
            },
            wgpu::Extent3d {
                width: tw,
                height: th,
                depth_or_array_layers: 1,
            },
        );
        texels.len() as u64 * 2
    }

    /// GPU memory of the height and light atlases, bytes.
    pub(crate) fn bytes(&self) -> u64 {
        let s = self.texture.size();
        s.width as u64 * s.height as u64 * s.depth_or_array_layers as u64 * (4 + 2)
    }

    /// Upload level-0 samples `[x0, x1] × [z0, z1]` of `hf` on every level (level `k`
    /// holds the samples at multiples of `2ᵏ`) into the pages that hold them; returns
    /// the bytes written. Every page must have a slot (an in-memory terrain's atlas).
    pub(crate) fn write_decimated(
        &self,
        queue: &wgpu::Queue,
        hf: &Heightfield,
        (x0, z0, x1, z1): (u32, u32, u32, u32),
    ) -> Result<u64, RenderError> {
        let (tw, th) = self.tile;
        let mut bytes = 0;
        let mut rows = Vec::new();
        for level in 0..self.level_dims.len() as u32 {
            // This level's samples whose level-0 position lies in the rectangle.
            let step = 1u32 << level;
            let (lx0, lz0) = (x0.div_ceil(step), z0.div_ceil(step));
            let (lx1, lz1) = (x1 / step, z1 / step);
            if lx0 > lx1 || lz0 > lz1 {
                continue;
            }
            for tz in lz0 / th..=lz1 / th {
                for tx in lx0 / tw..=lx1 / tw {
                    let key = TileKey { level, tx, tz };
                    let Some(slot) = self.atlas.slot(key) else {
                        return Err(RenderError::Setup(format!("page {key:?} has no slot")));
                    };
                    let (ax, bx) = (lx0.max(tx * tw), lx1.min(tx * tw + tw - 1));
                    let (az, bz) = (lz0.max(tz * th), lz1.min(tz * th + th - 1));
                    rows.clear();
                    for z in az..=bz {
                        let row = hf.row(z * step);
                        rows.extend((ax..=bx).map(|x| row[(x * step) as usize]));
                    }
                    bytes += self.write(
                        queue,
                        slot,
                        (ax - tx * tw, az - tz * th),
                        (bx - ax + 1, bz - az + 1),
                        &rows,
                    );
                }
            }
        }
        Ok(bytes)
    }

    /// Upload the part of the table that changed; returns the bytes written.
    pub(crate) fn flush_table(&mut self, queue: &wgpu::Queue) -> u64 {
        let Some(r) = self.atlas.take_changed() else {
            return 0;
        };
        let t = self.layout.packed_table(&self.atlas, r.clone());
        queue.write_buffer(&self.table, r.start as u64 * 4, bytemuck::cast_slice(&t));
        t.len() as u64 * 4
    }
}
