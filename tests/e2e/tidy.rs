//! Tidy checks: rules of ARCHITECTURE.md that a program can check, over the
//! workspace's own source files (tests and benches included).
//!
//! - The maths knows nothing of iceoryx2, the OS or the clock: the `shared`
//!   crate and `cmdline` depend on no `iceoryx2`, `libc`, `rustix` or
//!   `ctrlc` (`cargo tree`: Cargo holds the boundary, this checks that the
//!   manifests keep it), and the sources and tests of `shared` name no
//!   `Instant`, `SystemTime` or `std::time` (what Cargo cannot check;
//!   benches time themselves).
//! - One place declares the services: no iceoryx2 service is built, and no
//!   service name is spelled, outside the `ipc` crate (`shared/ipc/`).
//! - Every source file of a crate starts with a doc comment saying what it is
//!   for.
//! - Every binary's `main` first asks to die with its parent
//!   (`ipc::os::die_with_parent_if_asked`), and no code sets a
//!   `pre_exec` hook (children start by `posix_spawn`, not `fork`).
//! - Zenoh lives in one place: only `uav-swarm` depends on it, and only its
//!   `src/remote/` names it (the orchestrator, the robot and `shared` know
//!   nothing of the network). And only where it is asked for: the default
//!   build (the README's first command) compiles none of it.

use std::path::{Path, PathBuf};

/// The workspace's root.
fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file of the workspace (not `target/`), relative to the root,
/// with `/` separators.
fn sources() -> Vec<(String, String)> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let name = entry.file_name();
            if name == "target" || name.to_string_lossy().starts_with('.') {
                continue;
            }
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    let mut paths = Vec::new();
    walk(root(), &mut paths);
    paths.sort();
    let files: Vec<_> = paths
        .into_iter()
        .map(|path| {
            let relative = path
                .strip_prefix(root())
                .map(|p| p.to_string_lossy().replace('\\', "/"))
                .unwrap_or_default();
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
            (relative, text)
        })
        .collect();
    assert!(
        files.len() > 50,
        "found only {} source files under {}",
        files.len(),
        root().display()
    );
    files
}

/// `text` without its comments (`//` and `/* */`, doc comments included),
/// line by line, so that words in prose do not count as uses.
fn code_lines(text: &str) -> impl Iterator<Item = (usize, String)> + '_ {
    let mut in_block = false;
    text.lines().enumerate().map(move |(i, line)| {
        let mut code = String::new();
        let mut rest = line;
        loop {
            if in_block {
                match rest.find("*/") {
                    Some(end) => {
                        in_block = false;
                        rest = &rest[end + 2..];
                    }
                    None => break,
                }
            } else {
                let line_comment = rest.find("//");
                let block = rest.find("/*");
                match (line_comment, block) {
                    (Some(l), Some(b)) if b < l => {
                        code.push_str(&rest[..b]);
                        in_block = true;
                        rest = &rest[b + 2..];
                    }
                    (None, Some(b)) => {
                        code.push_str(&rest[..b]);
                        in_block = true;
                        rest = &rest[b + 2..];
                    }
                    (Some(l), _) => {
                        code.push_str(&rest[..l]);
                        break;
                    }
                    (None, None) => {
                        code.push_str(rest);
                        break;
                    }
                }
            }
        }
        (i + 1, code)
    })
}

/// Whether `code` contains `word` not as part of a longer identifier.
fn has_word(code: &str, word: &str) -> bool {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    code.match_indices(word).any(|(at, _)| {
        let before = code[..at].chars().next_back();
        let after = code[at + word.len()..].chars().next();
        !before.is_some_and(ident) && !after.is_some_and(ident)
    })
}

/// The places where a file in `files` uses one of `words` in its code.
fn uses(files: &[&(String, String)], words: &[&str]) -> Vec<String> {
    let mut found = Vec::new();
    for (path, text) in files {
        for (line, code) in code_lines(text) {
            for word in words {
                if has_word(&code, word) {
                    found.push(format!("{path}:{line}: `{word}`: {}", code.trim()));
                }
            }
        }
    }
    found
}

fn in_ipc_layer(path: &str) -> bool {
    path.starts_with("shared/ipc/")
}

/// The OS and IPC packages the maths must not depend on.
const OS_PACKAGES: [&str; 4] = ["iceoryx2", "libc", "rustix", "ctrlc"];

#[test]
fn the_maths_depends_on_no_os_or_ipc_package() {
    for package in ["shared", "cmdline"] {
        let tree = package_tree(package);
        assert!(tree.contains(&format!("{package} v")), "{tree}");
        let os: Vec<_> = tree
            .lines()
            .filter(|l| OS_PACKAGES.iter().any(|p| l.starts_with(&format!("{p} v"))))
            .collect();
        assert!(
            os.is_empty(),
            "{package} must not depend on the OS or IPC layer (move this into the ipc \
             crate, or take the value as an argument): {os:?}"
        );
    }
    // The check can fail: the ipc crate does depend on them.
    let ipc = package_tree("ipc");
    assert!(
        OS_PACKAGES
            .iter()
            .all(|p| ipc.contains(&format!("\n{p} v"))),
        "{ipc}"
    );
}

#[test]
fn the_maths_reads_no_clock() {
    let files = sources();
    let maths: Vec<_> = files
        .iter()
        .filter(|(path, _)| path.starts_with("shared/src/") || path.starts_with("shared/tests/"))
        .collect();
    assert!(maths.len() > 15, "{} maths files?", maths.len());
    let found = uses(&maths, &["Instant", "SystemTime", "std::time"]);
    assert!(
        found.is_empty(),
        "the maths must not read a clock (take the value as an argument):\n{}",
        found.join("\n")
    );
}

#[test]
fn services_are_declared_in_one_place() {
    let files = sources();
    let outside: Vec<_> = files
        .iter()
        .filter(|(path, _)| !in_ipc_layer(path) && path != "tests/e2e/tidy.rs")
        .collect();
    let mut found = uses(&outside, &["service_builder", "ServiceName"]);
    for (path, text) in &outside {
        for (line, code) in code_lines(text) {
            if code.contains("\"ap/") {
                found.push(format!("{path}:{line}: a service name: {}", code.trim()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "services and their names belong in the ipc crate (shared/ipc; add a function there):\n{}",
        found.join("\n")
    );
}

// `Service::does_exist` and `Service::details` parse the details file of
// every node attached to the service: called by each UAV, they made a
// swarm's attach grow as n². Only the orchestrator's scans list nodes.
#[test]
fn no_peer_asks_iceoryx2_for_a_services_nodes() {
    let files = sources();
    let code: Vec<_> = files
        .iter()
        .filter(|(path, _)| path.ends_with(".rs") && path != "tests/e2e/tidy.rs")
        .collect();
    let found = uses(&code, &["does_exist", "details"])
        .into_iter()
        .filter(|hit| hit.contains("::does_exist") || hit.contains("::details("))
        .collect::<Vec<_>>();
    assert!(
        found.is_empty(),
        "use ipc::service_exists (one stat), not iceoryx2's node-listing calls:\n{}",
        found.join("\n")
    );
}

// A child started with `DyingWithParent` relies on its own `main` to ask
// for the parent-death signal (no `pre_exec` hook: that made std fork the
// whole parent): every binary's `main` does it first, and no code sets a
// `pre_exec` hook.
#[test]
fn every_binary_dies_with_its_parent_and_no_child_is_forked() {
    let files = sources();
    let mut wrong = Vec::new();
    for main in [
        "orchestrator/src/main.rs",
        "robot/src/main.rs",
        "uav-swarm/src/main.rs",
    ] {
        let text = files
            .iter()
            .find(|(path, _)| path == main)
            .map(|(_, text)| text.as_str())
            .unwrap_or_default();
        let first = text
            .split_once("fn main() -> ExitCode {")
            .and_then(|(_, body)| body.lines().map(str::trim).find(|l| !l.is_empty()));
        if first != Some("ipc::os::die_with_parent_if_asked();") {
            wrong.push(format!("{main}: main starts with {first:?}"));
        }
    }
    let code: Vec<_> = files
        .iter()
        .filter(|(path, _)| path.ends_with(".rs") && path != "tests/e2e/tidy.rs")
        .collect();
    wrong.extend(uses(&code, &["pre_exec"]));
    assert!(
        wrong.is_empty(),
        "start every binary's main with ipc::os::die_with_parent_if_asked() and set no pre_exec hook:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn every_source_file_says_what_it_is_for() {
    let files = sources();
    let missing: Vec<_> = files
        .iter()
        .filter(|(_, text)| {
            let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
            !(first.starts_with("//!") || first.starts_with("/*!"))
        })
        .map(|(path, _)| path.as_str())
        .collect();
    assert!(
        missing.is_empty(),
        "start these files with a `//!` comment saying what they are for:\n{}",
        missing.join("\n")
    );
}

#[test]
fn zenoh_lives_in_uav_swarm_alone() {
    let files = sources();
    let outside: Vec<_> = files
        .iter()
        .filter(|(path, _)| {
            !path.starts_with("uav-swarm/src/remote/") && path != "tests/e2e/tidy.rs"
        })
        .collect();
    let mut found = uses(&outside, &["zenoh"]);
    for manifest in [
        "shared",
        "shared/cmdline",
        "shared/ipc",
        "robot",
        "orchestrator",
    ] {
        let path = root().join(manifest).join("Cargo.toml");
        let text = std::fs::read_to_string(&path).expect("reading a manifest");
        if text.lines().any(|l| l.trim_start().starts_with("zenoh")) {
            found.push(format!("{manifest}/Cargo.toml depends on zenoh"));
        }
    }
    assert!(
        found.is_empty(),
        "Zenoh belongs in uav-swarm/src/remote (ARCHITECTURE.md, \"Where Zenoh lives\"):\n{}",
        found.join("\n")
    );
}

/// The most lines of a source file outside the tests: one a reader takes in
/// at once (a longer one is two jobs, or a job that wants a folder).
const MAX_FILE_LINES: usize = 800;

/// A test file: a crate's `tests/` folders, `tests.rs` beside the code.
fn is_test_file(path: &str) -> bool {
    path.starts_with("tests/") || path.contains("/tests/") || path.ends_with("/tests.rs")
}

#[test]
fn no_source_file_outside_the_tests_is_over_800_lines() {
    let long: Vec<_> = sources()
        .into_iter()
        .filter(|(path, _)| !is_test_file(path))
        .map(|(path, text)| (path, text.lines().count()))
        .filter(|&(_, n)| n > MAX_FILE_LINES)
        .map(|(path, n)| format!("{path}: {n} lines"))
        .collect();
    assert!(
        long.is_empty(),
        "split these files (at most {MAX_FILE_LINES} lines; a module per job):\n{}",
        long.join("\n")
    );
    assert!(is_test_file("shared/src/grid/tests.rs") && !is_test_file("shared/src/grid/mod.rs"));
}

/// The most lines of a function outside the tests without a comment that
/// starts with `// Long` saying why (above it, among its docs and
/// attributes).
const MAX_FN_LINES: usize = 80;

/// The functions of `text` longer than [`MAX_FN_LINES`] with no `// Long`
/// comment: (line, name, lines). A function ends at the first `}` line at
/// its own indentation; the file's `#[cfg(test)]` module is not looked at.
fn long_functions(text: &str) -> Vec<(usize, String, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let tests_start = lines
        .windows(2)
        .position(|w| w[0] == "#[cfg(test)]" && w[1].starts_with("mod "))
        .unwrap_or(lines.len());
    let mut out = Vec::new();
    for (i, line) in lines[..tests_start].iter().enumerate() {
        let body = line.trim_start();
        let indent = &line[..line.len() - body.len()];
        let signature = body
            .strip_prefix("pub ")
            .or_else(|| body.strip_prefix("pub(crate) "))
            .or_else(|| body.strip_prefix("pub(super) "))
            .or_else(|| body.strip_prefix("pub(in crate::pomdp_file) "))
            .unwrap_or(body);
        let Some(rest) = signature.strip_prefix("fn ") else {
            continue;
        };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let Some(open) = (i..lines.len()).find(|&j| {
            let l = lines[j].trim_end();
            l.ends_with('{') || l.ends_with(';')
        }) else {
            continue;
        };
        if lines[open].trim_end().ends_with(';') {
            continue;
        }
        let close = format!("{indent}}}");
        let Some(end) = (open + 1..lines.len()).find(|&j| lines[j] == close) else {
            continue;
        };
        let n = end - i + 1;
        let above = lines[..i]
            .iter()
            .rev()
            .take_while(|l| {
                let t = l.trim_start();
                t.starts_with("//") || t.starts_with("#[")
            })
            .any(|l| l.trim_start().starts_with("// Long"));
        if n > MAX_FN_LINES && !above {
            out.push((i + 1, name, n));
        }
    }
    out
}

#[test]
fn no_function_outside_the_tests_is_over_80_lines_unexplained() {
    let long: Vec<_> = sources()
        .into_iter()
        .filter(|(path, _)| !is_test_file(path) && !path.contains("/benches/"))
        .flat_map(|(path, text)| {
            long_functions(&text)
                .into_iter()
                .map(move |(line, name, n)| format!("{path}:{line}: fn {name}, {n} lines"))
        })
        .collect();
    assert!(
        long.is_empty(),
        "split these functions (at most {MAX_FN_LINES} lines), or say why not in a `// Long: ...` comment above:\n{}",
        long.join("\n")
    );
    // The check can fail: a planted long function is found, its reason heard.
    let body = "    x();\n".repeat(MAX_FN_LINES);
    let planted = format!("fn f() {{\n{body}}}\n");
    assert_eq!(long_functions(&planted).len(), 1);
    assert!(long_functions(&format!("// Long: a table.\n{planted}")).is_empty());
}

#[test]
fn the_run_and_the_study_use_no_tooling() {
    let files = sources();
    let core: Vec<_> = files
        .iter()
        .filter(|(path, _)| {
            path.starts_with("orchestrator/src/run/")
                || path.starts_with("orchestrator/src/experiment/")
                || path == "orchestrator/src/simulate.rs"
        })
        .collect();
    assert!(core.len() > 20, "{} core files?", core.len());
    let found = uses(&core, &["bench", "soak"]);
    assert!(
        found.is_empty(),
        "the run and the study must not use the bench or the soak (ARCHITECTURE.md: they are tooling around the run):\n{}",
        found.join("\n")
    );
}

/// What `cargo tree` lists with `args` (normal and build dependencies),
/// one `name vVERSION` a line.
fn cargo_tree(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO"))
        .args(["tree", "--locked", "-e", "normal,build", "--prefix", "none"])
        .args(args)
        .current_dir(root())
        .output()
        .expect("running cargo tree");
    assert!(
        out.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The packages `cargo build --workspace` compiles with `features`.
fn build_tree(features: &[&str]) -> String {
    cargo_tree(&[&["--workspace"], features].concat())
}

/// The packages `package` depends on (all features), itself first.
fn package_tree(package: &str) -> String {
    cargo_tree(&["--all-features", "-p", package])
}

#[test]
fn the_default_build_compiles_no_zenoh() {
    let zenoh = |tree: &str| {
        tree.lines()
            .filter(|l| l.starts_with("zenoh"))
            .map(str::to_string)
            .collect::<std::collections::BTreeSet<_>>()
    };
    let default = build_tree(&[]);
    assert!(default.contains("iceoryx2 v"), "{default}");
    assert!(
        zenoh(&default).is_empty(),
        "the default build compiles Zenoh (keep it behind uav-swarm's `remote` feature):\n{:?}",
        zenoh(&default)
    );
    // The check can fail: the remote build does have it.
    let remote = build_tree(&["--features", "uav-swarm/remote"]);
    assert!(zenoh(&remote).iter().any(|l| l.starts_with("zenoh v")));
}

#[test]
fn the_checks_see_what_they_look_for() {
    // The checks above must be able to fail: each finds a planted use.
    let planted = (
        "shared/src/fake.rs".to_string(),
        "/*! libc */\n//! x\nuse std::time::Instant; // not a comment use of libc\n/* libc\n libc */ libc::kill\n".to_string(),
    );
    let found = uses(&[&planted], &["Instant", "libc", "std::time"]);
    assert_eq!(found.len(), 3, "{found:?}");
    assert!(!has_word("InstantNoodles", "Instant"));
    assert!(has_word("x: Instant,", "Instant"));
}
