//! The Python UAV (`python/`, `ap_uav`) in the tests: a virtual environment
//! with the package installed, made once per test run if `.ci/run` (or an
//! earlier run) has not made it, and refreshed when the package's source
//! changed since it was installed.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The repository's root.
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The virtual environment's folder: `target/py-venv` (`.ci/run` makes the
/// same one).
fn venv() -> PathBuf {
    super::bin_dir()
        .parent()
        .map_or_else(|| root().join("target"), Path::to_path_buf)
        .join("py-venv")
}

fn run(cmd: &mut Command, what: &str) {
    let status = cmd
        .status()
        .unwrap_or_else(|e| panic!("{what}: {e} (the tests need python3 3.9+ with venv and pip)"));
    assert!(status.success(), "{what} failed");
}

/// Whether the installed `ap_uav` is the source in `python/ap_uav`.
fn installed_is_current(python: &Path) -> bool {
    let found = Command::new(python)
        .args([
            "-c",
            "import ap_uav, os; print(os.path.dirname(ap_uav.__file__))",
        ])
        .current_dir("/")
        .output();
    let Ok(found) = found else { return false };
    if !found.status.success() {
        return false;
    }
    let installed = PathBuf::from(String::from_utf8_lossy(&found.stdout).trim());
    let source = root().join("python/ap_uav");
    let Ok(files) = std::fs::read_dir(&source) else {
        return false;
    };
    files.flatten().all(|f| {
        let name = f.file_name();
        !name.to_string_lossy().ends_with(".py")
            || std::fs::read(f.path()).ok() == std::fs::read(installed.join(&name)).ok()
    })
}

/// The Python of the tests' virtual environment, `ap_uav` installed.
pub fn python() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| {
        let venv = venv();
        let python = venv.join("bin/python");
        if !python.is_file() {
            run(
                Command::new("python3").args(["-m", "venv"]).arg(&venv),
                "python3 -m venv",
            );
        }
        if !installed_is_current(&python) {
            run(
                Command::new(&python)
                    .args(["-m", "pip", "install", "--quiet", "--force-reinstall"])
                    .arg(root().join("python")),
                "pip install ./python",
            );
            assert!(installed_is_current(&python), "ap_uav did not install");
        }
        python
    })
}
