// Terrain pass: one quarter-patch grid mesh, instanced once per drawn quadrant of every
// selected node. Heights come from height pages in an R32Float texture array found
// through a page table (textureLoad at sample coordinates, no filtering needed); a
// node of level k reads source level min(k, coarsest); CDLOD morphing moves odd grid vertices onto their
// even neighbours as the camera distance crosses the node's morph range, so a node at
// the end of its range matches the next coarser level exactly (no cracks, no popping).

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
};

// One source level: x: its first entry in `table`, y: tiles along X, z, w: samples
// along X and Z.
struct Levels {
    l: array<vec4<u32>, 32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
// Height pages, in page cells of pages.xy texels.
@group(0) @binding(1) var atlas: texture_2d_array<f32>;
// Per tile of every level (level by level, row-major): where its page is, packed: page
// cell column in bits 0-9, row in bits 10-19, layer in bits 20-31.
@group(0) @binding(2) var<storage, read> table: array<u32>;
@group(0) @binding(3) var<uniform> levels: Levels;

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
};

// Height of sample `p` of source level `l` (clamped to the level), through the page
// table: pages carry no border, each fetch finds its own page.
fn height_at(l: u32, p: vec2<i32>) -> f32 {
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
    return textureLoad(atlas, origin + local, i32(e >> 20u), 0).r;
}

// Normal at sample `p` of level `l` from its neighbours `c` samples away (spacing
// `sp` between samples of that level).
fn normal_at(l: u32, p: vec2<i32>, c: i32, sp: f32) -> vec3<f32> {
    let dx = height_at(l, p + vec2<i32>(c, 0)) - height_at(l, p - vec2<i32>(c, 0));
    let dz = height_at(l, p + vec2<i32>(0, c)) - height_at(l, p - vec2<i32>(0, c));
    return normalize(vec3<f32>(-dx, 2.0 * f32(c) * sp, -dz));
}

fn terrain_vertex(v: VsIn) -> VsOut {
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
    let h0 = height_at(l, ps);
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
    let h1 = height_at(l, pd);
    let sm = mix(s, dst, k);
    let h = mix(h0, h1, k);
    // The normal of this level, morphed into the next coarser level's (its samples
    // are every other one of this level's while l < coarsest) so shading is
    // continuous where a node meets its coarser neighbour.
    var n = normal_at(l, ps, 1, spl);
    if (k > 0.0) {
        let c = select(1, 2, v.level < g.dims.w);
        n = normalize(mix(n, normal_at(l, pd, c, spl), k));
    }
    var out: VsOut;
    let y = select(h, min(h, v.skirt_floor), is_skirt);
    out.clip = g.view_proj * vec4<f32>(sm.x * sp, y, sm.y * sp, 1.0);
    out.normal = n;
    out.height = h;
    out.level = v.level;
    out.morph_k = k;
    return out;
}

@vertex
fn vs_main(v: VsIn) -> VsOut {
    return terrain_vertex(v);
}

fn lod_colour(level: u32) -> vec3<f32> {
    // `debug::level_color`'s palette (the top-down map's), divided by 255.
    var p = array<vec3<f32>, 8>(
        vec3<f32>(0.902, 0.157, 0.157),
        vec3<f32>(0.941, 0.549, 0.118),
        vec3<f32>(0.941, 0.863, 0.157),
        vec3<f32>(0.275, 0.784, 0.275),
        vec3<f32>(0.157, 0.784, 0.824),
        vec3<f32>(0.196, 0.392, 0.902),
        vec3<f32>(0.588, 0.275, 0.863),
        vec3<f32>(0.863, 0.314, 0.706),
    );
    return p[level % 8u];
}

@fragment
fn fs_main(i: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(i.normal);
    let light = max(dot(n, g.light.xyz), 0.0) * 0.8 + 0.25;
    var base: vec3<f32>;
    if (g.dims.z == 1u) {
        base = lod_colour(i.level);
    } else {
        // Height and slope colouring: grass low, earth and rock on slopes, snow high.
        let t = clamp((i.height - g.params.y) / max(g.params.z - g.params.y, 1e-3), 0.0, 1.0);
        let slope = 1.0 - n.y;
        let grass = mix(vec3<f32>(0.28, 0.45, 0.18), vec3<f32>(0.45, 0.42, 0.25), t);
        let rock = vec3<f32>(0.42, 0.38, 0.34);
        base = mix(grass, rock, smoothstep(0.15, 0.45, slope));
        base = mix(base, vec3<f32>(0.93, 0.94, 0.96), smoothstep(0.75, 0.9, t) * (1.0 - smoothstep(0.3, 0.6, slope)));
    }
    return vec4<f32>(base * light, 1.0);
}

// Wireframe overlay: the same vertices as a line list, pulled slightly towards the
// camera in depth so the lines win over the fill they lie on (depth bias is not
// available for line topologies).
@vertex
fn vs_wire(v: VsIn) -> VsOut {
    var out = terrain_vertex(v);
    out.clip.z = max(out.clip.z - 0.0004 * out.clip.w, 0.0);
    return out;
}

// Wireframe colour.
@fragment
fn fs_wire(i: VsOut) -> @location(0) vec4<f32> {
    return vec4<f32>(0.05, 0.05, 0.08, 1.0);
}
