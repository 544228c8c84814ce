//! Records what the binary is built from, for each run's `run.json`: the git commit of the tree,
//! whether the parts of it that go into the binary had uncommitted changes, and the build
//! profile. A tree without git (a source archive) says `unknown`.

use std::path::Path;
use std::process::Command;

/// The paths whose contents make the binary: a change under one of them is a dirty build.
const BUILD_INPUTS: [&str; 5] = ["nodes", "msgs", "patches", "Cargo.toml", "Cargo.lock"];

fn git(root: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("-C")
        .arg(root)
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let root = Path::new(&manifest).join("../..");
    let commit = git(&root, &["rev-parse", "HEAD"]);
    let mut args = vec!["status", "--porcelain", "--"];
    args.extend(BUILD_INPUTS);
    let dirty = commit
        .as_ref()
        .and_then(|_| git(&root, &args))
        .map(|s| !s.is_empty());
    println!(
        "cargo:rustc-env=LIFELONG_COMMIT={}",
        commit.as_deref().unwrap_or("unknown")
    );
    println!(
        "cargo:rustc-env=LIFELONG_DIRTY={}",
        match dirty {
            Some(true) => "true",
            Some(false) => "false",
            None => "unknown",
        }
    );
    println!(
        "cargo:rustc-env=LIFELONG_PROFILE={}",
        std::env::var("PROFILE").unwrap_or_else(|_| "unknown".into())
    );
    // Again after a commit (HEAD's ref and the index change) or any change to the inputs.
    if let Some(dir) = git(&root, &["rev-parse", "--absolute-git-dir"]) {
        let dir = Path::new(&dir);
        println!("cargo:rerun-if-changed={}", dir.join("HEAD").display());
        println!("cargo:rerun-if-changed={}", dir.join("index").display());
        if let Some(head_ref) = git(&root, &["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={}", dir.join(head_ref).display());
        }
    }
    for input in BUILD_INPUTS {
        println!("cargo:rerun-if-changed={}", root.join(input).display());
    }
}
