//! Every entry shader, with its includes expanded, parses and validates with naga (no GPU).

#[test]
fn entry_shaders_validate() {
    for name in voxview::gpu::ENTRY_SHADERS {
        let src = voxview::gpu::shader_source(name);
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(&src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
        let names: Vec<&str> = module
            .entry_points
            .iter()
            .map(|e| e.name.as_str())
            .collect();
        // Compute methods, render methods, and the workstation's full-view passes.
        assert!(
            names.contains(&"cs_main")
                || (names.contains(&"vs_main") && names.contains(&"fs_main"))
                || (names.contains(&"vs_fullscreen") && names.len() == 2),
            "{name}: entry points {names:?}"
        );
    }
}

#[test]
fn shared_code_is_included_not_copied() {
    // The common functions are defined once, in shaders/common/, and only included elsewhere.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    for entry in std::fs::read_dir(&dir).expect("shaders/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            let text = std::fs::read_to_string(&path).expect("read");
            for f in [
                "fn sample_volume",
                "fn classify",
                "fn shade",
                "fn composite",
                "fn ray_box",
                "fn vs_fullscreen",
                "fn for_target",
            ] {
                assert!(
                    !text.contains(f),
                    "{} defines '{f}', which belongs in shaders/common/",
                    path.display()
                );
            }
        }
    }
}

#[test]
fn lower_layers_do_not_use_the_gui_or_the_gpu() {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let check = |rel: &str, forbidden: &[&str]| {
        let mut stack = vec![src.join(rel)];
        while let Some(p) = stack.pop() {
            if p.is_dir() {
                stack.extend(
                    std::fs::read_dir(&p)
                        .expect("dir")
                        .map(|e| e.expect("entry").path()),
                );
            } else if p.extension().is_some_and(|e| e == "rs") {
                let text = std::fs::read_to_string(&p).expect("read");
                for f in forbidden {
                    assert!(!text.contains(f), "{} uses {f}", p.display());
                }
            }
        }
    };
    for m in [
        "volume",
        "transfer",
        "cpu",
        "camera.rs",
        "render.rs",
        "metrics.rs",
        "inspect.rs",
        "slicing.rs",
        "skipping.rs",
    ] {
        check(
            m,
            &[
                "wgpu::",
                "use wgpu",
                "egui::",
                "use egui",
                "eframe::",
                "use eframe",
            ],
        );
    }
    check("gpu", &["egui::", "use egui", "eframe::", "use eframe"]);
}
