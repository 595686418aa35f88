// The look shared by every pass that draws the 3D scene (terrain, props, sky): the sun,
// the sky's colours, distance fog with aerial perspective, the tone curve. Prepended to
// terrain.wgsl, props.wgsl and sky.wgsl; each declares its own `look` uniform and
// passes it in. Colours are linear RGB; the targets are sRGB.

struct Look {
    // Clip space to terrain-local space (the sky reconstructs view rays from it).
    inv_view_proj: mat4x4<f32>,
    // xyz: camera, terrain-local metres; w: seconds (water ripples).
    camera: vec4<f32>,
    // xyz: unit vector towards the sun; w: 1 to draw the sky gradient and sun disc.
    sun: vec4<f32>,
    // x: fog extinction per metre at height z (0: no fog); y: 1 / falloff height
    // (1/m); z: base height (m); w: pixels per metre at 1 m distance (projection).
    fog: vec4<f32>,
    // x: water level (m); y: clarity (m); z: ripple strength; w: 1 if water is on.
    water: vec4<f32>,
    // x: 1 debug look, 2 albedo only, 0 the game look; y: materials; z: shadows; w:
    // ambient occlusion (1 on, 0 off).
    flags: vec4<u32>,
};

// The sun's colour: warm near the horizon, white high up.
fn sun_colour(lk: Look) -> vec3<f32> {
    let e = smoothstep(0.0, 0.4, lk.sun.y);
    return mix(vec3<f32>(1.0, 0.52, 0.28), vec3<f32>(1.0, 0.96, 0.9), e) * 2.4;
}

// The sky towards unit direction `d` (no sun disc): zenith to horizon, a haze below
// the horizon, the sun's glow.
fn sky_colour(lk: Look, d: vec3<f32>) -> vec3<f32> {
    let s = lk.sun.xyz;
    let day = smoothstep(-0.05, 0.35, s.y);
    let zenith = mix(vec3<f32>(0.04, 0.07, 0.18), vec3<f32>(0.1, 0.25, 0.62), day);
    let horizon = mix(vec3<f32>(0.8, 0.52, 0.38), vec3<f32>(0.52, 0.64, 0.8), day);
    let up = clamp(d.y, 0.0, 1.0);
    var c = mix(horizon, zenith, pow(up, 0.55));
    if (d.y < 0.0) {
        c = mix(horizon, horizon * vec3<f32>(0.75, 0.76, 0.78), clamp(-d.y * 3.0, 0.0, 1.0));
    }
    let g = max(dot(d, s), 0.0);
    c += sun_colour(lk) * (0.06 * pow(g, 6.0) + 0.12 * pow(g, 64.0));
    return c;
}

// The sun's disc (about 0.55° across) towards `d`, to add to the sky.
fn sun_disc(lk: Look, d: vec3<f32>) -> vec3<f32> {
    let c = dot(d, lk.sun.xyz);
    return sun_colour(lk) * 6.0 * smoothstep(0.99995, 0.99999, c);
}

// Exponential height fog between the camera `cam` and point `p` (terrain-local):
// optical depth of density·exp(−(y − base)/falloff) along the segment; extinction
// by wavelength (blue most) gives distant land its bluish, paler tone. The colour
// it fades to is the sky's towards the point.
fn apply_fog(lk: Look, col: vec3<f32>, cam: vec3<f32>, p: vec3<f32>) -> vec3<f32> {
    if (lk.fog.x <= 0.0) {
        return col;
    }
    let d = p - cam;
    let dist = length(d);
    let b = lk.fog.y;
    let dy = d.y;
    var shape = 1.0;
    if (abs(b * dy) > 1e-4) {
        shape = (1.0 - exp(-b * dy)) / (b * dy);
    }
    let od = lk.fog.x * exp(-b * (cam.y - lk.fog.z)) * dist * shape;
    let ext = exp(-od * vec3<f32>(0.8, 1.0, 1.3));
    let dir = d / max(dist, 1e-6);
    return col * ext + sky_colour(lk, dir) * (1.0 - ext);
}

// Filmic tone curve (Narkowicz's ACES fit) after a fixed exposure.
fn tonemap(c: vec3<f32>) -> vec3<f32> {
    let x = max(c * 0.8, vec3<f32>(0.0));
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), vec3<f32>(0.0), vec3<f32>(1.0));
}

// Ambient light from the sky and a ground bounce for surface normal `n`.
fn ambient(lk: Look, n: vec3<f32>) -> vec3<f32> {
    let day = smoothstep(-0.05, 0.35, lk.sun.y);
    let sky = mix(vec3<f32>(0.06, 0.07, 0.12), vec3<f32>(0.36, 0.44, 0.56), day);
    let ground = vec3<f32>(0.22, 0.2, 0.16) * day;
    return mix(ground, sky, n.y * 0.5 + 0.5);
}
