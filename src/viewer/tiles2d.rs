//! The 2D mode (`terrane tiles`): a Tiled map drawn by the GPU tile pass, hundreds of
//! physics sprites bouncing off its solid tiles, pan and zoom (whole steps for pixel
//! art), click to spawn, and the 2D budget panel.

use super::shell::{run_mode, Mode};
use super::window::WindowGpu;
use super::ViewerError;
use crate::math::Aabb2;
use crate::physics2d::{add_map_solids, BodyDesc, BodyHandle, Shape, World, WorldParams};
use crate::render::{Camera2, TileFrameStats, TileRenderer, DEPTH_FORMAT};
use crate::rng::SplitMix64;
use crate::spatial::{Broadphase, BroadphaseStats, HashParams, SpatialHash};
use crate::tiles::{
    sort_by_bottom, DrawStats, Layer, MapObject, Tile, TileQuad, TileScene, TiledMap,
};
use crate::ui::{tiles_window, FrameTimes, TilesPanelData, TilesPanelState};
use glam::Vec2;
use std::collections::HashSet;
use std::path::PathBuf;
use std::time::Instant;
use winit::event::WindowEvent;
use winit::event_loop::ActiveEventLoop;
use winit::keyboard::KeyCode;

/// How the 2D viewer starts.
#[derive(Clone, Debug)]
pub struct TilesViewerOptions {
    /// Render this many frames, write `screenshot` (if set) and exit.
    pub frames: Option<u32>,
    /// Where `frames` mode (and F12 without a path) writes the last frame.
    pub screenshot: Option<PathBuf>,
    /// Window size in pixels (default 1280×720).
    pub size: Option<(u32, u32)>,
    /// Sprites at the start (default 300).
    pub sprites: u32,
    /// The tile the sprites show (default: the map's first tile object, else the first
    /// tile of the first tileset).
    pub sprite_gid: Option<u32>,
    /// Seed of the sprites' start positions and velocities.
    pub seed: u64,
    /// Inputs to replay frame by frame (`key`, `move`, `button`, `wheel`,
    /// `screenshot`; see [`super::script`]).
    pub script: Option<super::script::Script>,
    /// Simulate every frame as this many seconds (deterministic runs).
    pub fixed_dt: Option<f32>,
    /// Write a JSON report ([`TilesReport`]) here at the end.
    pub report: Option<PathBuf>,
}

/// What a 2D run did, written as JSON by `--report`.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct TilesReport {
    /// Frames drawn.
    pub frames: u32,
    /// Sprites (physics bodies) at the end.
    pub sprites: u32,
    /// The camera at the end: world x, y of the top-left, zoom.
    pub camera: [f32; 3],
    /// FNV-1a of every sprite's position and velocity bits, in body order: equal
    /// hashes mean equal simulations.
    pub state_hash: String,
    /// Frame times as measured, milliseconds.
    pub frame_ms: super::ReportTimes,
    /// Messages (scripted actions the 2D viewer has no use for), in order.
    pub messages: Vec<String>,
}

impl Default for TilesViewerOptions {
    fn default() -> Self {
        Self {
            frames: None,
            screenshot: None,
            size: None,
            sprites: 300,
            sprite_gid: None,
            seed: 1,
            script: None,
            fixed_dt: None,
            report: None,
        }
    }
}

/// Fixed physics step, seconds.
const DT: f32 = 1.0 / 120.0;

struct Gpu {
    win: WindowGpu,
    renderer: TileRenderer,
}

struct App {
    opts: TilesViewerOptions,
    scene: TileScene,
    tiled: TiledMap,
    world: World<SpatialHash>,
    bodies: Vec<BodyHandle>,
    /// The static solid boxes (merged solid tiles), world pixels.
    solids: Vec<Aabb2>,
    /// The map objects' outlines (world pixels, before their layer's shift), whether
    /// each is closed, and the index of its layer.
    outlines: Vec<(Vec<[f32; 2]>, bool, usize)>,
    sprite: Tile,
    sprite_size: Vec2,
    bounds: Aabb2,
    rng: SplitMix64,
    gpu: Option<Gpu>,
    error: Option<ViewerError>,
    panel: TilesPanelState,
    cam: Camera2,
    keys: HashSet<KeyCode>,
    cursor: Option<(f64, f64)>,
    dragging: bool,
    sprite_quads: Vec<TileQuad>,
    draw: DrawStats,
    gpu_stats: TileFrameStats,
    broadphase: BroadphaseStats,
    physics_ms: f32,
    prepare_us: f32,
    accumulator: f32,
    times: FrameTimes,
    start: Instant,
    frames_drawn: u32,
    screenshot_requested: bool,
    report: TilesReport,
    clock: super::run::FrameClock,
}

/// Outline the map's objects over the map (egui's background layer, under the panel).
/// Each outline moves with its layer's offset and parallax, as the layer's sprites do.
fn paint_outlines(
    ctx: &egui::Context,
    outlines: &[(Vec<[f32; 2]>, bool, usize)],
    map: &crate::tiles::TileMap,
    cam: Camera2,
    view_centre: [f32; 2],
) {
    let ppp = ctx.pixels_per_point();
    let painter = ctx.layer_painter(egui::LayerId::background());
    let stroke = egui::Stroke::new(1.5, egui::Color32::from_rgb(255, 210, 60));
    for (pts, closed, layer) in outlines {
        let (offset, parallax) = map
            .layers
            .get(*layer)
            .map_or(([0.0; 2], [1.0; 2]), |l| l.placement());
        let shift = map.layer_shift(offset, parallax, view_centre);
        let to_screen = |p: &[f32; 2]| {
            egui::pos2(
                (p[0] + shift[0] - cam.x) * cam.zoom / ppp,
                (p[1] + shift[1] - cam.y) * cam.zoom / ppp,
            )
        };
        let screen: Vec<egui::Pos2> = pts.iter().map(to_screen).collect();
        match (screen.len(), closed) {
            (0, _) => {}
            (1, _) => {
                let c = screen[0];
                painter.circle_stroke(c, 4.0, stroke);
            }
            (_, true) => {
                painter.add(egui::Shape::closed_line(screen, stroke));
            }
            (_, false) => {
                painter.add(egui::Shape::line(screen, stroke));
            }
        }
    }
}

/// Next zoom in whole steps: …, 1/3, 1/2, 1, 2, 3, … (pixel-exact at every step ≥ 1).
fn step_zoom(z: f32, up: bool) -> f32 {
    let z = if z >= 1.0 {
        let n = z.round();
        if up {
            n + 1.0
        } else if n > 1.0 {
            n - 1.0
        } else {
            0.5
        }
    } else {
        let d = (1.0 / z).round();
        if up {
            if d <= 2.0 {
                1.0
            } else {
                1.0 / (d - 1.0)
            }
        } else {
            1.0 / (d + 1.0)
        }
    };
    z.clamp(1.0 / 16.0, 32.0)
}

impl App {
    /// Add up to `n` sprites around `at` (uniform in ±`spread`), skipping places inside
    /// solid tiles (up to 4n tries).
    fn spawn(&mut self, at: Vec2, n: u32, spread: Vec2) {
        let half = self.sprite_size * 0.5 - Vec2::splat(1.0);
        let (mut made, mut tries) = (0u32, 0u32);
        while made < n && tries < n.saturating_mul(4) {
            tries += 1;
            let p = at
                + Vec2::new(
                    self.rng.range_f32(-spread.x, spread.x),
                    self.rng.range_f32(-spread.y, spread.y),
                );
            let b = Aabb2::new(p - half, p + half);
            if self.solid_hit(&b) {
                continue;
            }
            let v = Vec2::new(
                self.rng.range_f32(-200.0, 200.0),
                self.rng.range_f32(-250.0, 50.0),
            );
            let desc = BodyDesc {
                velocity: v,
                restitution: self.panel.restitution,
                friction: 0.1,
                ..BodyDesc::dynamic(
                    Shape::Aabb {
                        half: half.max(Vec2::splat(0.5)),
                    },
                    p,
                )
            };
            if let Ok(h) = self.world.add_body(desc) {
                self.bodies.push(h);
                made += 1;
            }
        }
    }

    /// Whether `b` overlaps a static body (a solid rectangle).
    fn solid_hit(&self, b: &Aabb2) -> bool {
        self.solids.iter().any(|r| r.overlaps(b))
    }

    fn size(&self) -> (u32, u32) {
        self.gpu
            .as_ref()
            .map(|g| (g.win.config.width, g.win.config.height))
            .unwrap_or(self.opts.size.unwrap_or((1280, 720)))
    }

    fn fit_camera(&mut self) {
        let (w, h) = self.size();
        let ext = (self.bounds.max - self.bounds.min).max(Vec2::ONE);
        let fit = (w as f32 / ext.x).min(h as f32 / ext.y);
        let zoom = if fit >= 1.0 {
            fit.floor()
        } else {
            1.0 / (1.0 / fit).ceil()
        };
        let c = (self.bounds.min + self.bounds.max) * 0.5;
        self.cam = Camera2 {
            x: c.x - w as f32 / zoom * 0.5,
            y: c.y - h as f32 / zoom * 0.5,
            zoom,
        };
    }

    fn screen_to_world(&self, x: f64, y: f64) -> Vec2 {
        Vec2::new(
            self.cam.x + x as f32 / self.cam.zoom,
            self.cam.y + y as f32 / self.cam.zoom,
        )
    }

    fn zoom_at(&mut self, d: f32) {
        let (w, h) = self.size();
        let (sx, sy) = self.cursor.unwrap_or((w as f64 * 0.5, h as f64 * 0.5));
        let anchor = self.screen_to_world(sx, sy);
        let z = if self.panel.integer_zoom {
            step_zoom(self.cam.zoom, d > 0.0)
        } else {
            (self.cam.zoom * 1.1f32.powf(d)).clamp(1.0 / 16.0, 32.0)
        };
        self.cam.zoom = z;
        self.cam.x = anchor.x - sx as f32 / z;
        self.cam.y = anchor.y - sy as f32 / z;
    }

    /// One input, from the window (`ui`: egui took it) or a script.
    fn input(&mut self, ev: super::Input, ui: bool) {
        use super::script::ScriptButton;
        use super::Input;
        let over = |app: &mut App| {
            ui || match (&app.gpu, app.cursor) {
                (Some(g), Some((x, y))) => {
                    super::pointer_over_ui(g.win.egui_state.egui_ctx(), x, y)
                }
                _ => false,
            }
        };
        match ev {
            Input::Move(x, y) => {
                if let (true, Some((px, py))) = (self.dragging, self.cursor) {
                    self.cam.x -= (x - px) as f32 / self.cam.zoom;
                    self.cam.y -= (y - py) as f32 / self.cam.zoom;
                }
                self.cursor = Some((x, y));
            }
            Input::Button(ScriptButton::Left, true) => {
                if !over(self) {
                    if let Some((x, y)) = self.cursor {
                        let p = self.screen_to_world(x, y);
                        let n = self.panel.spawn_per_click;
                        self.spawn(p, n, self.sprite_size * 2.0);
                    }
                }
            }
            Input::Button(ScriptButton::Left, false) => {}
            Input::Button(_, down) => self.dragging = down && !over(self),
            Input::Wheel(d) => {
                if d != 0.0 && !over(self) {
                    self.zoom_at(d);
                }
            }
            Input::Key(code, down) => {
                if down && code == KeyCode::F12 {
                    self.screenshot_requested = true;
                }
                if down && !ui {
                    self.keys.insert(code);
                } else if !down {
                    self.keys.remove(&code);
                }
            }
        }
    }

    /// A scripted action, through the same input path as the window's.
    fn scripted(&mut self, a: super::script::ScriptAction) {
        use super::script::ScriptAction as A;
        use super::Input;
        match a {
            A::Key { code, down } => self.input(Input::Key(code, down), false),
            A::Move(x, y) => self.input(Input::Move(x, y), false),
            A::Button(b, down) => self.input(Input::Button(b, down), false),
            A::Wheel(d) => self.input(Input::Wheel(d), false),
            A::Screenshot(p) => {
                self.opts.screenshot = Some(p);
                self.screenshot_requested = true;
            }
            other => self.report.messages.push(format!(
                "{other:?}: not an action of the 2D viewer; ignored"
            )),
        }
    }

    fn finished_after(&self, drawn: u32) -> bool {
        super::run_over(self.opts.frames, self.opts.script.as_ref(), drawn)
    }

    fn write_report(&mut self) {
        let Some(path) = self.opts.report.clone() else {
            return;
        };
        let world = &self.world;
        let state = self
            .bodies
            .iter()
            .filter_map(|b| world.body(*b))
            .flat_map(|body| {
                let (p, v) = (body.position(), body.velocity());
                [p.x, p.y, v.x, v.y]
            });
        let hash = super::run::bits_hash(state);
        self.report.frames = self.frames_drawn;
        self.report.sprites = self.bodies.len() as u32;
        self.report.camera = [self.cam.x, self.cam.y, self.cam.zoom];
        self.report.state_hash = hash;
        self.report.frame_ms = super::ReportTimes::of(&self.clock.measured_ms);
        if let Err(e) = super::run::write_report(&path, &self.report) {
            self.error = Some(ViewerError::Terrain(e));
        }
    }

    /// Draw one frame; true when the last of `--frames` was drawn (or the script is
    /// over).
    fn draw_frame(&mut self) -> bool {
        let dt = self
            .clock
            .tick(self.frames_drawn, &mut self.times, self.opts.fixed_dt);
        for a in super::run::actions_at(self.opts.script.as_ref(), self.frames_drawn) {
            self.scripted(a);
        }
        // Pan with the keys.
        let speed = 600.0 / self.cam.zoom * dt;
        let k = |c: &[KeyCode]| c.iter().any(|c| self.keys.contains(c)) as i32 as f32;
        self.cam.x += speed
            * (k(&[KeyCode::KeyD, KeyCode::ArrowRight]) - k(&[KeyCode::KeyA, KeyCode::ArrowLeft]));
        self.cam.y += speed
            * (k(&[KeyCode::KeyS, KeyCode::ArrowDown]) - k(&[KeyCode::KeyW, KeyCode::ArrowUp]));
        if self.panel.integer_zoom && self.cam.zoom >= 1.0 {
            // Whole screen pixels per map pixel and a camera on whole screen pixels:
            // every texel is drawn as the same square.
            self.cam.zoom = self.cam.zoom.round();
            self.cam.x = (self.cam.x * self.cam.zoom).round() / self.cam.zoom;
            self.cam.y = (self.cam.y * self.cam.zoom).round() / self.cam.zoom;
        }
        // Physics at a fixed step.
        let t0 = Instant::now();
        if self.panel.simulate {
            self.world.set_gravity(Vec2::new(0.0, self.panel.gravity));
            self.accumulator = (self.accumulator + dt).min(4.0 * DT);
            while self.accumulator >= DT {
                if let Err(e) = self.world.step(DT) {
                    self.error = Some(ViewerError::Terrain(format!("physics: {e}")));
                    return false;
                }
                self.accumulator -= DT;
            }
            // Sprites that left the map far behind are removed.
            let far = Aabb2::new(
                self.bounds.min - Vec2::splat(4000.0),
                self.bounds.max + Vec2::splat(4000.0),
            );
            let world = &mut self.world;
            self.bodies.retain(|h| {
                let keep = world
                    .body(*h)
                    .is_some_and(|b| far.distance(b.position()) == 0.0);
                if !keep {
                    let _ = world.remove_body(*h);
                }
                keep
            });
        }
        self.physics_ms = t0.elapsed().as_secs_f32() * 1000.0;
        self.broadphase = self.world.broadphase().stats();
        // The frame: the map (tile-layer chunks from the renderer's GPU pool, the rest
        // rebuilt per frame), then the game's sprites.
        let (w, h) = self.size();
        let t1 = Instant::now();
        let time_ms = self.start.elapsed().as_millis() as u64;
        self.scene.sort_sprites_by_y = self.panel.sort_sprites;
        self.sprite_quads.clear();
        let half = self.sprite_size * 0.5;
        for b in &self.bodies {
            if let Some(body) = self.world.body(*b) {
                let p = body.position() - half;
                if let Some(q) = self.scene.sprite_quad(self.sprite, p.x, p.y, time_ms) {
                    self.sprite_quads.push(q);
                }
            }
        }
        if self.panel.sort_sprites {
            sort_by_bottom(&mut self.sprite_quads);
        }
        let last = self.finished_after(self.frames_drawn + 1);
        let Some(g) = self.gpu.as_mut() else {
            return false;
        };
        match g.renderer.prepare_scene(
            &g.win.device,
            &g.win.queue,
            self.cam,
            (w, h),
            &mut self.scene,
            time_ms,
            &[&self.sprite_quads],
        ) {
            Ok(f) => {
                self.draw = f.draw;
                self.gpu_stats = f.gpu;
            }
            Err(e) => {
                self.error = Some(e.into());
                return false;
            }
        }
        self.prepare_us = t1.elapsed().as_secs_f32() * 1e6;
        let Some(surface_tex) = g.win.acquire() else {
            return false;
        };
        let tview = surface_tex.texture.create_view(&Default::default());
        let mut enc = g.win.device.create_command_encoder(&Default::default());
        {
            let mut pass = g
                .win
                .scene_pass(&mut enc, &tview, crate::render::CLEAR_COLOR);
            g.renderer.render(&mut pass);
        }
        let adapter = g.win.adapter_name.clone();
        let data = TilesPanelData {
            draw: &self.draw,
            gpu: &self.gpu_stats,
            broadphase: &self.broadphase,
            sprites: self.bodies.len() as u32,
            solids: self.solids.len() as u32,
            physics_ms: self.physics_ms,
            prepare_us: self.prepare_us,
            times: &self.times,
            camera: (self.cam.x, self.cam.y, self.cam.zoom),
            adapter: &adapter,
        };
        let panel = &mut self.panel;
        let (outlines, cam, map) = (&self.outlines, self.cam, &self.scene.map);
        let (w, h) = (g.win.config.width, g.win.config.height);
        let centre = [
            cam.x + w as f32 / cam.zoom * 0.5,
            cam.y + h as f32 / cam.zoom * 0.5,
        ];
        let extra = g.win.egui_pass(&mut enc, &tview, |ctx| {
            if panel.show_objects {
                paint_outlines(ctx, outlines, map, cam, centre);
            }
            tiles_window(ctx, panel, &data)
        });
        self.frames_drawn += 1;
        let want_shot = self.screenshot_requested || (last && self.opts.screenshot.is_some());
        self.screenshot_requested = false;
        let path = want_shot.then(|| {
            self.opts.screenshot.clone().unwrap_or_else(|| {
                PathBuf::from(format!("terrane-tiles-{}.png", self.frames_drawn))
            })
        });
        match g
            .win
            .submit_and_present(enc, extra, surface_tex, path.as_deref())
        {
            Ok(Some(c)) if c > 0.0 => {
                println!(
                "screenshot: {} ({:.1}% of pixels drawn; {} sprites, {} tiles, {} visible chunks)",
                path.as_deref().map(|p| p.display().to_string()).unwrap_or_default(),
                c * 100.0,
                self.bodies.len(),
                self.draw.tiles,
                self.draw.visible_chunks
            )
            }
            Ok(Some(_)) => {
                self.error = Some(ViewerError::Terrain(
                    "the 2D frame is only the clear colour".into(),
                ))
            }
            Ok(None) => {}
            Err(e) => self.error = Some(e.into()),
        }
        if last {
            self.write_report();
        }
        last
    }
}

impl Mode for App {
    fn open(&mut self, el: &ActiveEventLoop) -> Result<(), ViewerError> {
        let size = self.opts.size.unwrap_or((1280, 720));
        let win = WindowGpu::new(el, "Terrane 2D", size)?;
        let atlases = self
            .tiled
            .loaded_atlases()
            .map_err(|e| ViewerError::Terrain(e.to_string()))?;
        let renderer = TileRenderer::new(
            &win.device,
            &win.queue,
            &atlases,
            win.config.format,
            Some(DEPTH_FORMAT),
        )?;
        self.gpu = Some(Gpu { win, renderer });
        self.fit_camera();
        Ok(())
    }

    fn window(&mut self) -> Option<&mut WindowGpu> {
        self.gpu.as_mut().map(|g| &mut g.win)
    }

    fn frame(&mut self) -> bool {
        self.draw_frame()
    }

    fn take_error(&mut self) -> Option<ViewerError> {
        self.error.take()
    }

    fn event(&mut self, event: WindowEvent, consumed: bool) {
        if let Some((input, egui_may_take)) = super::Input::of(&event) {
            self.input(input, consumed && egui_may_take);
        }
    }
}

/// Open the 2D viewer on a Tiled map whose tilesets carry their pixels (from
/// [`crate::tiles::open_map`]); run until the window closes or `frames` are drawn.
/// Tiles whose tileset marks them `solid` become static boxes for the sprites.
pub fn run_tiles(tiled: TiledMap, opts: TilesViewerOptions) -> Result<(), ViewerError> {
    let bad = |e: String| ViewerError::Terrain(e);
    tiled.loaded_atlases().map_err(|e| bad(e.to_string()))?;
    let scene =
        TileScene::new(tiled.map.clone(), &tiled.tilesets).map_err(|e| bad(e.to_string()))?;
    let map = &tiled.map;
    let (tw, th) = (map.tile_width, map.tile_height);
    // Map bounds (world pixels).
    let mut bounds: Option<Aabb2> = None;
    for l in &map.layers {
        if let Layer::Tiles(l) = l {
            for (p, _) in l.tiles() {
                let (x, y) = map.tile_to_world(p);
                let b = Aabb2::new(Vec2::new(x, y), Vec2::new(x + tw as f32, y + th as f32));
                bounds = Some(bounds.map_or(b, |a| a.union(&b)));
            }
        }
    }
    let bounds = bounds.unwrap_or(Aabb2::new(Vec2::ZERO, Vec2::new(640.0, 480.0)));
    let sprite = opts
        .sprite_gid
        .map(Tile::new)
        .or_else(|| {
            map.layers.iter().find_map(|l| match l {
                Layer::Objects(l) => l.objects.iter().find_map(MapObject::tile),
                _ => None,
            })
        })
        .or_else(|| scene.tilesets().first().map(|s| Tile::new(s.first_gid)))
        .ok_or_else(|| bad("the map has no tileset to draw sprites with".into()))?;
    let q = scene
        .sprite_quad(sprite, 0.0, 0.0, 0)
        .ok_or_else(|| bad(format!("sprite gid {} is in no tileset", sprite.gid)))?;
    let sprite_size = Vec2::new(q.size[0] as f32, q.size[1] as f32);
    let cell = (sprite_size.max_element() * 2.0).max(8.0);
    let hash = SpatialHash::new(HashParams {
        cell_size: cell,
        max_cells_per_object: 256,
    })
    .map_err(|e| bad(e.to_string()))?;
    let mut world = World::new(
        WorldParams {
            gravity: Vec2::new(0.0, 300.0),
            max_substeps: 8,
        },
        hash,
    )
    .map_err(|e| bad(e.to_string()))?;
    // Tiles whose tileset marks them `solid` become static boxes.
    let rects: Vec<Aabb2> = add_map_solids(&mut world, map, scene.tilesets(), "solid")
        .map_err(|e| bad(e.to_string()))?
        .into_iter()
        .map(|(_, r)| r)
        .collect();
    let outlines = map
        .layers
        .iter()
        .enumerate()
        .filter_map(|(i, l)| match l {
            Layer::Objects(l) if l.visible => Some(l.objects.iter().map(move |o| (i, o))),
            _ => None,
        })
        .flatten()
        .filter(|(_, o)| o.visible)
        .map(|(i, o)| {
            // A tile object turns about its tileset's anchor.
            let iso = map.orientation == crate::tiles::Orientation::Isometric;
            let anchor = o
                .tile()
                .and_then(|t| scene.tilesets().iter().find(|s| s.local(t.gid).is_some()))
                .map_or(crate::tiles::ObjectAlignment::Unspecified, |s| {
                    s.object_alignment
                })
                .fraction(iso);
            (o.outline_about(32, anchor), o.outline_closed(), i)
        })
        .collect();
    let mut app = App {
        rng: SplitMix64::new(opts.seed),
        opts,
        scene,
        tiled,
        world,
        bodies: Vec::new(),
        solids: rects,
        outlines,
        sprite,
        sprite_size,
        bounds,
        gpu: None,
        error: None,
        panel: TilesPanelState::default(),
        cam: Camera2 {
            x: 0.0,
            y: 0.0,
            zoom: 1.0,
        },
        keys: HashSet::new(),
        cursor: None,
        dragging: false,
        sprite_quads: Vec::new(),
        draw: DrawStats::default(),
        gpu_stats: TileFrameStats::default(),
        broadphase: BroadphaseStats::default(),
        physics_ms: 0.0,
        prepare_us: 0.0,
        accumulator: 0.0,
        times: FrameTimes::new(300),
        start: Instant::now(),
        frames_drawn: 0,
        screenshot_requested: false,
        report: TilesReport::default(),
        clock: super::run::FrameClock::new(),
    };
    let n = app.opts.sprites;
    let c = (bounds.min + bounds.max) * 0.5;
    app.spawn(c, n, (bounds.max - bounds.min) * 0.5);
    run_mode(app).map(|_| ())
}
