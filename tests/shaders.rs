//! Every WGSL shader in `shaders/` parses and validates with naga, in a plain
//! `cargo test` (no GPU): a shader typo fails here, not on a user's machine.

#[test]
fn every_shader_parses_and_validates() {
    let mut n = 0;
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("wgsl") {
            continue;
        }
        let own = std::fs::read_to_string(&path).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        // look.wgsl is the shared module the 3D passes are prepended with (as the
        // renderers build them), terrain_vertex.wgsl the vertex stage appended to
        // terrain.wgsl (and to the Bevy plugin's shader); alone they have no entry
        // point (and terrain_vertex.wgsl and materials.wgsl no bindings: they are
        // checked with terrain.wgsl).
        let shared = name == "look.wgsl";
        if name == "terrain_vertex.wgsl" || name == "materials.wgsl" {
            continue;
        }
        let mut src = if !shared && own.contains("Look") {
            format!("{}\n{own}", include_str!("../shaders/look.wgsl"))
        } else {
            own
        };
        if name == "terrain.wgsl" {
            src = format!(
                "{src}\n{}\n{}",
                terrane::look::MATERIALS_WGSL,
                terrane::terrain::draw::TERRAIN_VERTEX_WGSL
            );
        }
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
        assert!(
            shared || !module.entry_points.is_empty(),
            "{}: no entry point",
            path.display()
        );
        n += 1;
    }
    assert!(n >= 2, "found only {n} shaders");
}
