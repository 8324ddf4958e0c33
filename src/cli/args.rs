//! Flags shared by several commands (defined once, flattened into each),
//! the choice flags as enums (listed by `--help`), and output helpers.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use kinecal::Model;

/// `--robot`.
#[derive(clap::Args)]
pub struct RobotArg {
    /// Built-in robot (paper, 6r, ur10) or a description file (.toml: built-in format or D-H table; .urdf).
    #[arg(long, default_value = "paper")]
    pub robot: String,
}

impl RobotArg {
    /// The robot named.
    pub fn load(&self) -> Result<Model> {
        kinecal::load_robot(&self.robot).with_context(|| format!("loading robot '{}'", self.robot))
    }
}

/// `--out FILE [--force]`.
#[derive(clap::Args)]
pub struct OutArgs {
    /// Output file.
    #[arg(long)]
    pub out: PathBuf,
    /// Overwrite the output if it exists.
    #[arg(long)]
    pub force: bool,
}

impl OutArgs {
    /// Refuses an existing output before any work is done.
    pub fn check(&self) -> Result<()> {
        check_writable(&self.out, self.force)
    }

    /// Writes `content` (atomically; refused if the file exists without `--force`).
    pub fn write(&self, content: &str) -> Result<()> {
        kinecal::io::write_new(&self.out, content, self.force).map_err(with_force_hint)?;
        eprintln!("wrote {}", self.out.display());
        Ok(())
    }
}

/// Refuses to touch an existing `path` unless `force`.
pub fn check_writable(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        return Err(with_force_hint(kinecal::Error::Exists {
            path: path.display().to_string(),
        }));
    }
    Ok(())
}

/// The library's "exists" error with the flag that overrides it.
pub fn with_force_hint(e: kinecal::Error) -> anyhow::Error {
    match e {
        kinecal::Error::Exists { .. } => {
            anyhow::Error::new(e).context("pass --force to overwrite it")
        }
        e => e.into(),
    }
}

/// `--json`.
#[derive(clap::Args)]
pub struct JsonArg {
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Prints a JSON value, or the text.
pub fn emit(
    json: bool,
    value: impl FnOnce() -> serde_json::Value,
    text: impl FnOnce() -> String,
) -> Result<()> {
    if json {
        print(&format!("{}\n", serde_json::to_string_pretty(&value())?))
    } else {
        print(&text())
    }
}

/// Writes to standard output; a closed pipe is an error that
/// [`is_broken_pipe`] recognises, so the program ends quietly.
pub fn print(s: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(s.as_bytes())?;
    out.flush()?;
    Ok(())
}

/// The message of an error, its causes joined by ": ". A library option
/// error names its setting (`lost_rate`); on the command line that is the
/// flag `--lost-rate`.
pub fn message(e: &anyhow::Error) -> String {
    let text = format!("{e:#}");
    match e.chain().find_map(|c| c.downcast_ref::<kinecal::Error>()) {
        Some(kinecal::Error::Option { option, .. }) => {
            let flag = format!("--{}", option.replace('_', "-"));
            text.replacen(&format!("{option}: "), &format!("{flag}: "), 1)
        }
        _ => text,
    }
}

/// Whether an error is standard output closed by its reader.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Prints library warnings to standard error.
pub fn warn_all(warnings: &[String]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

/// A progress bar on standard error, shown only once the work has taken a second.
pub fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::with_draw_target(
        Some(len),
        indicatif::ProgressDrawTarget::hidden(),
    );
    pb.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({elapsed})")
            .expect("static template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// Makes a hidden bar visible once the work has lasted a second.
pub fn show_when_slow(
    pb: &indicatif::ProgressBar,
    start: std::time::Instant,
    shown: &std::sync::atomic::AtomicBool,
) {
    if start.elapsed().as_secs_f64() > 1.0
        && !shown.swap(true, std::sync::atomic::Ordering::Relaxed)
    {
        pb.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    }
}

/// Refuses the flags of `other` that were given (`(given, flag)`): they
/// belong to another kind of robot than `robot`, for the reason `why`.
pub fn refuse_flags_of_another_path(other: &[(bool, &str)], robot: &str, why: &str) -> Result<()> {
    let given: Vec<&str> = other.iter().filter(|(g, _)| *g).map(|(_, f)| *f).collect();
    if given.is_empty() {
        return Ok(());
    }
    anyhow::bail!("{}: not for robot '{robot}' ({why})", given.join(", "))
}

/// The largest seed a flag takes: the runs derive further seeds by adding
/// their loop and run numbers (up to 10^4 runs, 1000 per loop), which must
/// not wrap around.
pub const MAX_SEED: u64 = 1 << 48;

/// The flags whose value is a file (or folder) the command writes.
const OUTPUT_FLAGS: [&str; 2] = ["out", "covariance"];

/// The files `import` writes into its `--out` folder.
pub const IMPORT_OUTPUTS: [&str; 2] = ["measurements.csv", "poses.csv"];

/// Why these command-line arguments would write over a file they also
/// read (or one output over another), if they would: every flag value
/// that names an existing file is an input, except those of
/// [`OUTPUT_FLAGS`]; `import --out DIR` writes [`IMPORT_OUTPUTS`] in DIR.
/// `--force` allows replacing an earlier output, never an input.
pub fn output_over_input(args: &[std::ffi::OsString]) -> Option<String> {
    // `--flag value` and `--flag=value`
    let mut pairs: Vec<(String, PathBuf)> = Vec::new();
    for (i, a) in args.iter().enumerate() {
        let a = a.to_string_lossy();
        let Some(flag) = a.strip_prefix("--") else {
            continue;
        };
        match (flag.split_once('='), args.get(i + 1)) {
            (Some((f, v)), _) => pairs.push((f.to_string(), PathBuf::from(v))),
            (None, Some(v)) => pairs.push((flag.to_string(), PathBuf::from(v))),
            (None, None) => {}
        }
    }
    let import = args.get(1).is_some_and(|c| c == "import");
    let canonical = |p: &Path| std::fs::canonicalize(p).ok();
    let mut outputs: Vec<(&str, PathBuf, PathBuf)> = Vec::new();
    for (f, p) in &pairs {
        if !OUTPUT_FLAGS.contains(&f.as_str()) {
            continue;
        }
        let mut written: Vec<PathBuf> = if import && f == "out" {
            IMPORT_OUTPUTS.iter().map(|n| p.join(n)).collect()
        } else {
            vec![p.clone()]
        };
        // each written beside first, as OUT.kinecal-partial
        let partial: Vec<PathBuf> = written
            .iter()
            .map(|w| kinecal::io::stream::partial_path(w))
            .collect();
        written.extend(partial);
        for w in written {
            // an output not yet written is no file read here; its folder is
            let key = canonical(&w).or_else(|| {
                let name = w.file_name()?;
                let parent = w.parent().filter(|d| !d.as_os_str().is_empty());
                Some(canonical(parent.unwrap_or(Path::new(".")))?.join(name))
            });
            if let Some(key) = key {
                if let Some((g, _, _)) = outputs.iter().find(|(_, _, k)| *k == key) {
                    return Some(format!(
                        "--{f} {} and --{g} name the same file: give each output a name of its own",
                        w.display()
                    ));
                }
                outputs.push((f, w, key));
            }
        }
    }
    for (f, p) in &pairs {
        if OUTPUT_FLAGS.contains(&f.as_str()) || !p.is_file() {
            continue;
        }
        let Some(key) = canonical(p) else { continue };
        if let Some((g, w, _)) = outputs.iter().find(|(_, _, k)| *k == key) {
            return Some(format!(
                "--{g} would write {} over the file given to --{f}: an output never replaces an input, not even with --force; choose another name",
                w.display()
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<std::ffi::OsString> {
        s.split_whitespace().map(Into::into).collect()
    }

    #[test]
    fn an_output_over_an_input_or_another_output_is_refused() {
        let d = std::env::temp_dir().join(format!("kinecal-args-{}", std::process::id()));
        std::fs::create_dir_all(d.join("sub")).unwrap();
        for f in ["p.csv", "m.csv", "sub/measurements.csv"] {
            std::fs::write(d.join(f), "x").unwrap();
        }
        let p = |f: &str| d.join(f).display().to_string();
        // the same file by another spelling
        let other = format!("{}/sub/../p.csv", d.display());
        for (line, flags) in [
            (
                format!("k ik --poses {} --out {other} --force", p("p.csv")),
                ("out", "poses"),
            ),
            (
                format!(
                    "k identify --measurements={} --out {}",
                    p("m.csv"),
                    p("m.csv")
                ),
                ("out", "measurements"),
            ),
            (
                format!(
                    "k import --input {} --out {}",
                    p("sub/measurements.csv"),
                    p("sub")
                ),
                ("out", "input"),
            ),
        ] {
            let e = output_over_input(&args(&line)).unwrap_or_else(|| panic!("{line}"));
            assert!(
                e.contains(&format!("--{}", flags.0)) && e.contains(&format!("--{}", flags.1)),
                "{line}: {e}"
            );
        }
        // nor the partial file an output is written to first
        std::fs::write(d.join("c.csv.kinecal-partial"), "x").unwrap();
        let e = output_over_input(&args(&format!(
            "k compensate --poses {} --out {}",
            p("c.csv.kinecal-partial"),
            p("c.csv")
        )))
        .unwrap();
        assert!(e.contains("--out") && e.contains("--poses"), "{e}");
        let e = output_over_input(&args(&format!(
            "k identify --measurements {} --out {} --covariance {}",
            p("m.csv"),
            p("new.toml"),
            p("new.toml")
        )))
        .unwrap();
        assert!(e.contains("--covariance") && e.contains("--out"), "{e}");
        // distinct files, and an existing output replaced with --force, pass
        for line in [
            format!("k ik --poses {} --out {}", p("p.csv"), p("c.csv")),
            format!("k ik --poses {} --out {} --force", p("p.csv"), p("m.csv")),
            format!("k import --input {} --out {}", p("p.csv"), p("sub")),
        ] {
            assert_eq!(output_over_input(&args(&line)), None, "{line}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }
}
