//! The layer check (scripts/check_layers.py, ARCHITECTURE.md "Layers"): src/ passes, and
//! an upward import in a copy of it fails, naming the file, the line and both layers.

use std::path::Path;
use std::process::Command;

fn check(src: &Path) -> std::process::Output {
    Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_layers.py"))
        .arg(src)
        .output()
        .expect("python3 runs")
}

#[test]
fn src_has_no_upward_import() {
    let out = check(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("no upward import"), "{text}");
}

#[test]
fn an_upward_import_fails_the_check() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    std::fs::create_dir_all(src.join("clean")).unwrap();
    std::fs::write(src.join("lib.rs"), "pub mod clean;\npub mod dataset;\n").unwrap();
    std::fs::write(src.join("dataset.rs"), "use crate::clean::Clip;\n").unwrap();
    // The names pass reaching into the model layer, as it once did through a global.
    std::fs::write(
        src.join("clean/names_pass.rs"),
        "use super::Clip;\n\nuse crate::{features::Theta, model::TextEncoder};\n",
    )
    .unwrap();
    let out = check(src);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "{text}");
    assert!(
        text.contains("names_pass.rs:3: clean module clean imports model module model"),
        "{text}"
    );
    assert!(text.contains("1 upward imports"), "{text}");
}
