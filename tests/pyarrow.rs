//! The shards read back with pyarrow alone (tests/read_shards.py): no UvU code on the
//! reading side. Python with pyarrow comes from the project's venv (`.venv`, made by
//! .ci/run) or `UVU_PYTHON`.

mod common;

use std::path::Path;
use std::process::Command;

#[test]
fn pyarrow_reads_the_shards() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let Some(python) = common::python(&["pyarrow"]) else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let built = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(["build", "--source", "bvh", "--input"])
        .arg(data.join("nonhuman"))
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let read = Command::new(python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_shards.py"))
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&read.stdout);
    assert!(
        read.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&read.stderr)
    );
    assert!(stdout.contains("pyarrow read"), "{stdout}");
}
