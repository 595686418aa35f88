// Terrane's material layers (look::Materials): blended by rules on height, slope and
// curvature with height blending and noise-broken borders (or a user splat map),
// triplanar on steep slopes, detail fading with distance; the skirts' earth; and the
// water's absorption, ripples, foam and Fresnel term (each renderer lights the water
// its own way). Shared by Terrane's terrain pass (shaders/terrain.wgsl) and the Bevy
// plugin's; each declares the bindings read here: `mats` (Materials), `albedo_tex`,
// `normal_tex` (texture_2d_array<f32>), `repeat_sampler`, `splat_tex`
// (texture_2d_array<f32>), `clamp_sampler`.

// One material layer (see look::MaterialLayer).
struct Layer {
    // rgb: tint (linear); w: 1 / repeat size (1/m).
    tint: vec4<f32>,
    // x, y: height band (m); z: soft edge (m); w: 1 if measured from the water.
    height: vec4<f32>,
    // x, y: slope band (deg); z: soft edge (deg); w: weight.
    slope: vec4<f32>,
    // x, y: curvature band; z: soft edge; w: unused.
    curv: vec4<f32>,
    // rgb: mean albedo (linear), what the layer is from afar.
    mean: vec4<f32>,
};

struct Materials {
    layers: array<Layer, 8>,
    // x: layers; y: height-blend depth; z: border noise (m); w: cos of the triplanar
    // slope.
    params: vec4<f32>,
    // x: full detail up to (m); y: no detail beyond (m); z: splat layers (0: none);
    // w: unused.
    detail: vec4<f32>,
    // xy: 1 / the terrain's extent (1/m) for splat coordinates.
    extent: vec4<f32>,
};

// 1 inside [lo, hi], 0 beyond `soft` outside (look::band).
fn band(v: f32, lo: f32, hi: f32, soft: f32) -> f32 {
    let s = max(soft, 1e-6);
    return smoothstep(lo - s, lo, v) * (1.0 - smoothstep(hi, hi + s, v));
}

// A sample of layer `li`'s texture `which` (0 albedo/height, 1 normal) at `uv` with
// gradients `dx`, `dy`.
fn layer_sample(which: u32, li: u32, uv: vec2<f32>, dx: vec2<f32>, dy: vec2<f32>) -> vec4<f32> {
    if (which == 0u) {
        return textureSampleGrad(albedo_tex, repeat_sampler, uv, i32(li), dx, dy);
    }
    return textureSampleGrad(normal_tex, repeat_sampler, uv, i32(li), dx, dy);
}

struct Surface {
    albedo: vec3<f32>,
    normal: vec3<f32>,
};

// The material layers at terrain-local `p` (m) with geometric normal `n`, curvature
// `curv`, `dist` metres from the camera, `dpx`/`dpy` the screen derivatives of `p`;
// `water`: x the water level (m), y 1 if there is water (layers measured from it).
fn materials(p: vec3<f32>, n: vec3<f32>, curv: f32, dist: f32, dpx: vec3<f32>, dpy: vec3<f32>, water: vec2<f32>) -> Surface {
    let count = u32(mats.params.x);
    let slope = degrees(acos(clamp(n.y, -1.0, 1.0)));
    // Border noise: two octaves of layer 0's detail height at large scales.
    let nz = mats.params.z;
    let a = textureSampleLevel(albedo_tex, repeat_sampler, p.xz / 97.0, 0, 3.0).a;
    let b = textureSampleLevel(albedo_tex, repeat_sampler, p.xz / 23.0 + vec2<f32>(0.37, 0.71), 0, 3.0).a;
    let noise = (a - 0.5) * 1.4 + (b - 0.5) * 0.6;
    // Large-scale brightness variation, so no repeat of a texture shows.
    let macro_ = 0.86 + 0.28 * textureSampleLevel(albedo_tex, repeat_sampler, p.xz / 331.0, 0, 4.0).a;
    var w: array<f32, 8>;
    var total = 0.0;
    for (var li = 0u; li < count; li++) {
        let L = mats.layers[li];
        var h = p.y + noise * nz;
        var on = 1.0;
        if (L.height.w > 0.5) {
            on = water.y;
            h = h - water.x;
        }
        let wt = band(h, L.height.x, L.height.y, L.height.z)
            * band(slope + noise * nz * 0.5, L.slope.x, L.slope.y, L.slope.z)
            * band(curv, L.curv.x, L.curv.y, L.curv.z) * L.slope.w * on;
        w[li] = wt;
        total += wt;
    }
    if (total < 1e-4) {
        w[0] = 1.0;
    }
    // A splat map replaces the rules where it has weight.
    let splat_layers = u32(mats.detail.z);
    if (splat_layers > 0u) {
        let uv = p.xz * mats.extent.xy;
        var sw: array<f32, 8>;
        var ssum = 0.0;
        for (var f = 0u; f < splat_layers / 4u; f++) {
            let s4 = textureSampleLevel(splat_tex, clamp_sampler, uv, i32(f), 0.0);
            for (var c = 0u; c < 4u; c++) {
                sw[f * 4u + c] = s4[c];
                ssum += s4[c];
            }
        }
        if (ssum > 1e-3) {
            var rsum = 0.0;
            for (var li = 0u; li < count; li++) {
                rsum += w[li];
            }
            let k = min(ssum, 1.0);
            for (var li = 0u; li < count; li++) {
                w[li] = mix(w[li] / max(rsum, 1e-6), sw[li] / ssum, k);
            }
        }
    }
    // Far away: the layers' mean colours by weight, no texture reads (no shimmer).
    let fade = 1.0 - smoothstep(mats.detail.x, mats.detail.y, dist);
    if (fade <= 0.0) {
        var c = vec3<f32>(0.0);
        var s = 0.0;
        for (var li = 0u; li < count; li++) {
            c += mats.layers[li].mean.rgb * mats.layers[li].tint.rgb * w[li];
            s += w[li];
        }
        return Surface(c / max(s, 1e-6) * macro_, n);
    }
    // Projections: the top one, plus the two side ones on steep slopes.
    let tri = n.y < mats.params.w;
    var pw = vec3<f32>(0.0, 1.0, 0.0);
    if (tri) {
        let a = pow(abs(n), vec3<f32>(4.0));
        pw = a / (a.x + a.y + a.z);
    }
    // Height blend: each layer's detail height raises its claim; layers more than the
    // blend depth below the highest claim do not show.
    var hts: array<f32, 8>;
    var top = -1e9;
    for (var li = 0u; li < count; li++) {
        if (w[li] > 0.01) {
            let sc = mats.layers[li].tint.w;
            var hv = layer_sample(0u, li, p.xz * sc, dpx.xz * sc, dpy.xz * sc).a * pw.y;
            if (tri) {
                hv += layer_sample(0u, li, p.xy * sc, dpx.xy * sc, dpy.xy * sc).a * pw.z;
                hv += layer_sample(0u, li, p.zy * sc, dpx.zy * sc, dpy.zy * sc).a * pw.x;
            }
            hts[li] = hv * fade + 0.5 * (1.0 - fade) + w[li];
            top = max(top, hts[li]);
        } else {
            hts[li] = -1e9;
        }
    }
    let depth = max(mats.params.y, 1e-3);
    var albedo = vec3<f32>(0.0);
    var dn = vec3<f32>(0.0);
    var bsum = 0.0;
    for (var li = 0u; li < count; li++) {
        let b = max(hts[li] - (top - depth), 0.0);
        if (b > 0.0) {
            let L = mats.layers[li];
            let sc = L.tint.w;
            var a = layer_sample(0u, li, p.xz * sc, dpx.xz * sc, dpy.xz * sc).rgb * pw.y;
            let ny = layer_sample(1u, li, p.xz * sc, dpx.xz * sc, dpy.xz * sc).xy * 2.0 - vec2<f32>(1.0);
            var d = vec3<f32>(ny.x, 0.0, ny.y) * pw.y;
            if (tri) {
                a += layer_sample(0u, li, p.xy * sc, dpx.xy * sc, dpy.xy * sc).rgb * pw.z;
                a += layer_sample(0u, li, p.zy * sc, dpx.zy * sc, dpy.zy * sc).rgb * pw.x;
                let nz2 = layer_sample(1u, li, p.xy * sc, dpx.xy * sc, dpy.xy * sc).xy * 2.0 - vec2<f32>(1.0);
                let nx2 = layer_sample(1u, li, p.zy * sc, dpx.zy * sc, dpy.zy * sc).xy * 2.0 - vec2<f32>(1.0);
                d += vec3<f32>(nz2.x, nz2.y, 0.0) * pw.z + vec3<f32>(0.0, nx2.y, nx2.x) * pw.x;
            }
            a = mix(L.mean.rgb, a, fade) * L.tint.rgb;
            albedo += a * b;
            dn += d * b;
            bsum += b;
        }
    }
    albedo /= max(bsum, 1e-6) / macro_;
    dn /= max(bsum, 1e-6);
    return Surface(albedo, normalize(n + dn * fade * 1.5));
}

// A skirt's earth at height `y` (m): soft strata 20 m apart (a sine, so distant bands
// blur instead of aliasing).
fn skirt_albedo(y: f32) -> vec3<f32> {
    let band_ = 0.5 + 0.5 * sin(y * 0.314);
    return mix(vec3<f32>(0.13, 0.1, 0.07), vec3<f32>(0.2, 0.15, 0.1), band_);
}

// The light left after `path` metres through water of `clarity` (m): red goes first.
fn water_extinction(path: f32, clarity: f32) -> vec3<f32> {
    return exp(-path / max(clarity, 0.01) * vec3<f32>(1.0, 0.42, 0.26));
}

// The rippled water normal at surface point `at` (terrain-local), `t` metres along the
// view ray, at `time` seconds, ripple strength `waves`, `pixel_scale` pixels per metre
// at 1 m: two drifting samples of the rock layer's normal map, their mip chosen by
// distance (one texel of the 9 m repeat about a pixel), so far ripples average out
// instead of sparkling.
fn water_normal(at: vec3<f32>, t: f32, time: f32, waves: f32, pixel_scale: f32) -> vec3<f32> {
    let rl = i32(min(2u, u32(mats.params.x) - 1u));
    let lod = clamp(log2(max(t, 1.0) * 256.0 / (9.0 * pixel_scale)), 0.0, 8.0);
    let r1 = textureSampleLevel(normal_tex, repeat_sampler, at.xz / 9.0 + vec2<f32>(time * 0.01, 0.0), rl, lod).xy * 2.0 - vec2<f32>(1.0);
    let r2 = textureSampleLevel(normal_tex, repeat_sampler, at.xz / 23.0 + vec2<f32>(0.0, time * 0.007), rl, max(lod - 1.3, 0.0)).xy * 2.0 - vec2<f32>(1.0);
    let fadew = 1.0 - smoothstep(30.0, 900.0, t);
    let rip = (r1 + r2 * 0.7) * waves * 0.35 * fadew;
    return normalize(vec3<f32>(rip.x, 1.0, rip.y));
}

// Foam where the water at `at` is only a few decimetres deep (`depth` m), broken by
// noise.
fn water_foam(at: vec3<f32>, depth: f32) -> f32 {
    let fn_ = textureSampleLevel(albedo_tex, repeat_sampler, at.xz / 3.0, 0, 0.0).a;
    return (1.0 - smoothstep(0.0, 0.35, depth)) * smoothstep(0.35, 0.6, fn_ + 0.25 * (1.0 - depth / 0.35));
}

// Schlick's Fresnel term of water (F0 0.02) at `cosv` = cos(view, normal).
fn water_fresnel(cosv: f32) -> f32 {
    return 0.02 + 0.98 * pow(1.0 - cosv, 5.0);
}
