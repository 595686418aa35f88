// Sky pass: one full-screen triangle behind everything (no depth test or write), the
// sky gradient and sun disc towards each pixel's view ray. Alpha 0: the sky is not
// terrain (the offscreen readback counts coverage by alpha). Prepended: look.wgsl.

@group(0) @binding(0) var<uniform> look: Look;

struct SkyOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) ndc: vec2<f32>,
};

@vertex
fn vs_sky(@builtin(vertex_index) i: u32) -> SkyOut {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    let ndc = uv * 2.0 - vec2<f32>(1.0, 1.0);
    var out: SkyOut;
    out.clip = vec4<f32>(ndc, 1.0, 1.0);
    out.ndc = ndc;
    return out;
}

@fragment
fn fs_sky(i: SkyOut) -> @location(0) vec4<f32> {
    let far = look.inv_view_proj * vec4<f32>(i.ndc, 0.5, 1.0);
    let d = normalize(far.xyz / far.w - look.camera.xyz);
    let c = sky_colour(look, d) + sun_disc(look, d);
    return vec4<f32>(tonemap(c), 0.0);
}
