//! Where the command line's results go, written so that nothing computed is lost:
//!
//! - every output path is checked before the work starts ([`preflight`]), so a typo in
//!   `--out` fails in a second, not after an hour of solving;
//! - files are written to a temporary file in the target's folder and renamed over the target
//!   ([`write_atomic`], [`with_temp`], [`AtomicFile`]): a crash, SIGKILL or full disk during the
//!   write leaves the old file whole (rename is atomic on POSIX);
//! - standard output and standard error are written with [`say!`] and [`note!`], which never
//!   panic: a closed pipe (`dircol … | head`) stops the printing and nothing else, and any
//!   other failure (`>/dev/full`) is remembered and reported once at the end ([`finish`]).
//!
//! The commands write their files first and print their summary after, so a failing terminal
//! cannot lose a file.

use crate::CliError;
use std::ffi::OsString;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

/// Standard output has been closed by the reader (EPIPE): print nothing more.
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);
/// The first failure writing standard output other than a closed pipe.
static STDOUT_ERROR: Mutex<Option<String>> = Mutex::new(None);

/// Prints a line (formatted like `println!`) to standard output without ever panicking.
macro_rules! say {
    () => { $crate::output::print_stdout("\n") };
    ($($arg:tt)*) => { $crate::output::print_stdout(&format!("{}\n", format_args!($($arg)*))) };
}

/// Prints a line (formatted like `eprintln!`) to standard error; failures are ignored (there
/// is nowhere left to report them).
macro_rules! note {
    ($($arg:tt)*) => { $crate::output::print_stderr(&format!("{}\n", format_args!($($arg)*))) };
}

/// Writes `text` to standard output: after a closed pipe nothing more is written; another
/// failure is remembered for [`finish`].
pub fn print_stdout(text: &str) {
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        STDOUT_CLOSED.store(true, Ordering::Relaxed);
        if e.kind() != io::ErrorKind::BrokenPipe {
            let mut slot = STDOUT_ERROR.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| e.to_string());
        }
    }
}

/// Whether standard output has failed or been closed (nothing more is printed).
pub fn stdout_closed() -> bool {
    STDOUT_CLOSED.load(Ordering::Relaxed)
}

/// Writes `text` to standard error, ignoring failures.
pub fn print_stderr(text: &str) {
    let _ = io::stderr().lock().write_all(text.as_bytes());
}

/// The outcome of a command once its files are written: a failure to write standard output
/// (other than a closed pipe) becomes an error, so the exit status says that something the
/// user asked for did not arrive.
pub fn finish(result: Result<(), CliError>) -> Result<(), CliError> {
    result?;
    let slot = STDOUT_ERROR.lock().unwrap_or_else(|p| p.into_inner());
    match slot.as_ref() {
        Some(e) => Err(CliError(format!(
            "cannot write to standard output: {e} (files given with --out and friends were written)"
        ))),
        None => Ok(()),
    }
}

/// A temporary path in the same folder as `target`, unique within this process.
fn temp_path(target: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut name = OsString::from(".");
    name.push(target.file_name().unwrap_or_default());
    name.push(format!(".{}-{n}.tmp", std::process::id()));
    target.with_file_name(name)
}

/// The error for a file that cannot be written.
fn cannot_write(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError(format!("cannot write {}: {e}", path.display()))
}

/// `--out` and `--plot`, the output files of `solve`, `robust` and `policy eval` (each
/// command's description says what they hold).
#[derive(clap::Args)]
pub struct Outputs {
    /// Write the results as JSON.
    #[arg(long, value_name = "RESULT.json")]
    pub out: Option<PathBuf>,
    /// Draw the results as SVG.
    #[arg(long, value_name = "FIG.svg")]
    pub plot: Option<PathBuf>,
}

impl Outputs {
    /// [`preflight`] on both paths.
    pub fn preflight(&self) -> Result<(), CliError> {
        preflight([
            ("--out", self.out.as_deref()),
            ("--plot", self.plot.as_deref()),
        ])
    }

    /// Says which of the two files were written.
    pub fn say_written(&self) {
        for path in [&self.out, &self.plot].into_iter().flatten() {
            say!("  wrote {}", path.display());
        }
    }
}

/// Checks, before any work, that each of `paths` can be written: not a folder, and its folder
/// exists and accepts a new file (created and removed again). The old file, if any, is left
/// alone. Names the option (`--out`) with the path.
pub fn preflight<'a>(
    paths: impl IntoIterator<Item = (&'a str, Option<&'a Path>)>,
) -> Result<(), CliError> {
    let mut seen: Vec<&Path> = Vec::new();
    for (option, path) in paths {
        let Some(path) = path else { continue };
        let fail = |why: String| CliError(format!("{option} {}: {why}", path.display()));
        if path.as_os_str().is_empty() {
            return Err(fail("an empty path".into()));
        }
        if path.is_dir() {
            return Err(fail("is a folder, not a file".into()));
        }
        if let Some(other) = seen.iter().find(|p| **p == path) {
            return Err(fail(format!(
                "names the same file as another output ({})",
                other.display()
            )));
        }
        seen.push(path);
        let probe = temp_path(path);
        match File::create(&probe) {
            Ok(_) => {
                let _ = std::fs::remove_file(&probe);
            }
            Err(e) => {
                let folder = match path.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p,
                    _ => Path::new("."),
                };
                let why = if folder.is_dir() {
                    format!("cannot create a file in {}: {e}", folder.display())
                } else {
                    format!("the folder {} does not exist", folder.display())
                };
                return Err(fail(why));
            }
        }
    }
    Ok(())
}

/// A file written through a temporary file beside it and renamed over the target by
/// [`AtomicFile::commit`]; dropped uncommitted (an error, a panic), the temporary file is
/// removed and the target is untouched.
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    pub fn create(target: &Path) -> Result<Self, CliError> {
        let temp = temp_path(target);
        let file = File::create(&temp).map_err(|e| cannot_write(target, e))?;
        Ok(AtomicFile {
            target: target.to_path_buf(),
            temp,
            writer: Some(BufWriter::with_capacity(1 << 20, file)),
        })
    }

    /// Flushes, syncs and renames the temporary file over the target.
    pub fn commit(mut self) -> Result<(), CliError> {
        let writer = self.writer.take().expect("not yet committed");
        let file = writer
            .into_inner()
            .map_err(|e| cannot_write(&self.target, e.error()))?;
        file.sync_all().map_err(|e| cannot_write(&self.target, e))?;
        drop(file);
        std::fs::rename(&self.temp, &self.target).map_err(|e| cannot_write(&self.target, e))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer.as_mut().expect("not committed").write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.writer.as_mut().expect("not committed").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Writes `bytes` to `path` atomically (a temporary file renamed over it).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes).map_err(|e| cannot_write(path, e))?;
    file.commit()
}

/// A temporary path beside `target` for writers that take a path (plotters' SVG backend):
/// [`TempPath::commit`] renames it over the target; dropped uncommitted, it is removed and the
/// target is untouched.
pub struct TempPath {
    temp: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl TempPath {
    pub fn new(target: &Path) -> Self {
        TempPath {
            temp: temp_path(target),
            target: target.to_path_buf(),
            committed: false,
        }
    }

    /// Where the writer writes.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    pub fn commit(mut self) -> Result<(), CliError> {
        self.committed = true;
        std::fs::rename(&self.temp, &self.target).map_err(|e| {
            let _ = std::fs::remove_file(&self.temp);
            cannot_write(&self.target, e)
        })
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dircol-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn an_uncommitted_file_leaves_the_old_one_whole() {
        let dir = scratch_dir("uncommitted");
        let target = dir.join("r.json");
        std::fs::write(&target, "old").unwrap();
        {
            let mut f = AtomicFile::create(&target).unwrap();
            f.write_all(b"half of the new").unwrap();
            // dropped without commit: an error in the middle of writing
        }
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temp left");
        write_atomic(&target, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    }

    #[test]
    fn preflight_refuses_missing_folders_and_folders_and_keeps_old_files() {
        let dir = scratch_dir("preflight");
        let missing = dir.join("no/such/x.json");
        let e = preflight([("--out", Some(missing.as_path()))]).unwrap_err();
        assert!(
            e.0.contains("--out") && e.0.contains("does not exist"),
            "{}",
            e.0
        );
        let e = preflight([("--plot", Some(dir.as_path()))]).unwrap_err();
        assert!(e.0.contains("is a folder"), "{}", e.0);
        let old = dir.join("old.json");
        std::fs::write(&old, "keep").unwrap();
        preflight([("--out", Some(old.as_path())), ("--plot", None)]).unwrap();
        assert_eq!(std::fs::read_to_string(&old).unwrap(), "keep");
        let e = preflight([
            ("--out", Some(old.as_path())),
            ("--plot", Some(old.as_path())),
        ])
        .unwrap_err();
        assert!(e.0.contains("same file"), "{}", e.0);
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            1,
            "probes removed"
        );
    }
}
