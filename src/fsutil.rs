//! Writing files so that a crash never leaves half of one, and reading
//! them with an error that names the file.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to a temporary file beside `path`, fsyncs it, renames it
/// over `path` and fsyncs the folder: a reader sees the old file or the new
/// one, whole, whenever the process is killed. A failure leaves the old file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result?;
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all(); // best effort: not every platform syncs folders
    }
    Ok(())
}

/// Appends `bytes` to `path` (created if missing), opened for this write
/// alone: a file replaced under a running session (a `git stash` or
/// checkout of a committed run) takes the next writes, where a handle kept
/// open would put them into the replaced file, unseen. The error names the
/// file.
pub fn append(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .and_then(|mut file| file.write_all(bytes).and_then(|_| file.flush()))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The text of `path`; the error names the file.
pub fn read_text(path: &Path) -> anyhow::Result<String> {
    use anyhow::Context;
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

/// The bytes of `path`; the error names the file.
pub fn read_bytes(path: &Path) -> anyhow::Result<Vec<u8>> {
    use anyhow::Context;
    std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_replaced_between_appends_takes_the_next_one() {
        let dir = std::env::temp_dir().join(format!("shes-append-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("metrics.jsonl");
        append(&path, b"1\n").unwrap();
        // What `git stash` does to a committed run's file: a new file, by rename.
        let replacement = dir.join("metrics.jsonl.new");
        std::fs::write(&replacement, "1\n").unwrap();
        std::fs::rename(&replacement, &path).unwrap();
        append(&path, b"2\n").unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(text, "1\n2\n");
    }

    #[test]
    fn a_failed_write_keeps_the_old_file() {
        let dir = std::env::temp_dir().join(format!("shes-fsutil-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("latest.ckpt");
        write_atomically(&path, b"generation 3").unwrap();
        // A folder where the temporary file must go makes the write fail
        // (as a full disk would; permissions do not stop root).
        let tmp = dir.join(format!(".latest.ckpt.tmp{}", std::process::id()));
        std::fs::create_dir(&tmp).unwrap();
        assert!(write_atomically(&path, b"generation 4").is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"generation 3");
        let states: Vec<&crate::es::EsState> = Vec::new();
        let err = crate::es::checkpoint::save(&path, "", None, &states).unwrap_err();
        assert!(err.to_string().contains("latest.ckpt"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), b"generation 3");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
