//! The NumPy comparison script (`benches/reference/compare.sh`) refuses bad
//! settings by name before it builds or runs anything, so these checks need
//! neither Python nor a release build.

use std::process::Command;

/// Runs the script with `env` and without building; its exit code and stderr.
fn compare(env: &[(&str, &str)]) -> (Option<i32>, String) {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/reference/compare.sh");
    let out = Command::new("bash")
        .arg(script)
        .env("NO_BUILD", "1")
        .envs(env.iter().copied())
        .output()
        .expect("bash runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn rounds_that_are_not_a_whole_number_are_refused() {
    for bad in ["0", "00", "-2", "1.5", "three"] {
        let (code, err) = compare(&[("ROUNDS", bad)]);
        assert_eq!(code, Some(1), "ROUNDS={bad}: {err}");
        assert!(
            err.contains(&format!(
                "ROUNDS={bad}: a whole number of rounds, 1 or more"
            )),
            "ROUNDS={bad}: {err}"
        );
    }
}

#[test]
fn a_before_that_is_not_an_executable_file_is_refused() {
    let dir = std::env::temp_dir();
    let missing = dir.join("kinecal-no-such-build");
    for bad in [dir.to_str().unwrap(), missing.to_str().unwrap()] {
        let (code, err) = compare(&[("BEFORE", bad)]);
        assert_eq!(code, Some(1), "BEFORE={bad}: {err}");
        assert!(
            err.contains(&format!("BEFORE={bad}: not an executable kinecal")),
            "BEFORE={bad}: {err}"
        );
    }
}
