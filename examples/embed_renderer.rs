//! The terrain renderer inside a game's own wgpu frame: the game owns the device, the
//! targets and the render pass (here an offscreen colour + depth pair with its own
//! clear colour and a pass it would share with its other draws); Terrane only records
//! its draws into the pass it is given (`prepare` before the pass, `render` inside it).
//! The frame is read back and checked to show terrain, not only the game's clear
//! colour.
//!
//! Run: `cargo run --release --example embed_renderer` (needs a GPU adapter, e.g.
//! Mesa's lavapipe; CI runs it).

use glam::{DVec3, Vec3};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::render::{Readback, RenderSettings, TerrainRenderer};
use terrane::terrain::{LodSettings, Terrain};
use terrane::Camera;

const W: u32 = 320;
const H: u32 = 200;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The game's own device (any adapter; a real game has its window surface here).
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        ..Default::default()
    }))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("game"),
        required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
        ..Default::default()
    }))?;
    println!("adapter: {}", adapter.get_info().name);

    // The game's targets, in its own formats.
    let color_format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let depth_format = wgpu::TextureFormat::Depth32Float;
    let target = |format, usage| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some("game target"),
            size: wgpu::Extent3d {
                width: W,
                height: H,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let color = target(
        color_format,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
    );
    let depth = target(depth_format, wgpu::TextureUsages::RENDER_ATTACHMENT);

    // Terrane: the terrain and its renderer for those formats.
    let hf = Heightfield::generate(&GenerateParams::new(257, 257, 5))?;
    let terrain = Terrain::new(hf, 16)?;
    let mut renderer = TerrainRenderer::new(
        &device,
        &queue,
        color_format,
        depth_format,
        &terrain.heightfield().unwrap(),
        16,
    )?;
    // From above the south edge, looking north over the terrain.
    let (lo, hi) = terrain.heightfield().unwrap().height_range();
    let mut cam = Camera::look_at(
        DVec3::new(128.0, hi as f64 + 150.0, -150.0),
        DVec3::new(128.0, lo as f64, 160.0),
        Vec3::Y,
    );
    cam.viewport = glam::UVec2::new(W, H);
    let sel = terrain.select(&cam, &LodSettings::default())?;
    let stats = renderer.prepare(&device, &queue, &cam, &sel, &RenderSettings::default(), &[]);

    // The game's frame: its pass, its clear colour; Terrane draws into it.
    let sky = wgpu::Color {
        r: 0.9,
        g: 0.2,
        b: 0.9,
        a: 1.0,
    };
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let cv = color.create_view(&Default::default());
        let dv = depth.create_view(&Default::default());
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("game pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &cv,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(sky),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &dv,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        // ... the game's own draws would go here too ...
        // This game keeps its own sky (the clear colour), so it draws Terrane's terrain
        // without Terrane's sky pass (`render` draws both: `render_sky`, then
        // `render_terrain`).
        renderer.render_terrain(&mut pass);
    }
    let rb = Readback::encode(&device, &mut enc, &color, W, H);
    queue.submit([enc.finish()]);
    let rgba = rb.read(&device, false)?;
    // `EMBED_OUT=frame.png` keeps the frame to look at.
    if let Ok(p) = std::env::var("EMBED_OUT") {
        image::RgbaImage::from_raw(W, H, rgba.clone())
            .ok_or("frame size")?
            .save(p)?;
    }

    // The clear colour (magenta, sRGB-encoded) vs everything else.
    let is_sky = |p: &[u8]| p[0] > 200 && p[1] < 150 && p[2] > 200;
    let terrain_px = rgba.chunks(4).filter(|p| !is_sky(p)).count();
    let share = terrain_px as f64 / (W * H) as f64;
    println!(
        "{} nodes, {} instances, {} draw calls; {:.0}% of the frame is terrain",
        sel.stats.selected,
        stats.instances,
        stats.draw_calls,
        share * 100.0
    );
    if !(0.05..=0.995).contains(&share) {
        return Err(format!(
            "expected terrain and sky in the frame, got {:.1}% terrain",
            share * 100.0
        )
        .into());
    }
    Ok(())
}
