// Terrain pass: one quarter-patch grid mesh, instanced once per drawn quadrant of every
// selected node. Heights come from an R32Float texture (textureLoad at sample
// coordinates, no filtering needed); CDLOD morphing moves odd grid vertices onto their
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
    // x, y: heightfield samples along X and Z; z: debug mode (0 shaded, 1 LOD colours).
    dims: vec4<u32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var heights: texture_2d<f32>;

struct VsIn {
    // Grid vertex of the quarter patch, 0..=leaf/2 on each axis.
    @location(0) grid: vec2<u32>,
    // Sample coordinates of the node's min corner.
    @location(1) node_sample: vec2<u32>,
    // Offset of this quadrant within the node's patch, in patch quads.
    @location(2) quadrant: vec2<u32>,
    // Morph start / end distances (m); both > 1e30 means no morphing.
    @location(3) morph: vec2<f32>,
    // LOD level (a patch quad spans 2^level samples).
    @location(4) level: u32,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) height: f32,
    @location(2) @interpolate(flat) level: u32,
    @location(3) morph_k: f32,
};

fn height_at(s: vec2<i32>) -> f32 {
    let hi = vec2<i32>(g.dims.xy) - vec2<i32>(1, 1);
    return textureLoad(heights, clamp(s, vec2<i32>(0, 0), hi), 0).r;
}

fn normal_at(s: vec2<i32>) -> vec3<f32> {
    let sp = g.params.x;
    let dx = height_at(s + vec2<i32>(1, 0)) - height_at(s - vec2<i32>(1, 0));
    let dz = height_at(s + vec2<i32>(0, 1)) - height_at(s - vec2<i32>(0, 1));
    return normalize(vec3<f32>(-dx, 2.0 * sp, -dz));
}

fn terrain_vertex(v: VsIn) -> VsOut {
    let step = f32(1u << v.level);
    let gi = vec2<f32>(v.grid + v.quadrant);
    let hi = vec2<f32>(g.dims.xy) - vec2<f32>(1.0, 1.0);
    // Unmorphed sample position (clamped: nodes crossing the far edge are clipped).
    let s = min(vec2<f32>(v.node_sample) + gi * step, hi);
    let h0 = height_at(vec2<i32>(s));
    let sp = g.params.x;
    let d = distance(vec3<f32>(s.x * sp, h0, s.y * sp), g.camera.xyz);
    var k = 0.0;
    if (g.params.w > 0.5 && v.morph.x < 1e30) {
        k = clamp((d - v.morph.x) / max(v.morph.y - v.morph.x, 1e-6), 0.0, 1.0);
    }
    // Odd patch coordinates (in the node's grid) move towards the even neighbour below.
    let odd = fract(gi * 0.5) * 2.0;
    let dst = min(vec2<f32>(v.node_sample) + (gi - odd) * step, hi);
    let h1 = height_at(vec2<i32>(dst));
    let sm = mix(s, dst, k);
    let h = mix(h0, h1, k);
    var out: VsOut;
    out.clip = g.view_proj * vec4<f32>(sm.x * sp, h, sm.y * sp, 1.0);
    out.normal = normal_at(vec2<i32>(s));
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
