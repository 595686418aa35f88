// The terrain in Bevy's shadow maps: Terrane's vertex stage (the same nodes, morph and
// heights as the main pass) through the light view's projection, depth only. Group 0
// is Bevy's prepass view (the light's view uniform), group 1 empty, group 2 the
// terrain's (bindings.wgsl, appended with materials.wgsl and terrain_vertex.wgsl).

#import bevy_render::view::View

@group(0) @binding(0) var<uniform> view: View;

@vertex
fn shadow_vertex(v: VsIn) -> @builtin(position) vec4<f32> {
    let o = terrain_vertex(v, false);
    var clip = view.clip_from_world * (bt.world_from_local * vec4<f32>(o.pos, 1.0));
    // A directional light's (orthographic) cascade: terrain nearer the light than the
    // near plane still casts, at the nearest depth (unclipped depth, as Bevy emulates
    // it for its own shadow casters; reverse Z, so near is 1).
    if (view.clip_from_view[3][3] == 1.0) {
        clip.z = min(clip.z, clip.w);
    }
    return clip;
}
