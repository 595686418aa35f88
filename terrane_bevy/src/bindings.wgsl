// The terrain's group 2, shared by the plugin's main-pass and shadow shaders: Terrane's
// terrain-pass bindings (height pages, page table, level records, light pages, the
// material layers; group 0 in Terrane's renderer) and the plugin's own uniform.

// The plugin's own values: where the terrain's local frame is, how it is shaded.
struct BevyTerrain {
    world_from_local: mat4x4<f32>,
    // x: perceptual roughness; y: reflectance; z: 1 with material layers; w: 1 to
    // draw the albedo unlit.
    shading: vec4<f32>,
    // x: water level (m); y: clarity (m); z: ripple strength; w: 1 with water.
    water: vec4<f32>,
};

@group(2) @binding(0) var<uniform> g: Globals;
@group(2) @binding(1) var atlas: texture_2d_array<f32>;
@group(2) @binding(2) var<storage, read> table: array<u32>;
@group(2) @binding(3) var<uniform> levels: Levels;
@group(2) @binding(4) var light_atlas: texture_2d_array<f32>;
@group(2) @binding(5) var<uniform> bt: BevyTerrain;
// The material layers, as Terrane's terrain pass binds them (group 0, 6..11 there).
@group(2) @binding(6) var<uniform> mats: Materials;
@group(2) @binding(7) var albedo_tex: texture_2d_array<f32>;
@group(2) @binding(8) var normal_tex: texture_2d_array<f32>;
@group(2) @binding(9) var repeat_sampler: sampler;
@group(2) @binding(10) var splat_tex: texture_2d_array<f32>;
@group(2) @binding(11) var clamp_sampler: sampler;
