//! `terrane render`: one frame offscreen, of a terrain in memory or streamed from a
//! file, with props when asked.

use crate::args::*;
use crate::terrain::{
    explicit_camera, hf_of, load, open_streamed, pick_camera, settings, stream_source,
};
use crate::Res;
use glam::UVec2;
use terrane::stream::TiffSourceOptions;
use terrane::terrain::Terrain;

/// `render` of a streamed file: the first complete frame (every selected node's pages
/// loaded) for `--camera`, or frame `--frame` of the `bench stream` flight.
fn render_streamed(
    a: &RenderArgs,
    path: &std::path::Path,
    tiff: &TiffSourceOptions,
    rs: &terrane::render::RenderSettings,
) -> Res<()> {
    use terrane::debug::node_box_lines;
    use terrane::render::{write_png, GpuContext, HeadlessRenderer};
    let mut t = open_streamed(path, tiff, a.terrain.leaf_size, &a.stream, usize::MAX)?;
    let v = &a.view;
    let cfg = terrane::bench::StreamBenchConfig {
        viewport: UVec2::new(v.width, v.height),
        fov_y: v.fov.to_radians(),
        far: v.far,
        seed: a.terrain.seed,
        ..Default::default()
    };
    let cam = match explicit_camera(&a.cam, v)? {
        Some(c) => c,
        None => terrane::bench::flight_camera(&t, &cfg, a.cam.frame as f64 / cfg.fps),
    };
    let ls = settings(v);
    let mut drawn = terrane::terrain::LodSelection::default();
    let mut settled = false;
    for _ in 0..1000 {
        if t.frame(&cam, &ls, &mut drawn)?.fallback_nodes == 0 {
            settled = true;
            break;
        }
        t.cache_mut().wait_idle();
    }
    for e in t.cache_mut().take_errors() {
        eprintln!("terrane: warning: {e}");
    }
    if !settled {
        eprintln!("terrane: warning: some pages never loaded; drawn from coarser levels");
    }
    let ctx = GpuContext::headless(false)?;
    let adapter = ctx.adapter_name();
    let mut r =
        HeadlessRenderer::new_streamed(ctx, &t, v.width, v.height, a.stream.atlas_mib << 20)?;
    if a.look.custom_materials() {
        r.set_materials(&a.look.materials()?, a.look.splat_map()?.as_ref())?;
    }
    let mut lines = Vec::new();
    if a.boxes {
        let (cx, cz) = t.tree().cells();
        let sp = t.tree().spacing();
        node_box_lines(&drawn, (cx as f32 * sp, cz as f32 * sp), &mut lines);
    }
    let props = if a.props {
        Some(render_props(&mut r, &mut t, &cam, rs, a.terrain.seed)?)
    } else {
        None
    };
    let (rgba, fs) = r.render_streamed(&cam, &mut t, &drawn, rs, &lines)?;
    write_png(&a.out, &rgba, v.width, v.height)?;
    let [lo, hi] = t.tree().min_max(t.tree().root());
    print_look(&rs.look, (lo, hi));
    print_props(props);
    let cover = r.last_coverage();
    println!(
        "{}: {}x{} on {adapter}, streamed {}: {} nodes, {} instances, {} draw calls, {} triangles, {} pages ({} uploaded, {} missing), {:.1}% of pixels drawn",
        a.out.display(),
        v.width,
        v.height,
        path.display(),
        drawn.nodes.len(),
        fs.instances,
        fs.draw_calls,
        fs.triangles,
        fs.pages,
        fs.page_uploads,
        fs.pages_missing,
        cover * 100.0
    );
    if fs.pages_missing > 0 {
        return Err(format!(
            "{} pages did not fit the {} MiB GPU page atlas: raise --atlas-mib",
            fs.pages_missing, a.stream.atlas_mib
        )
        .into());
    }
    if cover == 0.0 {
        return Err(
            "the frame is only sky: the camera sees no terrain (see --camera / --frame)".into(),
        );
    }
    Ok(())
}

/// Scatter the default props around `cam` (every chunk within their radius, its pages
/// loaded first), cull them for `cam` and upload them to `r`.
fn render_props(
    r: &mut terrane::render::HeadlessRenderer,
    t: &mut Terrain,
    cam: &terrane::Camera,
    rs: &terrane::render::RenderSettings,
    seed: u64,
) -> Res<(
    terrane::render::PropFrameStats,
    terrane::props::PropCullStats,
)> {
    use terrane::props::{PropDrawList, PropField, PropParams};
    let params = PropParams {
        seed,
        chunks_per_frame: 64,
        ..Default::default()
    };
    let mut field = PropField::new(params, t)?;
    let eye = cam.local_position(t.origin());
    for _ in 0..1000 {
        let st = field.update(t, eye)?;
        if st.waiting == 0 && st.generated == 0 {
            break;
        }
        t.cache_mut().wait_idle();
    }
    let f = terrane::math::Frustum::from_view_projection(cam.view_projection(t.origin()));
    let mut lists = PropDrawList::default();
    let cull = field.cull(&f, eye, &mut lists);
    r.enable_props(&field.params().types)?;
    let st = r
        .prepare_props(cam, t.origin(), rs, &lists)
        .ok_or("the props renderer is not set up")?;
    Ok((st, cull))
}

/// The look line: which look, the sun, the water.
fn print_look(l: &terrane::look::LookSettings, (lo, hi): (f32, f32)) {
    if l.debug {
        println!("look: debug (plain shading); heights {lo:.1}-{hi:.1} m");
        return;
    }
    println!(
        "look: game; heights {lo:.1}-{hi:.1} m; sun azimuth {:.0}°, elevation {:.0}°; {}; fog {}, shadows {}",
        l.sun.azimuth_deg,
        l.sun.elevation_deg,
        l.water
            .map_or("no water".to_string(), |w| format!("water at {:.1} m", w.level_m)),
        if l.fog.is_some() { "on" } else { "off" },
        if l.shadows { "on" } else { "off" },
    );
}

fn print_props(
    p: Option<(
        terrane::render::PropFrameStats,
        terrane::props::PropCullStats,
    )>,
) {
    if let Some((st, cull)) = p {
        println!(
            "props: {} mesh, {} simplified, {} billboards in {} draw calls, {} triangles; culled in {:.0} µs",
            st.instances[0], st.instances[1], st.instances[2], st.draw_calls, st.triangles, cull.us
        );
    }
}

pub fn run_render(a: &RenderArgs) -> Res<()> {
    use terrane::debug::node_box_lines;
    use terrane::render::{write_png, GpuContext, HeadlessRenderer, RenderSettings, ShadeMode};
    let rs = RenderSettings {
        mode: match a.shade {
            Shade::Shaded => ShadeMode::Shaded,
            Shade::Lod => ShadeMode::LodColors,
        },
        wireframe: a.wireframe,
        morph: !a.no_morph,
        ..RenderSettings::default()
    };
    if let Some((path, tiff)) = stream_source(&a.terrain, &a.stream)? {
        let rs = RenderSettings {
            look: a.look.settings(None)?,
            ..rs
        };
        return render_streamed(a, &path, &tiff, &rs);
    }
    let (hf, name) = load(&a.terrain)?;
    let procedural = a.terrain.heightmap.is_none().then(|| hf.height_range());
    let rs = RenderSettings {
        look: a.look.settings(procedural)?,
        ..rs
    };
    let mut terrain = Terrain::new(hf, a.terrain.leaf_size)?;
    let v = &a.view;
    let cam = pick_camera(&a.cam, v, &terrain, a.terrain.seed)?;
    let sel = terrain.select(&cam, &settings(v))?;
    let ctx = GpuContext::headless(false)?;
    let adapter = ctx.adapter_name();
    let mut r = HeadlessRenderer::new(ctx, &terrain, v.width, v.height)?;
    if rs.look.sun != r.renderer.lit_sun() || rs.look.light != r.renderer.lit_params() {
        r.relight(&terrain, &rs.look)?;
    }
    if a.look.custom_materials() {
        r.set_materials(&a.look.materials()?, a.look.splat_map()?.as_ref())?;
    }
    let mut lines = Vec::new();
    if a.boxes {
        node_box_lines(&sel, hf_of(&terrain)?.extent(), &mut lines);
    }
    let props = if a.props {
        Some(render_props(
            &mut r,
            &mut terrain,
            &cam,
            &rs,
            a.terrain.seed,
        )?)
    } else {
        None
    };
    let (rgba, fs) = r.render(&cam, &sel, &rs, &lines)?;
    write_png(&a.out, &rgba, v.width, v.height)?;
    print_look(&rs.look, hf_of(&terrain)?.height_range());
    print_props(props);
    let cover = r.last_coverage();
    println!(
        "{}: {}x{} on {adapter}, terrain {name}: {} nodes, {} instances, {} draw calls, {} triangles, {:.1}% of pixels drawn",
        a.out.display(),
        v.width,
        v.height,
        sel.stats.selected,
        fs.instances,
        fs.draw_calls,
        fs.triangles,
        cover * 100.0
    );
    if cover == 0.0 {
        return Err(
            "the frame is only sky: the camera sees no terrain (see --camera / --frame)".into(),
        );
    }
    Ok(())
}
