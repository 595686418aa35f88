// The 2D tile and sprite pass: one instanced quad per TileQuad (src/tiles/draw.rs),
// drawn as a 4-vertex triangle strip. Texels are fetched with textureLoad at the
// integer texel under the fragment, clamped to the tile's own rectangle, so no zoom
// (integer or not) can sample a neighbour's texels or filter across tile borders.

struct Globals {
    // World pixel at the target's top-left, map pixels (y down).
    origin: vec2<f32>,
    // Screen pixels per map pixel.
    zoom: f32,
    _pad: f32,
    // Target size, pixels.
    target_size: vec2<f32>,
    _pad2: vec2<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var atlases: texture_2d_array<f32>;

struct VsIn {
    @location(0) pos: vec2<f32>,
    @location(1) src: vec2<u32>,
    @location(2) size: vec2<u32>,
    // x: atlas layer, y: flip bits (1 = horizontal, 2 = vertical, 4 = diagonal).
    @location(3) atlas_flags: vec2<u32>,
    @location(4) opacity: f32,
    // World size drawn, map pixels.
    @location(5) dst: vec2<f32>,
    // Radians clockwise about pos.
    @location(6) rotation: f32,
    @location(7) tint: vec4<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    // Position inside the image, texels (0..size).
    @location(0) local: vec2<f32>,
    @location(1) @interpolate(flat) src: vec2<u32>,
    @location(2) @interpolate(flat) size: vec2<u32>,
    @location(3) @interpolate(flat) atlas_flags: vec2<u32>,
    @location(4) @interpolate(flat) opacity: f32,
    @location(5) @interpolate(flat) tint: vec4<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, inst: VsIn) -> VsOut {
    let corner = vec2<f32>(f32(vi & 1u), f32((vi >> 1u) & 1u));
    let size = vec2<f32>(inst.size);
    // Shared edges of neighbouring tiles are the same f32 values, so the quads meet
    // exactly (no seams) at any zoom (unrotated quads skip the rotation entirely).
    var d = corner * inst.dst;
    if inst.rotation != 0.0 {
        let c = cos(inst.rotation);
        let s = sin(inst.rotation);
        d = vec2<f32>(d.x * c - d.y * s, d.x * s + d.y * c);
    }
    let screen = (inst.pos + d - g.origin) * g.zoom;
    var out: VsOut;
    out.clip = vec4<f32>(
        screen.x / g.target_size.x * 2.0 - 1.0,
        1.0 - screen.y / g.target_size.y * 2.0,
        0.0,
        1.0,
    );
    out.local = corner * size;
    out.src = inst.src;
    out.size = inst.size;
    out.atlas_flags = inst.atlas_flags;
    out.opacity = inst.opacity;
    out.tint = inst.tint;
    return out;
}

fn linear_to_srgb(l: vec3<f32>) -> vec3<f32> {
    let lo = l * 12.92;
    let hi = 1.055 * pow(max(l, vec3<f32>(0.0)), vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, l <= vec3<f32>(0.0031308));
}

fn srgb_to_linear(s: vec3<f32>) -> vec3<f32> {
    let lo = s / 12.92;
    let hi = pow((max(s, vec3<f32>(0.0)) + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, s <= vec3<f32>(0.04045));
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let last = vec2<f32>(in.size) - vec2<f32>(1.0);
    var t = vec2<u32>(clamp(floor(in.local), vec2<f32>(0.0), last));
    let flags = in.atlas_flags.y;
    // Tiled's order: diagonal (swap) first, then horizontal and vertical.
    if (flags & 4u) != 0u {
        t = t.yx;
    }
    if (flags & 1u) != 0u {
        t.x = in.size.x - 1u - min(t.x, in.size.x - 1u);
    }
    if (flags & 2u) != 0u {
        t.y = in.size.y - 1u - min(t.y, in.size.y - 1u);
    }
    t = min(t, in.size - vec2<u32>(1u));
    let c = textureLoad(atlases, vec2<i32>(in.src + t), i32(in.atlas_flags.x), 0);
    var rgb = c.rgb;
    // Tiled multiplies the tint into the stored (sRGB-encoded) colour; the atlas and
    // the target are sRGB textures, so the texel arrives linear: encode, multiply,
    // decode (exactly the CPU renderer's product for opaque texels).
    if any(in.tint.rgb != vec3<f32>(1.0)) {
        rgb = srgb_to_linear(linear_to_srgb(rgb) * in.tint.rgb);
    }
    return vec4<f32>(rgb, c.a * in.opacity * in.tint.a);
}
