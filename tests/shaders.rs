//! Every entry shader, with its includes expanded, parses and validates with naga (no GPU).

/// A shader file with its includes expanded, parsed and validated.
fn validated(name: &str) -> naga::Module {
    validated_source(name, &voxview::gpu::shaders::shader_source(name))
}

/// WGSL source parsed and validated; `name` names it in failures.
fn validated_source(name: &str, src: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    module
}

#[test]
fn entry_shaders_validate() {
    for name in voxview::gpu::shaders::ENTRY_SHADERS {
        let module = validated(name);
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
        "method.rs",
        "document.rs",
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

/// Every file under `shaders/` is embedded, and the entry list is the top-level files: both come
/// from the folder at build time, not from a hand-kept list.
#[test]
fn every_shader_file_is_embedded_and_entries_are_the_top_level_files() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut on_disk = Vec::new();
    let mut top = Vec::new();
    let mut stack = vec![dir.clone()];
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).expect("dir") {
            let path = e.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|x| x == "wgsl") {
                let rel = path
                    .strip_prefix(&dir)
                    .expect("under shaders/")
                    .to_string_lossy()
                    .replace('\\', "/");
                if !rel.contains('/') {
                    top.push(rel.clone());
                }
                on_disk.push(rel);
            }
        }
    }
    on_disk.sort();
    top.sort();
    let mut embedded: Vec<String> = voxview::gpu::shaders::all().map(String::from).collect();
    embedded.sort();
    assert_eq!(embedded, on_disk);
    let mut entries: Vec<String> = voxview::gpu::shaders::ENTRY_SHADERS
        .iter()
        .map(|s| (*s).to_string())
        .collect();
    entries.sort();
    assert_eq!(entries, top);
}

/// Each shared file includes what it uses: expanded alone, it validates.
/// A shared file with the parameter binding an entry shader declares (params.wgsl declares the
/// struct; each entry shader binds it as its stage reads it best).
fn validated_shared(name: &str) {
    validated_source(name, &standalone_source(name));
}

/// A shared file with its includes expanded and, where it uses the parameters, their binding
/// (which each entry shader declares itself).
fn standalone_source(name: &str) -> String {
    let mut src = voxview::gpu::shaders::shader_source(name);
    if src.contains("struct Params") && !src.contains(" params: Params;") {
        src += "\n@group(0) @binding(0) var<storage, read> params: Params;\n";
    }
    src
}

#[test]
fn each_shared_file_validates_on_its_own() {
    let mut checked = 0;
    for name in voxview::gpu::shaders::all().filter(|n| n.starts_with("common/")) {
        validated_shared(name);
        checked += 1;
    }
    assert!(checked >= 8, "{checked} shared files");
}

/// Compute shaders read the parameters from a read-only storage buffer, the rasterizer's from
/// a uniform buffer, except the slicing shader for images drawn once (storage), as
/// `voxview::gpu::params_binding_of` binds them: lavapipe compiles a shader again for every new
/// value of a uniform that steers a branch (every new camera).
#[test]
fn compute_shaders_bind_the_parameters_as_storage() {
    let mut seen = 0;
    for name in voxview::gpu::shaders::ENTRY_SHADERS {
        let module = validated(name);
        let Some((_, var)) = module
            .global_variables
            .iter()
            .find(|(_, v)| v.name.as_deref() == Some("params"))
        else {
            continue;
        };
        let compute = module
            .entry_points
            .iter()
            .all(|e| e.stage == naga::ShaderStage::Compute);
        let stages = if compute {
            wgpu::ShaderStages::COMPUTE
        } else {
            wgpu::ShaderStages::VERTEX_FRAGMENT
        };
        let expected = match voxview::gpu::params_binding_of(name, stages) {
            wgpu::BufferBindingType::Storage { read_only: true } => naga::AddressSpace::Storage {
                access: naga::StorageAccess::LOAD,
            },
            wgpu::BufferBindingType::Uniform => naga::AddressSpace::Uniform,
            other => panic!("parameters bound as {other:?}"),
        };
        assert_eq!(var.space, expected, "{name}");
        seen += 1;
    }
    assert!(seen >= 4, "{seen} entry shaders bind the parameters");
}

/// The constants both sides use are written from Rust: no WGSL file declares them itself.
#[test]
fn shared_constants_come_from_rust() {
    let generated = voxview::gpu::shaders::constants();
    for name in [
        "TERMINATION_ALPHA",
        "MIN_GRADIENT",
        "ISO_REFINEMENTS",
        "CELL",
        "BLEND_COMPOSITE",
        "BLEND_AVERAGE",
    ] {
        assert!(generated.contains(&format!("const {name}:")), "{name}");
        for file in voxview::gpu::shaders::all() {
            let text = embedded(file);
            assert!(
                !text.contains(&format!("const {name}:")),
                "{file} declares {name}, which Rust writes"
            );
        }
    }
    // The values are the Rust ones, as the shader's f32 gets them.
    let alpha = format!(
        "const TERMINATION_ALPHA: f32 = {:?};",
        voxview::render::TERMINATION_ALPHA as f32
    );
    assert!(generated.contains(&alpha), "{generated}");
}

/// An embedded file's text, as written (includes not expanded).
fn embedded(name: &str) -> &'static str {
    voxview::gpu::shaders::SOURCES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .unwrap_or_else(|| panic!("{name} is embedded"))
}

/// The iso refinement is written out step by step (no loop: llvmpipe's shared loop budget), so
/// its step count must be the reference's.
#[test]
fn iso_refinement_takes_as_many_steps_as_the_reference() {
    let text = embedded("common/iso.wgsl");
    let body = &text[text.find("fn refine(").expect("refine")..];
    let body = &body[..body.find("\n}").expect("end of refine")];
    assert_eq!(
        body.matches("br = secant(").count(),
        voxview::render::ISO_REFINEMENTS as usize,
        "{body}"
    );
}

/// The gradient-opacity curve is walked in straight code (no loop: llvmpipe's shared loop
/// budget), one step for every point after the first, up to the most a curve may have.
#[test]
fn the_gradient_opacity_walk_covers_every_point() {
    let text = embedded("common/shading.wgsl");
    let body = &text[text
        .find("fn gradient_factor_with(")
        .expect("gradient_factor_with")..];
    let body = &body[..body.find("\n}").expect("end of gradient_factor_with")];
    let steps: Vec<u32> = body
        .match_indices("grad_walk(&w, ")
        .map(|(i, m)| {
            let rest = &body[i + m.len()..];
            rest[..rest.find('u').expect("index")]
                .parse()
                .expect("index")
        })
        .collect();
    let want: Vec<u32> = (1..voxview::transfer::MAX_GRADIENT_POINTS as u32).collect();
    assert_eq!(steps, want, "{body}");
}

/// Name, offset and size of every member of a WGSL struct, through naga's layouter.
fn wgsl_layout(file: &str, struct_name: &str) -> (Vec<(String, usize, usize)>, usize) {
    let src = standalone_source(file);
    let module = naga::front::wgsl::parse_str(&src).expect("parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(struct_name))
        .unwrap_or_else(|| panic!("{file} has no struct {struct_name}"));
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        panic!("{struct_name} is not a struct");
    };
    let fields = members
        .iter()
        .map(|m| {
            (
                m.name.clone().expect("named member"),
                m.offset as usize,
                layouter[m.ty].size as usize,
            )
        })
        .collect();
    (fields, *span as usize)
}

fn assert_same_layout(
    rust: Vec<(&'static str, usize, usize)>,
    rust_size: usize,
    (wgsl, span): (Vec<(String, usize, usize)>, usize),
    what: &str,
) {
    let rust: Vec<(String, usize, usize)> = rust
        .into_iter()
        .map(|(n, o, s)| (n.to_string(), o, s))
        .collect();
    assert_eq!(rust, wgsl, "{what}: fields (name, offset, size)");
    assert_eq!(rust_size, span, "{what}: size");
}

/// The parameter blocks are the WGSL structs byte for byte.
#[test]
fn parameter_blocks_match_their_wgsl_structs() {
    use voxview::gpu::classify::ClassParams;
    use voxview::gpu::params::Params;
    assert_same_layout(
        Params::layout(),
        std::mem::size_of::<Params>(),
        wgsl_layout("common/params.wgsl", "Params"),
        "Params",
    );
    assert_same_layout(
        ClassParams::layout(),
        std::mem::size_of::<ClassParams>(),
        wgsl_layout("common/classify.wgsl", "Classification"),
        "Classification",
    );
    use voxview::gpu::bricked::GpuBricking;
    assert_same_layout(
        GpuBricking::layout(),
        std::mem::size_of::<GpuBricking>(),
        wgsl_layout("common/bricks.wgsl", "Bricking"),
        "Bricking",
    );
}

/// The module graph of `src/`: each module (a file) and the modules it refers to through
/// `crate::…`, `super::…` (also `super::{a, b}`) and bare `child::…` paths of its own `mod child`.
fn module_graph() -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    use std::collections::{BTreeMap, BTreeSet};
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = BTreeMap::new();
    let mut stack = vec![src.clone()];
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).expect("dir") {
            let path = e.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|x| x == "rs") {
                let rel = path
                    .strip_prefix(&src)
                    .expect("under src/")
                    .with_extension("");
                let mut parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if matches!(
                    parts.last().map(String::as_str),
                    Some("mod" | "lib" | "main")
                ) {
                    parts.pop();
                }
                let text = std::fs::read_to_string(&path).expect("read");
                files.insert(parts.join("::"), text);
            }
        }
    }
    let ident = |s: &str| -> Vec<String> {
        // The `::`-separated identifiers at the start of `s`.
        let mut out = Vec::new();
        let mut rest = s;
        loop {
            let n = rest
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(rest.len());
            if n == 0 {
                break;
            }
            out.push(rest[..n].to_string());
            match rest[n..].strip_prefix("::") {
                Some(r) if r.starts_with(|c: char| c.is_ascii_alphanumeric() || c == '_') => {
                    rest = r
                }
                _ => break,
            }
        }
        out
    };
    let mut graph = BTreeMap::new();
    for (module, text) in &files {
        let code: String = text
            .split("#[cfg(test)]")
            .next()
            .unwrap_or_default()
            .lines()
            .map(|l| l.split("//").next().unwrap_or_default())
            .collect::<Vec<_>>()
            .join("\n");
        let parent: Vec<&str> = module.split("::").filter(|s| !s.is_empty()).collect();
        let parent = parent[..parent.len().saturating_sub(1)].join("::");
        let join = |base: &str, segs: &[String]| {
            let mut v: Vec<String> = base
                .split("::")
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect();
            v.extend(segs.iter().cloned());
            v
        };
        let mut refs: Vec<Vec<String>> = Vec::new();
        for (prefix, base) in [("crate::", String::new()), ("super::", parent.clone())] {
            for (i, _) in code.match_indices(prefix) {
                if code[..i].ends_with(|c: char| c.is_ascii_alphanumeric() || c == '_' || c == ':')
                {
                    continue;
                }
                let after = &code[i + prefix.len()..];
                if let Some(group) = after.strip_prefix('{') {
                    let inner = group.split('}').next().unwrap_or_default();
                    for item in inner.split(',') {
                        refs.push(join(&base, &ident(item.trim())));
                    }
                } else {
                    refs.push(join(&base, &ident(after)));
                }
            }
        }
        for line in code.lines() {
            let l = line.trim().trim_start_matches("pub ");
            if let Some(child) = l.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')) {
                let pat = format!("{child}::");
                let bare = code.match_indices(&pat).any(|(i, _)| {
                    !code[..i]
                        .ends_with(|c: char| c.is_ascii_alphanumeric() || c == '_' || c == ':')
                });
                if bare {
                    refs.push(join(module, &[child.to_string()]));
                }
            }
        }
        let mut out = BTreeSet::new();
        for r in refs {
            // The longest prefix of the path that is a module.
            if let Some(target) = (0..=r.len())
                .rev()
                .map(|k| r[..k].join("::"))
                .find(|m| files.contains_key(m))
                && &target != module
            {
                out.insert(target);
            }
        }
        graph.insert(module.clone(), out);
    }
    graph
}

/// No module imports a module that imports it back, directly or through others.
#[test]
fn no_module_imports_one_that_imports_it_back() {
    let graph = module_graph();
    assert!(graph.len() > 40, "{} modules found", graph.len());
    assert!(
        graph["gpu::scene"].contains("gpu::raycast"),
        "the scan sees imports: {:?}",
        graph["gpu::scene"]
    );
    let reaches = |from: &str, to: &str| {
        let mut seen = std::collections::BTreeSet::new();
        let mut stack = vec![from.to_string()];
        while let Some(m) = stack.pop() {
            if m == to {
                return true;
            }
            if seen.insert(m.clone()) {
                stack.extend(graph.get(&m).into_iter().flatten().cloned());
            }
        }
        false
    };
    let mut cycles = Vec::new();
    for (a, outs) in &graph {
        for b in outs {
            if reaches(b, a) {
                cycles.push(format!("{a} → {b} → … → {a}"));
            }
        }
    }
    assert!(cycles.is_empty(), "import cycles:\n{}", cycles.join("\n"));
}
