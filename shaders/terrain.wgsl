// Terrain pass: one quarter-patch grid mesh, instanced once per drawn quadrant of every
// selected node. Heights come from height pages in an R32Float texture array found
// through a page table (textureLoad at sample coordinates, no filtering needed); a
// node of level k reads source level min(k, coarsest); CDLOD morphing moves odd grid vertices onto their
// even neighbours as the camera distance crosses the node's morph range, so a node at
// the end of its range matches the next coarser level exactly (no cracks, no popping).
// Prepended: look.wgsl (sun, sky, fog, tone curve); appended: materials.wgsl (the
// layers, shared with the Bevy plugin) and terrain_vertex.wgsl (the vertex stage
// shared with the Bevy plugin: Globals, page fetches, morphing).
//
// The game look (fs_main): material layers blended by rules on height, slope and
// curvature with height blending and noise-broken borders (or a user splat map),
// triplanar on steep slopes, detail fading with distance; sun shadows and ambient
// occlusion from light pages (computed from the heights, in the height pages' slots);
// water as the view ray's path through the water column; fog. The debug look is the
// plain height-and-slope colouring.

@group(0) @binding(0) var<uniform> g: Globals;
// Height pages, in page cells of pages.xy texels.
@group(0) @binding(1) var atlas: texture_2d_array<f32>;
// Per tile of every level (level by level, row-major): where its page is, packed: page
// cell column in bits 0-9, row in bits 10-19, layer in bits 20-31.
@group(0) @binding(2) var<storage, read> table: array<u32>;
@group(0) @binding(3) var<uniform> levels: Levels;
// Light pages, texel for texel with the height pages: r sun visibility, g ambient.
@group(0) @binding(4) var light_atlas: texture_2d_array<f32>;
@group(0) @binding(5) var<uniform> look: Look;

@group(0) @binding(6) var<uniform> mats: Materials;
// Per layer: rgb albedo (sRGB texture), a detail height.
@group(0) @binding(7) var albedo_tex: texture_2d_array<f32>;
// Per layer: rg tangent-space normal.
@group(0) @binding(8) var normal_tex: texture_2d_array<f32>;
@group(0) @binding(9) var repeat_sampler: sampler;
// Splat maps: layer f holds the weights of material layers 4f..4f+3.
@group(0) @binding(10) var splat_tex: texture_2d_array<f32>;
@group(0) @binding(11) var clamp_sampler: sampler;

// Whether the vertex stage reads the light pages: the game look, shadows or AO on.
fn want_light() -> bool {
    return look.flags.x == 0u && (look.flags.z == 1u || look.flags.w == 1u);
}

@vertex
fn vs_main(v: VsIn) -> VsOut {
    return terrain_vertex(v, want_light());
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

// Today's plain shading (the debug look): height-and-slope colours, simple light.
fn debug_shade(i: VsOut, n: vec3<f32>) -> vec3<f32> {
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
    return base * light;
}

// Water between the camera and the terrain point `p` under the surface: the light
// from the bed absorbed along the path through the water (red first), scattering
// towards the deep colour, the sky reflected by Fresnel, the sun's glint and a foam
// line at the shore. Returns the colour and, in w, the distance to the surface.
fn water_shade(bed: vec3<f32>, p: vec3<f32>, cam: vec3<f32>, vis: f32) -> vec4<f32> {
    let v = normalize(p - cam);
    let level = look.water.x;
    let t = (level - cam.y) / v.y;
    let surf = cam + v * t;
    let path = max(distance(p, surf), 0.0);
    let depth = max(level - p.y, 0.0);
    let nw = water_normal(surf, t, look.camera.w, look.water.z, look.fog.w);
    let ext = water_extinction(path, look.water.y);
    let deep = vec3<f32>(0.01, 0.045, 0.06) * (ambient(look, vec3<f32>(0.0, 1.0, 0.0)) + sun_colour(look) * 0.25 * vis);
    var c = bed * ext + deep * (1.0 - ext);
    let cosv = max(dot(-v, nw), 0.0);
    let fres = water_fresnel(cosv);
    let r = reflect(v, nw);
    var refl = sky_colour(look, normalize(vec3<f32>(r.x, abs(r.y), r.z)));
    refl += sun_colour(look) * pow(max(dot(r, look.sun.xyz), 0.0), 400.0) * 3.0 * vis;
    c = mix(c, refl, fres);
    let foam = water_foam(surf, depth);
    c = mix(c, vec3<f32>(0.85, 0.88, 0.9) * (ambient(look, nw) + sun_colour(look) * 0.3 * vis), foam * 0.8);
    return vec4<f32>(c, t);
}

@fragment
fn fs_main(i: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(i.normal);
    let dpx = dpdx(i.pos);
    let dpy = dpdy(i.pos);
    if (look.flags.x == 1u) {
        return vec4<f32>(debug_shade(i, n), 1.0);
    }
    let cam = look.camera.xyz;
    let dist = distance(i.pos, cam);
    var surf = Surface(vec3<f32>(0.5), n);
    if (g.dims.z == 1u) {
        surf.albedo = lod_colour(i.level) * 0.6;
    } else if (i.extra.w > 0.0) {
        // The skirt: earth in bands.
        surf.albedo = skirt_albedo(i.pos.y);
        // A vertical cut: its real normal faces outwards, which the skirt does not
        // know; shaded as ground seen side-on (mostly sky light).
        surf.normal = normalize(vec3<f32>(0.0, 1.0, 0.0) - look.sun.xyz * 0.5);
    } else if (look.flags.y == 1u) {
        surf = materials(i.pos, n, i.extra.z, dist, dpx, dpy, look.water.xw);
    } else {
        surf.albedo = vec3<f32>(0.32, 0.34, 0.22);
    }
    if (look.flags.x == 2u) {
        return vec4<f32>(surf.albedo, 1.0);
    }
    var vis = 1.0;
    if (look.flags.z == 1u) {
        vis = i.extra.x;
    }
    var ao = 1.0;
    if (look.flags.w == 1u) {
        ao = i.extra.y;
    }
    let sun = look.sun.xyz;
    // The shadow also follows the normal (self-shadowing of the detail).
    let ndl = max(dot(surf.normal, sun), 0.0) * smoothstep(-0.05, 0.05, dot(n, sun));
    var c = surf.albedo * (sun_colour(look) * ndl * vis + ambient(look, surf.normal) * ao);
    var fog_at = i.pos;
    // Water lies over the terrain only: the view ray must cross its surface inside
    // the terrain's extent (a ray through a border apron crossed it outside).
    var wet = look.water.w > 0.5 && i.pos.y < look.water.x;
    if (wet && cam.y > look.water.x) {
        let v = normalize(i.pos - cam);
        let uv = (cam.xz + v.xz * ((look.water.x - cam.y) / v.y)) * mats.extent.xy;
        wet = all(uv >= vec2<f32>(0.0)) && all(uv <= vec2<f32>(1.0));
    }
    if (wet) {
        if (cam.y > look.water.x) {
            let ws = water_shade(c, i.pos, cam, vis);
            c = ws.rgb;
            fog_at = cam + normalize(i.pos - cam) * ws.w;
        } else {
            // Under water: the path from the eye.
            let ext = water_extinction(dist, look.water.y);
            c = c * ext + vec3<f32>(0.01, 0.05, 0.065) * (1.0 - ext);
        }
    }
    c = apply_fog(look, c, cam, fog_at);
    return vec4<f32>(tonemap(c), 1.0);
}

// Wireframe overlay: the same vertices as a line list, pulled slightly towards the
// camera in depth so the lines win over the fill they lie on (depth bias is not
// available for line topologies).
@vertex
fn vs_wire(v: VsIn) -> VsOut {
    var out = terrain_vertex(v, want_light());
    out.clip.z = max(out.clip.z - 0.0004 * out.clip.w, 0.0);
    return out;
}

// Wireframe colour: everything fades with distance, measured by how many pixels a
// level-0 cell covers there (CDLOD keeps each node's projected size about constant,
// so a fade by the node's own cells would never fade); grid lines go first, the
// quarter patches' edges last.
@fragment
fn fs_wire(i: VsOut) -> @location(0) vec4<f32> {
    if (g.extra.z < 0.5) {
        return vec4<f32>(0.05, 0.05, 0.08, 1.0);
    }
    let dist = max(distance(i.pos, g.camera.xyz), 1e-3);
    let cell0 = g.params.x * g.extra.x / dist;
    let px = cell0 * f32(1u << i.level);
    let grid_a = smoothstep(2.0, 7.0, px) * smoothstep(0.25, 2.0, cell0) * 0.55;
    let edge_a = smoothstep(0.05, 0.6, cell0) * 0.85;
    let a = select(grid_a, max(grid_a, edge_a), i.edge > 0.999);
    if (a <= 0.001) {
        discard;
    }
    return vec4<f32>(0.03, 0.03, 0.06, a);
}
