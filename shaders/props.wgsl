// Props pass: one instanced draw per (prop type, level of detail). Meshes (full and
// simplified) are in the instance's local frame (foot at the origin, +Y up) and are
// turned by the instance's yaw, scaled and moved to its position; the third level is a
// camera-facing billboard (turned about +Y towards the eye). Lit like the terrain: the
// debug look's simple light, or the game look's sun, sky light, fog and tone curve.
// Prepended: look.wgsl.

struct Globals {
    view_proj: mat4x4<f32>,
    // xyz: eye, terrain-local metres.
    camera: vec4<f32>,
    // xyz: unit vector towards the light.
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var<uniform> look: Look;

struct VsIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec3<f32>,
    // The instance: terrain-local foot position, yaw (radians), scale.
    @location(3) at: vec3<f32>,
    @location(4) yaw: f32,
    @location(5) scale: f32,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec3<f32>,
    // Terrain-local position (m).
    @location(2) pos: vec3<f32>,
};

// A prop whose foot stands under the water (more than 0.3 m, seen from above it) is
// not drawn: its vertices go outside the clip volume.
fn drowned(at: vec3<f32>) -> bool {
    return look.flags.x == 0u && look.water.w > 0.5 && at.y < look.water.x - 0.3
        && look.camera.y > look.water.x;
}

fn turn(v: vec3<f32>, a: f32) -> vec3<f32> {
    let c = cos(a);
    let s = sin(a);
    return vec3<f32>(c * v.x + s * v.z, v.y, -s * v.x + c * v.z);
}

@vertex
fn vs_mesh(v: VsIn) -> VsOut {
    var out: VsOut;
    let world = v.at + turn(v.pos, v.yaw) * v.scale;
    out.clip = g.view_proj * vec4<f32>(world, 1.0);
    if (drowned(v.at)) {
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
    }
    out.normal = turn(v.normal, v.yaw);
    out.color = v.color;
    out.pos = world;
    return out;
}

// The billboard quad: x across (metres at scale 1, centred), y up; it faces the eye
// about +Y.
@vertex
fn vs_billboard(v: VsIn) -> VsOut {
    var out: VsOut;
    var to_eye = g.camera.xyz - v.at;
    to_eye.y = 0.0;
    let d = select(vec3<f32>(0.0, 0.0, 1.0), normalize(to_eye), length(to_eye) > 1e-4);
    let right = vec3<f32>(d.z, 0.0, -d.x);
    let world = v.at + (right * v.pos.x + vec3<f32>(0.0, v.pos.y, 0.0)) * v.scale;
    out.clip = g.view_proj * vec4<f32>(world, 1.0);
    if (drowned(v.at)) {
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
    }
    // Lit as a rough upright surface facing the eye, tilted up.
    out.normal = normalize(d + vec3<f32>(0.0, 0.6, 0.0));
    out.color = v.color;
    out.pos = world;
    return out;
}

@fragment
fn fs_main(i: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(i.normal);
    if (look.flags.x == 1u) {
        let light = max(dot(n, g.light.xyz), 0.0) * 0.8 + 0.25;
        return vec4<f32>(i.color * light, 1.0);
    }
    // What of a prop at the shore dips under the water plane (seen from above it) is
    // hidden: the terrain pass draws the water over the bed.
    if (look.water.w > 0.5 && i.pos.y < look.water.x && look.camera.y > look.water.x) {
        discard;
    }
    // The vertex colours are sRGB-ish albedos: to linear, lit, fogged, tone mapped.
    let albedo = pow(i.color, vec3<f32>(2.2)) * 0.8;
    let c = albedo * (sun_colour(look) * max(dot(n, look.sun.xyz), 0.0) + ambient(look, n));
    return vec4<f32>(tonemap(apply_fog(look, c, look.camera.xyz, i.pos)), 1.0);
}
