//! All-or-nothing output: files are written into a hidden staging directory and moved into
//! place only when every one of them has been written, so a failed command leaves nothing
//! behind. The staging directory is created before any computation, which is also how an
//! unwritable destination is detected up front.

use anyhow::{Context as _, Result, anyhow};
use std::fs;
use std::path::{Path, PathBuf};

/// A directory being filled.
pub struct Staging {
    dest: PathBuf,
    tmp: PathBuf,
    dest_existed: bool,
    done: bool,
}

fn tmp_name(base: &str) -> String {
    format!(".{base}.inscoast-tmp-{}", std::process::id())
}

impl Staging {
    /// Prepares to write into `dest` (created if missing; its parent must exist).
    pub fn new(dest: &Path) -> Result<Self> {
        let shown = dest.display();
        let dest_existed = match fs::metadata(dest) {
            Ok(m) if m.is_dir() => true,
            Ok(_) => return Err(anyhow!("--out {shown}: exists and is not a directory")),
            Err(_) => false,
        };
        let tmp = if dest_existed {
            dest.join(tmp_name("out"))
        } else {
            let name = dest
                .file_name()
                .with_context(|| format!("--out {shown}: not a directory name"))?
                .to_string_lossy()
                .into_owned();
            let parent = match dest.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            };
            parent.join(tmp_name(&name))
        };
        fs::create_dir(&tmp).map_err(|e| anyhow!("--out {shown}: cannot write there ({e})"))?;
        Ok(Self {
            dest: dest.to_path_buf(),
            tmp,
            dest_existed,
            done: false,
        })
    }

    /// Path of `name` inside the staging directory.
    pub fn path(&self, name: &str) -> PathBuf {
        self.tmp.join(name)
    }

    /// Writes one file into the staging directory.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        fs::write(self.path(name), bytes).with_context(|| format!("writing {name}"))
    }

    /// Moves everything into `dest`. Returns the final directory.
    pub fn commit(mut self) -> Result<PathBuf> {
        let err = |e: std::io::Error| anyhow!("--out {}: {e}", self.dest.display());
        if self.dest_existed {
            let mut names: Vec<_> = fs::read_dir(&self.tmp)
                .map_err(err)?
                .filter_map(|e| e.ok().map(|e| e.file_name()))
                .collect();
            names.sort();
            for n in names {
                fs::rename(self.tmp.join(&n), self.dest.join(&n)).map_err(err)?;
            }
            fs::remove_dir(&self.tmp).map_err(err)?;
        } else {
            fs::rename(&self.tmp, &self.dest).map_err(err)?;
        }
        self.done = true;
        Ok(self.dest.clone())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_dir_all(&self.tmp);
        }
    }
}

/// One file written all-or-nothing: the temporary sibling is created at once (so an
/// unwritable path fails before any work) and renamed over `dest` at the end.
pub struct StagedFile {
    dest: PathBuf,
    tmp: PathBuf,
    done: bool,
}

impl StagedFile {
    pub fn new(dest: &Path, flag: &str) -> Result<Self> {
        let shown = dest.display();
        if dest.is_dir() {
            return Err(anyhow!("{flag} {shown}: is a directory"));
        }
        let name = dest
            .file_name()
            .with_context(|| format!("{flag} {shown}: not a file name"))?
            .to_string_lossy()
            .into_owned();
        let tmp = dest.with_file_name(tmp_name(&name));
        fs::File::create(&tmp).map_err(|e| anyhow!("{flag} {shown}: cannot write there ({e})"))?;
        Ok(Self {
            dest: dest.to_path_buf(),
            tmp,
            done: false,
        })
    }

    pub fn commit(mut self, bytes: &[u8]) -> Result<()> {
        let shown = self.dest.display().to_string();
        fs::write(&self.tmp, bytes).with_context(|| shown.clone())?;
        fs::rename(&self.tmp, &self.dest).with_context(|| shown.clone())?;
        self.done = true;
        Ok(())
    }
}

impl Drop for StagedFile {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Writes to stdout. A closed pipe (`inscoast … | head`) is not an error of the tool: the
/// rest of the text is dropped and the command finishes its work (files are still written).
pub fn say(text: &str) {
    use std::io::Write;
    if let Err(e) = std::io::stdout().lock().write_all(text.as_bytes())
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        eprintln!("error: writing to stdout: {e}");
    }
}

#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::output::say(&format!($($t)*)) };
}

#[macro_export]
macro_rules! outln {
    () => { $crate::output::say("\n") };
    ($($t:tt)*) => { $crate::output::say(&format!("{}\n", format!($($t)*))) };
}
