// The terrain pass's vertex stage, shared by every host of it: Terrane's renderer
// (appended to terrain.wgsl) and the Bevy plugin (terrane_bevy's terrain.wgsl). The
// host declares the bindings this reads, in its own groups:
//   g: Globals (uniform), atlas: texture_2d_array<f32> (height pages, R32Float),
//   table: array<u32> (storage, the page table), levels: Levels (uniform),
//   light_atlas: texture_2d_array<f32> (light pages; read only when asked).
// One quarter-patch grid mesh is instanced once per drawn quadrant of every selected
// node (terrain::draw::PatchInstance); heights come from height pages found through a
// page table (textureLoad at sample coordinates, no filtering needed); a node of level
// k reads source level min(k, coarsest); CDLOD morphing moves odd grid vertices onto
// their even neighbours as the camera distance crosses the node's morph range, so a
// node at the end of its range matches the next coarser level exactly.
// The Rust side of these structs: terrain::draw::{DrawGlobals, level_records}.

struct Globals {
    view_proj: mat4x4<f32>,
    // xyz: camera position, terrain-local metres.
    camera: vec4<f32>,
    // xyz: unit vector towards the light.
    light: vec4<f32>,
    // x: sample spacing (m), y: lowest height, z: highest height, w: morph on (1) / off (0).
    params: vec4<f32>,
    // x, y: level-0 samples along X and Z; z: debug mode (0 shaded, 1 LOD colours);
    // w: the coarsest source level.
    dims: vec4<u32>,
    // x, y: samples per page along X and Z; z, w: their log2 when both are powers of
    // two (0: not).
    pages: vec4<u32>,
    // x: pixels per metre at 1 m (the projection's scale); y: quarter-patch side in
    // grid quads; z, w: wireframe fade (1 on) and unused.
    extra: vec4<f32>,
};

// One source level: x: its first entry in `table`, y: tiles along X, z, w: samples
// along X and Z.
struct Levels {
    l: array<vec4<u32>, 32>,
};

struct VsIn {
    // Grid vertex of the quarter patch, 0..=leaf/2 on each axis; bit 16 of x marks a
    // skirt vertex (hanging below the edge vertex at the same grid position down to
    // `skirt_floor`).
    @location(0) grid: vec2<u32>,
    // Sample coordinates of the node's min corner.
    @location(1) node_sample: vec2<u32>,
    // Offset of this quadrant within the node's patch, in patch quads.
    @location(2) quadrant: vec2<u32>,
    // Morph start / end distances (m); both > 1e30 means no morphing.
    @location(3) morph: vec2<f32>,
    // LOD level (a patch quad spans 2^level samples).
    @location(4) level: u32,
    // Height the node's skirt hangs down to (metres; huge: no skirt).
    @location(5) skirt_floor: f32,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) height: f32,
    @location(2) @interpolate(flat) level: u32,
    @location(3) morph_k: f32,
    // Terrain-local position (m).
    @location(4) pos: vec3<f32>,
    // x: sun visibility, y: ambient (light pages), z: curvature, w: 1 on a skirt's
    // lower vertices.
    @location(5) extra: vec4<f32>,
    // 1 on the quarter patch's border vertices (the wireframe's patch edges).
    @location(6) edge: f32,
};

// Texel (xy) and layer (z) of sample `p` of source level `l` (clamped to the level),
// through the page table: pages carry no border, each fetch finds its own page. The
// light pages share the height pages' slots.
fn page_texel(l: u32, p: vec2<i32>) -> vec3<u32> {
    let li = levels.l[l];
    let q = vec2<u32>(clamp(p, vec2<i32>(0, 0), vec2<i32>(li.zw) - vec2<i32>(1, 1)));
    var t: vec2<u32>;
    var local: vec2<u32>;
    if (g.pages.z != 0u) {
        t = q >> g.pages.zw;
        local = q & (g.pages.xy - vec2<u32>(1u, 1u));
    } else {
        t = q / g.pages.xy;
        local = q % g.pages.xy;
    }
    let e = table[li.x + t.y * li.y + t.x];
    let origin = vec2<u32>(e & 1023u, (e >> 10u) & 1023u) * g.pages.xy;
    return vec3<u32>(origin + local, e >> 20u);
}

// Height of sample `p` of source level `l`.
fn height_at(l: u32, p: vec2<i32>) -> f32 {
    let c = page_texel(l, p);
    return textureLoad(atlas, c.xy, i32(c.z), 0).r;
}

// Normal (xyz) and curvature (w: how far the sample lies below the mean of its four
// neighbours `c` samples away, per metre of their spacing) at sample `p` of level
// `l` (height `h`), its samples `sp` metres apart.
fn shape_at(l: u32, p: vec2<i32>, h: f32, c: i32, sp: f32) -> vec4<f32> {
    let e = height_at(l, p + vec2<i32>(c, 0));
    let w = height_at(l, p - vec2<i32>(c, 0));
    let s = height_at(l, p + vec2<i32>(0, c));
    let n = height_at(l, p - vec2<i32>(0, c));
    let d = f32(c) * sp;
    let normal = normalize(vec3<f32>(w - e, 2.0 * d, n - s));
    return vec4<f32>(normal, ((e + w + s + n) * 0.25 - h) / d);
}

// The vertex of grid vertex `v.grid` of instance `v`; `want_light`: read the light
// pages too (into `extra.xy`; else 1, 1). `clip` is `g.view_proj` times the
// terrain-local position `pos`.
fn terrain_vertex(v: VsIn, want_light: bool) -> VsOut {
    // A node of tree level k is a grid of every 2^k-th sample: source level
    // l = min(k, coarsest) holds them (l < k only past the coarsest overview).
    let l = min(v.level, g.dims.w);
    let step = f32(1u << v.level);
    let is_skirt = (v.grid.x & 0x10000u) != 0u;
    let gi = vec2<f32>(vec2<u32>(v.grid.x & 0xffffu, v.grid.y) + v.quadrant);
    let hi = vec2<f32>(g.dims.xy) - vec2<f32>(1.0, 1.0);
    // Unmorphed sample position (clamped: nodes crossing the far edge are clipped).
    let s = min(vec2<f32>(v.node_sample) + gi * step, hi);
    let ps = vec2<i32>(vec2<u32>(s) >> vec2<u32>(l, l));
    // One table lookup for the height and the light of a vertex; the light only when
    // the game look shades with it.
    let c0 = page_texel(l, ps);
    let h0 = textureLoad(atlas, c0.xy, i32(c0.z), 0).r;
    let sp = g.params.x;
    let spl = sp * f32(1u << l);
    let d = distance(vec3<f32>(s.x * sp, h0, s.y * sp), g.camera.xyz);
    var k = 0.0;
    if (g.params.w > 0.5 && v.morph.x < 1e30) {
        k = clamp((d - v.morph.x) / max(v.morph.y - v.morph.x, 1e-6), 0.0, 1.0);
    }
    // Odd patch coordinates (in the node's grid) move towards the even neighbour below.
    let odd = fract(gi * 0.5) * 2.0;
    let dst = min(vec2<f32>(v.node_sample) + (gi - odd) * step, hi);
    let pd = vec2<i32>(vec2<u32>(dst) >> vec2<u32>(l, l));
    let c1 = page_texel(l, pd);
    let h1 = textureLoad(atlas, c1.xy, i32(c1.z), 0).r;
    let sm = mix(s, dst, k);
    let h = mix(h0, h1, k);
    // The normal of this level, morphed into the next coarser level's (its samples
    // are every other one of this level's while l < coarsest) so shading is
    // continuous where a node meets its coarser neighbour.
    var sh = shape_at(l, ps, h0, 1, spl);
    var lit = vec2<f32>(1.0, 1.0);
    if (want_light) {
        lit = textureLoad(light_atlas, c0.xy, i32(c0.z), 0).rg;
    }
    if (k > 0.0) {
        let c = select(1, 2, v.level < g.dims.w);
        let sd = shape_at(l, pd, h1, c, spl);
        sh = vec4<f32>(normalize(mix(sh.xyz, sd.xyz, k)), mix(sh.w, sd.w, k));
        if (want_light) {
            lit = mix(lit, textureLoad(light_atlas, c1.xy, i32(c1.z), 0).rg, k);
        }
    }
    var out: VsOut;
    let y = select(h, min(h, v.skirt_floor), is_skirt);
    out.clip = g.view_proj * vec4<f32>(sm.x * sp, y, sm.y * sp, 1.0);
    out.normal = sh.xyz;
    out.height = h;
    out.level = v.level;
    out.morph_k = k;
    out.pos = vec3<f32>(sm.x * sp, y, sm.y * sp);
    out.extra = vec4<f32>(lit, sh.w, select(0.0, 1.0, is_skirt && v.skirt_floor < h));
    let half = g.extra.y;
    let gx = f32(v.grid.x & 0xffffu);
    let gy = f32(v.grid.y);
    out.edge = select(0.0, 1.0, gx == 0.0 || gy == 0.0 || gx == half || gy == half);
    return out;
}
