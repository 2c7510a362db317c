//! Files in and out, the same way for every command. Inputs are regular files under a
//! size cap (a FIFO would block a read, `/dev/zero` never ends); input folders are walked
//! once per real path (a symlink loop ends where it starts again); outputs never replace
//! a special file or a symlink, never land in a missing folder after the work is done,
//! and `-` is stdout.

use std::collections::HashSet;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The largest input file read unless the pipeline says otherwise (2 GiB).
pub const MAX_FILE_BYTES: u64 = 2 << 30;

/// A file that cannot be read or written, and why.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The message holds `err` (not a source too, or `{:#}` would print it twice).
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{}: {reason}", path.display())]
    Refused { path: PathBuf, reason: String },
}

impl FileError {
    /// The reason without the path (what a reject row records).
    #[must_use]
    pub fn reason(&self) -> String {
        match self {
            FileError::Io { err, .. } => err.to_string(),
            FileError::Refused { reason, .. } => reason.clone(),
        }
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> FileError + '_ {
    move |err| FileError::Io {
        path: path.to_path_buf(),
        err,
    }
}

fn refused(path: &Path, reason: impl Into<String>) -> FileError {
    FileError::Refused {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// What a file system entry is, in words (`a FIFO`, `a symlink`, ...).
fn kind(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    match () {
        () if t.is_file() => "a regular file",
        () if t.is_dir() => "a folder",
        () if t.is_symlink() => "a symlink",
        () if t.is_fifo() => "a FIFO",
        () if t.is_socket() => "a socket",
        () if t.is_block_device() => "a block device",
        () if t.is_char_device() => "a character device",
        () => "not a regular file",
    }
}

/// Reads the regular file at `path` (symlinks followed), refusing anything else and any
/// file over `cap` bytes.
pub fn read_file(path: &Path, cap: u64) -> Result<Vec<u8>, FileError> {
    let meta = std::fs::metadata(path).map_err(io(path))?;
    if !meta.is_file() {
        return Err(refused(
            path,
            format!("{}, not a regular file: not read", kind(&meta)),
        ));
    }
    let too_big = |n: u64| {
        refused(
            path,
            format!("{n} bytes, over the cap of {cap} (the pipeline's max_file_bytes)"),
        )
    };
    if meta.len() > cap {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    let file = std::fs::File::open(path).map_err(io(path))?;
    file.take(cap + 1)
        .read_to_end(&mut bytes)
        .map_err(io(path))?;
    if bytes.len() as u64 > cap {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_file`] as UTF-8 text, capped at [`MAX_FILE_BYTES`].
pub fn read_text(path: &Path) -> Result<String, FileError> {
    String::from_utf8(read_file(path, MAX_FILE_BYTES)?).map_err(|e| refused(path, e.to_string()))
}

/// An input folder walked: the files found, and the folders not walked again.
#[derive(Debug, Default)]
pub struct Walk {
    /// `/`-separated paths relative to the root, sorted. Special files with a matching
    /// extension are listed too: [`read_file`] refuses them, so they end in the rejects.
    pub files: Vec<String>,
    /// Folders (relative paths) that lead to a real folder already walked (symlink loops
    /// and second links), with that folder.
    pub skipped: Vec<(String, PathBuf)>,
}

/// Every file under `root` whose extension is one of `extensions` (ASCII case ignored).
/// Symlinks are followed, each real folder once.
pub fn walk(root: &Path, extensions: &[&str]) -> Result<Walk, FileError> {
    let meta = std::fs::metadata(root).map_err(io(root))?;
    if !meta.is_dir() {
        return Err(refused(root, format!("{}, not a folder", kind(&meta))));
    }
    let mut out = Walk::default();
    let mut seen: HashSet<PathBuf> = HashSet::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let real = std::fs::canonicalize(&dir).map_err(io(&dir))?;
        if !seen.insert(real.clone()) {
            out.skipped.push((relative(root, &dir), real));
            continue;
        }
        for entry in std::fs::read_dir(&dir).map_err(io(&dir))? {
            let path = entry.map_err(io(&dir))?.path();
            // A dangling symlink has no metadata: listed as a file, refused when read.
            if std::fs::metadata(&path).is_ok_and(|m| m.is_dir()) {
                stack.push(path);
            } else if path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| extensions.iter().any(|x| e.eq_ignore_ascii_case(x)))
            {
                out.files.push(relative(root, &path));
            }
        }
    }
    out.files.sort();
    out.skipped.sort();
    Ok(out)
}

fn relative(root: &Path, path: &Path) -> String {
    let rel = path.strip_prefix(root).unwrap_or(path);
    let parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    parts.join("/")
}

/// Where a command writes one file: stdout (`-`) or a path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Output {
    Stdout,
    File(PathBuf),
}

impl Output {
    /// Checks an output before any work is done: `-` is stdout; a path needs one of
    /// `extensions` (the formats the command writes), an existing folder, and when it
    /// exists it must be a regular file (not a symlink, FIFO or device), replaced only
    /// with `force`.
    pub fn check(path: &Path, extensions: &[&str], force: bool) -> Result<Output, FileError> {
        if path == Path::new("-") {
            return Ok(Output::Stdout);
        }
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !extensions.iter().any(|x| ext.eq_ignore_ascii_case(x)) {
            let wanted: Vec<String> = extensions.iter().map(|x| format!(".{x}")).collect();
            return Err(refused(
                path,
                format!(
                    "this command writes {} (or - for stdout), not {}",
                    wanted.join(", "),
                    if ext.is_empty() {
                        "a file without extension".into()
                    } else {
                        format!(".{ext}")
                    }
                ),
            ));
        }
        check_parent(path)?;
        if regular_or_absent(path)? && !force {
            return Err(refused(path, "exists; give --force to replace it"));
        }
        Ok(Output::File(path.to_path_buf()))
    }

    /// Writes `bytes`: to stdout, or to a temporary file beside the target that is then
    /// renamed over it (no reader sees half a file).
    pub fn write(&self, bytes: &[u8]) -> Result<(), FileError> {
        match self {
            Output::Stdout => {
                let mut out = std::io::stdout().lock();
                out.write_all(bytes)
                    .and_then(|()| out.flush())
                    .map_err(io(Path::new("stdout")))
            }
            Output::File(path) => write_atomic(path, bytes),
        }
    }

    /// The path, or `-`.
    #[must_use]
    pub fn shown(&self) -> String {
        match self {
            Output::Stdout => "-".into(),
            Output::File(p) => p.display().to_string(),
        }
    }
}

/// Writes `bytes` to `path` through a temporary file in its folder and a rename, refusing
/// a target that is not a regular file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    regular_or_absent(path)?;
    let name = path
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy());
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::write(&tmp, bytes).map_err(io(path));
    let renamed = written.and_then(|()| std::fs::rename(&tmp, path).map_err(io(path)));
    if renamed.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    renamed
}

/// Whether a regular file is at `path` (not following a symlink); anything else there
/// (a symlink, FIFO, device or folder) is refused.
fn regular_or_absent(path: &Path) -> Result<bool, FileError> {
    match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.is_file() => Ok(true),
        Ok(meta) => Err(refused(
            path,
            format!("{} is there; uvu writes only regular files", kind(&meta)),
        )),
        Err(_) => Ok(false),
    }
}

fn check_parent(path: &Path) -> Result<(), FileError> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(refused(
            path,
            format!("the folder {} does not exist", parent.display()),
        ));
    }
    Ok(())
}

/// Checks an output folder before any work: its parent exists; when it exists it is a
/// real folder (not a symlink or a file); it is none of `inputs`, not inside one and does
/// not hold one (its files would replace them, or be read as input).
pub fn check_out_dir(out: &Path, inputs: &[&Path]) -> Result<(), FileError> {
    check_parent(out)?;
    if let Ok(meta) = std::fs::symlink_metadata(out)
        && !meta.is_dir()
    {
        return Err(refused(
            out,
            format!("{} is there; the output is a folder", kind(&meta)),
        ));
    }
    let real_out = real(out);
    for input in inputs {
        let real_in = real(input);
        let clash = if real_out == real_in {
            Some("is the input folder")
        } else if real_out.starts_with(&real_in) {
            Some("is inside the input folder")
        } else if real_in.starts_with(&real_out) {
            Some("holds the input folder")
        } else {
            None
        };
        if let Some(clash) = clash {
            return Err(refused(
                out,
                format!("{clash} {}: give another --out", input.display()),
            ));
        }
    }
    Ok(())
}

/// Whether `dir` is missing or an empty folder.
#[must_use]
pub fn is_empty_dir(dir: &Path) -> bool {
    std::fs::read_dir(dir).map_or(true, |mut d| d.next().is_none())
}

/// The real path of `path` (symlinks resolved), also for a path not there yet (its
/// nearest existing ancestor resolved, the rest appended).
fn real(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut rest = Vec::new();
    let mut head = abs.as_path();
    loop {
        if let Ok(r) = std::fs::canonicalize(head) {
            return rest
                .iter()
                .rev()
                .fold(r, |acc: PathBuf, part| acc.join(part));
        }
        match (head.parent(), head.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                head = parent;
            }
            _ => return abs,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder of its own, removed when the test ends.
    fn tmp(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("uvu-fsio-{name}-"))
            .tempdir()
            .unwrap()
    }

    #[test]
    fn a_symlink_loop_is_walked_once() {
        let tmp = tmp("loop");
        let dir = tmp.path();
        std::fs::create_dir(dir.join("a")).unwrap();
        std::fs::write(dir.join("a/x.bvh"), "").unwrap();
        std::os::unix::fs::symlink("..", dir.join("a/up")).unwrap();
        let w = walk(dir, &["bvh"]).unwrap();
        assert_eq!(w.files, ["a/x.bvh"]);
        assert_eq!(w.skipped.len(), 1, "{:?}", w.skipped);
        assert_eq!(w.skipped[0].0, "a/up");
    }

    #[test]
    fn special_files_and_big_files_are_refused() {
        let tmp = tmp("special");
        let dir = tmp.path();
        assert!(
            read_file(Path::new("/dev/zero"), MAX_FILE_BYTES)
                .unwrap_err()
                .to_string()
                .contains("a character device")
        );
        std::fs::write(dir.join("big.bvh"), vec![b'x'; 100]).unwrap();
        let err = read_file(&dir.join("big.bvh"), 10).unwrap_err().to_string();
        assert!(err.contains("100 bytes, over the cap of 10"), "{err}");
        assert_eq!(read_file(&dir.join("big.bvh"), 100).unwrap().len(), 100);
    }

    #[test]
    fn outputs_are_checked_before_the_work() {
        let tmp = tmp("out");
        let dir = tmp.path();
        let file = dir.join("a.bvh");
        assert_eq!(
            Output::check(Path::new("-"), &["bvh"], false).unwrap(),
            Output::Stdout
        );
        assert!(Output::check(&dir.join("a.glb"), &["bvh"], false).is_err());
        assert!(Output::check(&dir.join("no/a.bvh"), &["bvh"], false).is_err());
        Output::check(&file, &["bvh"], false)
            .unwrap()
            .write(b"x")
            .unwrap();
        assert!(Output::check(&file, &["bvh"], false).is_err());
        assert!(Output::check(&file, &["bvh"], true).is_ok());
        std::os::unix::fs::symlink(&file, dir.join("l.bvh")).unwrap();
        let err = Output::check(&dir.join("l.bvh"), &["bvh"], true).unwrap_err();
        assert!(err.to_string().contains("a symlink"), "{err}");
        assert!(write_atomic(&dir.join("l.bvh"), b"y").is_err());
    }

    #[test]
    fn an_output_folder_cannot_hold_or_be_an_input() {
        let tmp = tmp("nest");
        let dir = tmp.path();
        let data = dir.join("data");
        std::fs::create_dir(&data).unwrap();
        for out in [data.clone(), data.join("sub"), dir.to_path_buf()] {
            assert!(check_out_dir(&out, &[&data]).is_err(), "{}", out.display());
        }
        assert!(check_out_dir(&dir.join("other"), &[&data]).is_ok());
    }
}
