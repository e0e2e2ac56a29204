//! The evidence for the vendored TLS link (third_party/README.md): the stress
//! reproducer `third_party/tls-stress` drives one TLS link from a reading and a
//! writing task at once, both ways, on four links at a time, links made anew every
//! 200 ms. The published `zenoh-link-tls` 1.10.2 fails it (a write sees rustls's
//! connection state mid-way through a concurrent read — "handshake not complete" —
//! or a link wedges, or the process dies of corrupted memory); the patched one
//! moves gigabytes intact.
//!
//! The reproducer is its own Cargo workspace (coop's `[patch]` would replace the
//! published crate in it); this test builds it, in release, under `target/`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn build() -> PathBuf {
    let root = root();
    let target = root.join("target/tls-stress");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["build", "--release", "--locked", "--manifest-path"])
        .arg(root.join("third_party/tls-stress/Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "building the reproducer failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    target.join("release/tls-stress")
}

fn run(exe: &Path, variant: &str, seconds: &str) -> Output {
    Command::new(exe)
        .args([variant, seconds, "4", "65000", "200"])
        .output()
        .unwrap()
}

/// What a run printed, its exit status first.
fn told(o: &Output) -> String {
    format!(
        "{}: {}{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn the_published_tls_link_fails_the_stress_run_and_the_patched_one_passes() {
    use std::os::unix::process::ExitStatusExt;
    let exe = build();
    // Measured: every one of 30 runs failed within 0.1 s ("handshake not complete";
    // before the first-failure exit, a third of them wedged instead).
    let published: Vec<Output> = (0..3).map(|_| run(&exe, "published", "10")).collect();
    for o in &published {
        println!("published: {}", told(o));
    }
    let failed = published
        .iter()
        .filter(|o| {
            o.status.signal().is_some()
                || (o.status.code() == Some(1)
                    && String::from_utf8_lossy(&o.stderr).contains("FAILED:"))
        })
        .count();
    assert!(
        failed >= 1,
        "the published crate passed 3 stress runs of 10 s: the reproducer no longer reproduces"
    );
    // The patched link, over the same load: 3 runs of 5 s, every byte intact.
    for _ in 0..3 {
        let o = run(&exe, "patched", "5");
        println!("patched: {}", told(&o));
        assert!(o.status.success(), "{}", told(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains("intact"));
    }
}
