// Terrane's terrain in Bevy's main pass. The vertex stage is Terrane's own
// (terrain_vertex.wgsl, appended by the plugin): page-table fetches, CDLOD morphing,
// normals, skirts; here the terrain-local position goes through the terrain entity's
// transform and Bevy's view. The surface is Terrane's material layers
// (materials.wgsl, appended too: the same WGSL, textures and rules as Terrane's
// renderer), lit with Bevy's PBR functions (every light and its shadows, ambient and
// environment light), with Terrane's water over it, then Bevy's DistanceFog and tone
// mapping.

#import bevy_pbr::{
    mesh_view_bindings::{view, globals},
    pbr_types,
    pbr_functions,
    mesh_types::MESH_FLAGS_SHADOW_RECEIVER_BIT,
}

// Appended: bindings.wgsl (group 2), materials.wgsl, terrain_vertex.wgsl.

struct BevyOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world_pos: vec3<f32>,
    // Terrain-local position and normal (Terrane's frame: what the layers read).
    @location(1) pos: vec3<f32>,
    @location(2) normal: vec3<f32>,
    // x: curvature; y: 1 on a skirt's hanging wall.
    @location(3) extra: vec2<f32>,
};

@vertex
fn vertex(v: VsIn) -> BevyOut {
    let o = terrain_vertex(v, false);
    let wp = bt.world_from_local * vec4<f32>(o.pos, 1.0);
    var out: BevyOut;
    out.clip = view.clip_from_world * wp;
    out.world_pos = wp.xyz;
    out.pos = o.pos;
    out.normal = o.normal;
    out.extra = o.extra.zw;
    return out;
}

// Height-and-slope albedo (linear), without material layers: grass low, earth and
// rock on slopes, snow high.
fn plain_albedo(height: f32, slope: f32) -> vec3<f32> {
    let t = clamp((height - g.params.y) / max(g.params.z - g.params.y, 1e-3), 0.0, 1.0);
    let grass = mix(vec3<f32>(0.063, 0.168, 0.027), vec3<f32>(0.171, 0.147, 0.051), t);
    let rock = vec3<f32>(0.147, 0.120, 0.095);
    var base = mix(grass, rock, smoothstep(0.15, 0.45, slope));
    let snow = smoothstep(0.75, 0.9, t) * (1.0 - smoothstep(0.3, 0.6, slope));
    return mix(base, vec3<f32>(0.85, 0.87, 0.9), snow);
}

fn to_world(n: vec3<f32>) -> vec3<f32> {
    return normalize((bt.world_from_local * vec4<f32>(n, 0.0)).xyz);
}

// Bevy's lighting of a surface at world `wp` with world normal `n`.
fn lit(albedo: vec3<f32>, n: vec3<f32>, wp: vec3<f32>, clip: vec4<f32>, rough: f32, refl: f32) -> pbr_types::PbrInput {
    var pbr = pbr_types::pbr_input_new();
    pbr.material.base_color = vec4<f32>(albedo, 1.0);
    pbr.material.perceptual_roughness = rough;
    pbr.material.reflectance = vec3<f32>(refl);
    pbr.material.metallic = 0.0;
    pbr.material.flags = pbr.material.flags | pbr_types::STANDARD_MATERIAL_FLAGS_FOG_ENABLED_BIT;
    pbr.frag_coord = clip;
    pbr.world_position = vec4<f32>(wp, 1.0);
    pbr.world_normal = n;
    pbr.N = n;
    pbr.V = pbr_functions::calculate_view(pbr.world_position, false);
    pbr.flags = MESH_FLAGS_SHADOW_RECEIVER_BIT;
    return pbr;
}

@fragment
fn fragment(in: BevyOut) -> @location(0) vec4<f32> {
    let n = normalize(in.normal);
    let cam = g.camera.xyz;
    let dpx = dpdx(in.pos);
    let dpy = dpdy(in.pos);
    let on_water = bt.water.w > 0.5;
    var surf = Surface(plain_albedo(in.pos.y, 1.0 - n.y), n);
    if (in.extra.y > 0.0) {
        // The skirt: earth in strata, as in Terrane's game look.
        surf.albedo = skirt_albedo(in.pos.y);
    } else if (bt.shading.z > 0.5) {
        surf = materials(in.pos, n, in.extra.x, distance(in.pos, cam), dpx, dpy, vec2<f32>(bt.water.x, bt.water.w));
    }
    if (bt.shading.w > 0.5) {
        return vec4<f32>(surf.albedo, 1.0);
    }
    let pbr = lit(surf.albedo, to_world(surf.normal), in.world_pos, in.clip, bt.shading.x, bt.shading.y);
    var c = pbr_functions::apply_pbr_lighting(pbr);
    // Water over the terrain, seen from above: the light from the bed absorbed along
    // the view ray's path through the water (red first), the water's own scattering,
    // Bevy's lights reflected by the rippled surface, foam at the shore. The ray must
    // cross the surface inside the terrain's extent.
    let level = bt.water.x;
    let extent = (vec2<f32>(g.dims.xy) - vec2<f32>(1.0)) * g.params.x;
    if (on_water && in.pos.y < level && cam.y > level) {
        let v = normalize(in.pos - cam);
        let t = (level - cam.y) / v.y;
        let at = cam + v * t;
        if (all(at.xz >= vec2<f32>(0.0)) && all(at.xz <= extent)) {
            let path = max(distance(in.pos, at), 0.0);
            let depth = max(level - in.pos.y, 0.0);
            let ext = water_extinction(path, bt.water.y);
            var nw = vec3<f32>(0.0, 1.0, 0.0);
            var foam = 0.0;
            if (bt.shading.z > 0.5) {
                nw = water_normal(at, t, globals.time, bt.water.z, g.extra.x);
                foam = water_foam(at, depth);
            }
            let cosv = max(dot(-v, nw), 0.0);
            let fres = water_fresnel(cosv);
            let deep = vec3<f32>(0.01, 0.045, 0.06) * (vec3<f32>(1.0) - ext);
            let albedo_w = mix(deep, vec3<f32>(0.85, 0.88, 0.9), foam * 0.8);
            let wp = (bt.world_from_local * vec4<f32>(at, 1.0)).xyz;
            let wpbr = lit(albedo_w, to_world(nw), wp, in.clip, mix(0.06, 0.9, foam), 0.35);
            let water = pbr_functions::apply_pbr_lighting(wpbr);
            c = vec4<f32>(c.rgb * ext * (1.0 - fres) * (1.0 - foam * 0.8) + water.rgb, 1.0);
            c = pbr_functions::main_pass_post_lighting_processing(wpbr, c);
            return vec4<f32>(c.rgb, 1.0);
        }
    }
    if (on_water && in.pos.y < level && cam.y <= level) {
        // Under water: the path from the eye.
        let ext = water_extinction(distance(in.pos, cam), bt.water.y);
        c = vec4<f32>(c.rgb * ext + vec3<f32>(0.01, 0.05, 0.065) * (vec3<f32>(1.0) - ext), 1.0);
    }
    c = pbr_functions::main_pass_post_lighting_processing(pbr, c);
    return vec4<f32>(c.rgb, 1.0);
}
