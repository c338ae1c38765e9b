//! The Python package's pytest suite (`crates/python/tests/*.py`) as part of `cargo test`.
//!
//! The suite runs against the extension module this build made (`lib_native.so` beside the
//! test binary, staged with the package's Python sources under the target folder) in
//! the interpreter named by `QBM_RL_PYTHON`, which must have pytest, dimod, dwave-system and
//! gymnasium installed (`.ci/run` makes one such virtual environment; `crates/python/README.md`
//! says how to make your own). Without `QBM_RL_PYTHON` the test says that it skipped the suite
//! and passes; with it, every pytest failure fails this test. Where the build has made
//! `target/<profile>/xtask`, `QBM_RL_XTASK` names it for the test that starts a local SAPI server.

use std::path::{Path, PathBuf};
use std::process::Command;

#[test]
fn the_python_package_passes_its_pytest_suite() {
    let Some(python) = std::env::var_os("QBM_RL_PYTHON") else {
        eprintln!(
            "skipped: QBM_RL_PYTHON is not set (a Python with pytest, dimod, dwave-system and \
             gymnasium; see crates/python/README.md)"
        );
        return;
    };
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let stage = stage_package(crate_dir);
    let mut pytest = Command::new(&python);
    pytest
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(crate_dir.join("tests"))
        .env("PYTHONPATH", &stage);
    // The local SAPI server for the test that trains through D-Wave's own client: this build's
    // xtask, where the workspace's test build made one.
    if let Some(xtask) = xtask_binary() {
        pytest.env("QBM_RL_XTASK", xtask);
    }
    let output = pytest
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", PathBuf::from(&python).display()));
    let report = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    println!("{report}");
    assert!(output.status.success(), "pytest failed:\n{report}");
}

/// `target/<profile>/xtask`, if this build has one.
fn xtask_binary() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let path = exe.parent()?.parent()?.join("xtask");
    path.is_file().then_some(path)
}

/// Copies the package's Python sources and this build's extension module into a fresh folder
/// under the target folder, laid out as an installed package (`qbm_rl/_native.abi3.so`).
fn stage_package(crate_dir: &Path) -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    // The library this test build made sits beside the test binary (target/<profile>/deps/,
    // where cargo leaves a library built for an integration test); a `cargo build` leaves one
    // in target/<profile>/, which may be older.
    let deps = exe
        .parent()
        .expect("the test binary sits in <target>/<profile>/deps");
    let library = [deps, deps.parent().unwrap_or(deps)]
        .iter()
        .map(|dir| dir.join("lib_native.so"))
        .find(|path| path.is_file())
        .unwrap_or_else(|| {
            panic!(
                "no lib_native.so in {}: the extension module is built with the tests \
                 (`cargo test -p qbm-rl-python`)",
                deps.display()
            )
        });
    let stage = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("python-package");
    let package = stage.join("qbm_rl");
    let _ = std::fs::remove_dir_all(&stage);
    std::fs::create_dir_all(&package).expect("create the staging folder");
    for entry in std::fs::read_dir(crate_dir.join("python/qbm_rl")).expect("the package sources") {
        let path = entry.expect("a package source").path();
        if path.extension().is_some_and(|e| e == "py") {
            let name = path.file_name().expect("a file name");
            std::fs::copy(&path, package.join(name)).expect("copy a package source");
        }
    }
    std::fs::copy(&library, package.join("_native.abi3.so")).expect("copy the extension module");
    stage
}
