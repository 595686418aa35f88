// Terrane's terrain in Bevy's main pass. The vertex stage is Terrane's own
// (terrain_vertex.wgsl, appended by the plugin): page-table fetches, CDLOD morphing,
// normals, skirts; here the terrain-local position goes through the terrain entity's
// transform and Bevy's view. The fragment stage lights the surface with Bevy's PBR
// functions (every light and its shadows, ambient and environment light) and applies
// Bevy's DistanceFog and tone mapping.

#import bevy_pbr::{
    mesh_view_bindings::view,
    pbr_types,
    pbr_functions,
    mesh_types::MESH_FLAGS_SHADOW_RECEIVER_BIT,
}

// The plugin's own values: where the terrain's local frame is, how it is shaded.
struct BevyTerrain {
    world_from_local: mat4x4<f32>,
    // x: perceptual roughness; y: reflectance; z, w: unused.
    shading: vec4<f32>,
};

@group(2) @binding(0) var<uniform> g: Globals;
@group(2) @binding(1) var atlas: texture_2d_array<f32>;
@group(2) @binding(2) var<storage, read> table: array<u32>;
@group(2) @binding(3) var<uniform> levels: Levels;
@group(2) @binding(4) var light_atlas: texture_2d_array<f32>;
@group(2) @binding(5) var<uniform> bt: BevyTerrain;

struct BevyOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world_pos: vec3<f32>,
    @location(1) world_normal: vec3<f32>,
    // x: height (terrain-local m), y: slope (1 - n.y, local).
    @location(2) shape: vec2<f32>,
};

@vertex
fn vertex(v: VsIn) -> BevyOut {
    let o = terrain_vertex(v, false);
    let wp = bt.world_from_local * vec4<f32>(o.pos, 1.0);
    var out: BevyOut;
    out.clip = view.clip_from_world * wp;
    out.world_pos = wp.xyz;
    out.world_normal = normalize((bt.world_from_local * vec4<f32>(o.normal, 0.0)).xyz);
    out.shape = vec2<f32>(o.height, 1.0 - o.normal.y);
    return out;
}

// Height-and-slope albedo (linear): grass low, earth and rock on slopes, snow high.
fn albedo(height: f32, slope: f32) -> vec3<f32> {
    let t = clamp((height - g.params.y) / max(g.params.z - g.params.y, 1e-3), 0.0, 1.0);
    let grass = mix(vec3<f32>(0.063, 0.168, 0.027), vec3<f32>(0.171, 0.147, 0.051), t);
    let rock = vec3<f32>(0.147, 0.120, 0.095);
    var base = mix(grass, rock, smoothstep(0.15, 0.45, slope));
    let snow = smoothstep(0.75, 0.9, t) * (1.0 - smoothstep(0.3, 0.6, slope));
    return mix(base, vec3<f32>(0.85, 0.87, 0.9), snow);
}

@fragment
fn fragment(in: BevyOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    var n = normalize(in.world_normal);
    var pbr = pbr_types::pbr_input_new();
    pbr.material.base_color = vec4<f32>(albedo(in.shape.x, in.shape.y), 1.0);
    pbr.material.perceptual_roughness = bt.shading.x;
    pbr.material.reflectance = vec3<f32>(bt.shading.y);
    pbr.material.metallic = 0.0;
    pbr.material.flags = pbr.material.flags | pbr_types::STANDARD_MATERIAL_FLAGS_FOG_ENABLED_BIT;
    pbr.frag_coord = in.clip;
    pbr.world_position = vec4<f32>(in.world_pos, 1.0);
    pbr.world_normal = n;
    pbr.N = n;
    pbr.V = pbr_functions::calculate_view(pbr.world_position, false);
    pbr.flags = MESH_FLAGS_SHADOW_RECEIVER_BIT;
    var c = pbr_functions::apply_pbr_lighting(pbr);
    c = pbr_functions::main_pass_post_lighting_processing(pbr, c);
    return vec4<f32>(c.rgb, 1.0);
}
