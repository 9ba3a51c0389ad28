//! Embeds every WGSL file under `shaders/` (found by walking the folder, no hand-kept list):
//! `$OUT_DIR/shaders.rs` holds `SOURCES`, each file's path relative to `shaders/` and its text,
//! and `ENTRY_SHADERS`, the files at the top of `shaders/` (the entry shaders; `common/` holds
//! the included ones).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|x| x == "wgsl") {
            out.push(p);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let shaders = root.join("shaders");
    println!("cargo:rerun-if-changed=shaders");
    let mut files = Vec::new();
    walk(&shaders, &mut files);
    files.sort();
    let mut src = String::from("pub const SOURCES: &[(&str, &str)] = &[\n");
    let mut entries = String::from("pub const ENTRY_SHADERS: &[&str] = &[\n");
    for f in &files {
        let rel = f
            .strip_prefix(&shaders)
            .expect("walked under shaders/")
            .to_string_lossy()
            .replace('\\', "/");
        let _ = writeln!(
            src,
            "    ({rel:?}, include_str!({:?})),",
            f.display().to_string()
        );
        if !rel.contains('/') {
            let _ = writeln!(entries, "    {rel:?},");
        }
    }
    src += "];\n";
    entries += "];\n";
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("shaders.rs");
    std::fs::write(out, src + &entries).expect("OUT_DIR is writable");
}
