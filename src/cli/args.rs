//! Flags shared by several commands (defined once, flattened into each),
//! the choice flags as enums (listed by `--help`), and output helpers.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use kinecal::Model;

/// `--robot`.
#[derive(clap::Args)]
pub struct RobotArg {
    /// Built-in robot (paper, 6r) or a description FILE.toml.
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
