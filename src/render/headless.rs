//! One-call offscreen rendering: a context, a target and a terrain renderer together,
//! for `terrane render`, the golden-image tests and `bench render`.

use super::{
    FrameStats, GpuContext, OffscreenTarget, PropFrameStats, PropRenderer, RenderError,
    RenderSettings, TerrainRenderer, DEPTH_FORMAT, OFFSCREEN_FORMAT,
};
use crate::camera::Camera;
use crate::debug::DebugLine;
use crate::props::{PropDrawList, PropType};
use crate::terrain::{LodSelection, Terrain};
use std::path::Path;

/// The sky colour frames are cleared to (linear RGB; sRGB `(149, 188, 229)` in the
/// PNG), the debug look's flat sky. Alpha 0: whatever is not drawn over is sky (the
/// game look's sky pass writes alpha 0 too), which is how
/// [`HeadlessRenderer::last_coverage`] counts terrain pixels in either look.
pub const CLEAR_COLOR: wgpu::Color = wgpu::Color {
    r: 0.30,
    g: 0.50,
    b: 0.78,
    a: 0.0,
};

/// [`CLEAR_COLOR`] as the RGBA8 sRGB pixel a readback shows.
pub fn clear_rgba8() -> [u8; 4] {
    let enc = |c: f64| {
        let s = if c <= 0.003_130_8 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round().clamp(0.0, 255.0) as u8
    };
    [
        enc(CLEAR_COLOR.r),
        enc(CLEAR_COLOR.g),
        enc(CLEAR_COLOR.b),
        255,
    ]
}

/// Fraction of RGBA8 pixels that are not the clear colour (within 1 per channel): the
/// terrain's share of a frame drawn in the debug look (flat sky). For any look,
/// [`HeadlessRenderer::last_coverage`].
pub fn coverage(rgba: &[u8]) -> f64 {
    let c = clear_rgba8();
    let px = rgba.len() / 4;
    let covered = rgba
        .chunks_exact(4)
        .filter(|p| (0..3).any(|i| p[i].abs_diff(c[i]) > 1))
        .count();
    if px == 0 {
        0.0
    } else {
        covered as f64 / px as f64
    }
}

/// A GPU context, an offscreen target and a renderer for one terrain.
pub struct HeadlessRenderer {
    /// The GPU context.
    pub ctx: GpuContext,
    /// The target frames are drawn into.
    pub target: OffscreenTarget,
    /// The terrain renderer.
    pub renderer: TerrainRenderer,
    /// The props renderer, once [`HeadlessRenderer::enable_props`] made it; frames
    /// draw the lists the last [`HeadlessRenderer::prepare_props`] uploaded.
    pub props: Option<PropRenderer>,
    /// Fraction of the last frame's pixels the terrain or props cover (not sky).
    pub(crate) coverage: f64,
}

impl HeadlessRenderer {
    /// Set up for the resident `terrain` ([`Terrain::new`]) at `width × height`
    /// pixels (a terrain paged from a source: [`HeadlessRenderer::new_streamed`]).
    pub fn new(
        ctx: GpuContext,
        terrain: &Terrain,
        width: u32,
        height: u32,
    ) -> Result<Self, RenderError> {
        let hf = terrain.heightfield().ok_or_else(|| {
            RenderError::Setup(
                "this terrain is paged from a source: use HeadlessRenderer::new_streamed".into(),
            )
        })?;
        let target = OffscreenTarget::new(&ctx.device, width, height)?;
        let renderer = TerrainRenderer::new(
            &ctx.device,
            &ctx.queue,
            OFFSCREEN_FORMAT,
            DEPTH_FORMAT,
            &hf,
            terrain.tree().leaf_size(),
        )?;
        Ok(Self {
            ctx,
            target,
            renderer,
            props: None,
            coverage: 0.0,
        })
    }

    /// Set up for the streamed terrain `t` at `width × height` pixels with a page
    /// atlas of at most `atlas_bytes` (see [`TerrainRenderer::new_streamed`]).
    pub fn new_streamed(
        ctx: GpuContext,
        t: &Terrain,
        width: u32,
        height: u32,
        atlas_bytes: u64,
    ) -> Result<Self, RenderError> {
        let target = OffscreenTarget::new(&ctx.device, width, height)?;
        let renderer = TerrainRenderer::new_streamed(
            &ctx.device,
            &ctx.queue,
            OFFSCREEN_FORMAT,
            DEPTH_FORMAT,
            t,
            atlas_bytes,
        )?;
        Ok(Self {
            ctx,
            target,
            renderer,
            props: None,
            coverage: 0.0,
        })
    }

    /// [`HeadlessRenderer::render`] for a streamed terrain: `drawn` is what
    /// [`Terrain::frame`] wrote for `camera`.
    pub fn render_streamed(
        &mut self,
        camera: &Camera,
        t: &mut Terrain,
        drawn: &LodSelection,
        settings: &RenderSettings,
        lines: &[DebugLine],
    ) -> Result<(Vec<u8>, FrameStats), RenderError> {
        let stats = self.renderer.prepare_streamed(
            &self.ctx.device,
            &self.ctx.queue,
            camera,
            t,
            drawn,
            settings,
            lines,
        );
        self.draw(stats)
    }

    /// Draw `selection` seen from `camera` and read the frame back: RGBA8 (sRGB) rows,
    /// top to bottom.
    pub fn render(
        &mut self,
        camera: &Camera,
        selection: &LodSelection,
        settings: &RenderSettings,
        lines: &[DebugLine],
    ) -> Result<(Vec<u8>, FrameStats), RenderError> {
        let stats = self.renderer.prepare(
            &self.ctx.device,
            &self.ctx.queue,
            camera,
            selection,
            settings,
            lines,
        );
        self.draw(stats)
    }

    /// Draw props of `types` from now on (their meshes are made and uploaded here).
    pub fn enable_props(&mut self, types: &[PropType]) -> Result<(), RenderError> {
        let mut p = PropRenderer::new(&self.ctx.device, OFFSCREEN_FORMAT, DEPTH_FORMAT, types)?;
        p.set_fog_base(self.renderer.fog_base());
        self.props = Some(p);
        Ok(())
    }

    /// Upload the props the next frames draw: `lists` from
    /// [`PropField::cull`](crate::props::PropField::cull) for `camera` (positions
    /// relative to the terrain's `origin`). Nothing without
    /// [`HeadlessRenderer::enable_props`].
    pub fn prepare_props(
        &mut self,
        camera: &Camera,
        origin: glam::DVec3,
        settings: &RenderSettings,
        lists: &PropDrawList,
    ) -> Option<PropFrameStats> {
        let p = self.props.as_mut()?;
        Some(p.prepare(
            &self.ctx.device,
            &self.ctx.queue,
            camera,
            origin,
            settings,
            lists,
        ))
    }

    /// Record the prepared frame, submit it and read it back.
    fn draw(&mut self, stats: FrameStats) -> Result<(Vec<u8>, FrameStats), RenderError> {
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        let props = self.props.as_ref();
        self.target.render_pass(&mut enc, CLEAR_COLOR, |pass| {
            self.renderer.render(pass);
            if let Some(p) = props {
                p.render(pass);
            }
        });
        self.ctx.queue.submit([enc.finish()]);
        let mut rgba = self.target.read_rgba(&self.ctx.device, &self.ctx.queue)?;
        self.coverage = opaque(&mut rgba);
        Ok((rgba, stats))
    }

    /// Fraction of the last frame's pixels drawn over (terrain, skirts, props), in
    /// either look: the sky writes alpha 0 and everything else 1 before the readback
    /// makes the image opaque.
    pub fn last_coverage(&self) -> f64 {
        self.coverage
    }

    /// Light the terrain for `look`'s sun and light parameters (see
    /// [`TerrainRenderer::relight`]).
    pub fn relight(
        &mut self,
        terrain: &Terrain,
        look: &crate::look::LookSettings,
    ) -> Result<(), RenderError> {
        self.renderer
            .relight(&self.ctx.queue, terrain, look.sun, look.light)
    }

    /// Draw with `materials` and the user's `splat` maps (see
    /// [`TerrainRenderer::set_materials`]).
    pub fn set_materials(
        &mut self,
        materials: &crate::look::Materials,
        splat: Option<&crate::look::SplatMap>,
    ) -> Result<(), RenderError> {
        self.renderer
            .set_materials(&self.ctx.device, &self.ctx.queue, materials, splat)
    }
}

/// Count the pixels with alpha > 0 (drawn over the sky) and make every pixel opaque;
/// returns their fraction.
pub(crate) fn opaque(rgba: &mut [u8]) -> f64 {
    let px = rgba.len() / 4;
    let mut drawn = 0usize;
    for p in rgba.chunks_exact_mut(4) {
        drawn += (p[3] > 0) as usize;
        p[3] = 255;
    }
    if px == 0 {
        0.0
    } else {
        drawn as f64 / px as f64
    }
}

/// Write RGBA8 rows (top to bottom) as a PNG.
pub fn write_png(
    path: impl AsRef<Path>,
    rgba: &[u8],
    width: u32,
    height: u32,
) -> Result<(), RenderError> {
    let path = path.as_ref();
    let err = |message: String| RenderError::Write {
        path: path.display().to_string(),
        message,
    };
    let img = image::RgbaImage::from_raw(width, height, rgba.to_vec())
        .ok_or_else(|| err(format!("{} bytes is not {width}x{height} RGBA", rgba.len())))?;
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| err(e.to_string()))
}
