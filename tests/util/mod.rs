//! Helpers of the tests that run the real binary: a temporary folder per
//! test, and runs that must succeed or fail.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `kinecal args…` in `dir`.
pub fn kinecal(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kinecal"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("runs")
}

/// Runs and expects success; returns standard output.
pub fn ok(dir: &Path, args: &[&str]) -> String {
    let o = kinecal(dir, args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// Runs and expects failure with exit code 1 (refused input) and no panic;
/// returns standard error.
pub fn fails(dir: &Path, args: &[&str]) -> String {
    let o = kinecal(dir, args);
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(!o.status.success(), "{args:?} should fail");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    err
}

/// Runs and expects exit code `code`; returns standard error.
pub fn exits(dir: &Path, args: &[&str], code: i32) -> String {
    let o = kinecal(dir, args);
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    err
}

/// A test's own empty folder, removed with everything in it when the test
/// passes (kept when it fails, to be looked at).
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A new empty folder for one test, in the system's temporary folder.
pub fn tempdir(name: &str) -> TempDir {
    let d = std::env::temp_dir().join(format!("kinecal-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    TempDir(d)
}

/// SplitMix64: a seeded generator of the tests' own (the library's is private).
pub struct Gen(pub u64);

impl Gen {
    /// The next 64 bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, n)`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let (u1, u2) = (1.0 - self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The commands of the plan `poses.csv` in `dir`, a truth of `seed` and the
/// virtual tracker's measurements: cmd.csv, truth.toml, m.csv.
pub fn simulate_plan(dir: &Path, seed: &str) {
    ok(dir, &["ik", "--poses", "poses.csv", "--out", "cmd.csv"]);
    ok(dir, &["truth", "--seed", seed, "--out", "truth.toml"]);
    ok(
        dir,
        &[
            "simulate",
            "--truth",
            "truth.toml",
            "--commands",
            "cmd.csv",
            "--out",
            "m.csv",
        ],
    );
}

/// The paper's grid planned (poses.csv), then [`simulate_plan`].
pub fn simulated_grid(dir: &Path, seed: &str) {
    ok(dir, &["plan", "--out", "poses.csv"]);
    simulate_plan(dir, seed);
}

/// A small tilted plan of the built-in UR10 (one layer, a 2 x 2 grid of
/// 100 mm, tilted 10°) written to `poses`, and its commands to `commands`.
pub fn small_ur10_plan(dir: &Path, poses: &str, commands: &str) {
    ok(
        dir,
        &[
            "plan", "--robot", "ur10", "--tilt", "10", "--layers", "0", "--grid", "2", "--size",
            "100", "--out", poses,
        ],
    );
    ok(
        dir,
        &["ik", "--robot", "ur10", "--poses", poses, "--out", commands],
    );
}
