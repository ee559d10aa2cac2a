//! Writing artifacts atomically: to a temporary file beside the target, then renamed over it,
//! so a killed run never leaves a half-written file that a later stage would read as good. The
//! folder is synced after the rename, so the new name survives a power cut too.

use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// The temporary path a file is written to before it is renamed to `path`.
pub fn temporary(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp-{}", std::process::id()));
    path.with_file_name(name)
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |tmp| write_synced(tmp, bytes, 0o666))
}

/// Writes a secret to `path`, readable by its owner only, unless `path` exists already: the
/// whole file appears at once (written beside it, then hard-linked into place, which fails
/// rather than replaces), so of two processes racing to make it, one wins and both read
/// the winner's. Returns whether this call made it.
pub fn create_secret(path: &Path, bytes: &[u8]) -> Result<bool> {
    let tmp = temporary(path);
    write_synced(&tmp, bytes, 0o600)?;
    let linked = std::fs::hard_link(&tmp, path);
    std::fs::remove_file(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    match linked {
        Ok(()) => sync_folder(path).map(|()| true),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(e).with_context(|| format!("creating {}", path.display())),
    }
}

/// Writes `bytes` to a fresh file at `path` with `mode` (before the umask) and syncs it.
fn write_synced(path: &Path, bytes: &[u8], mode: u32) -> Result<()> {
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(mode)
        .open(path)
        .with_context(|| format!("writing {}", path.display()))?;
    file.write_all(bytes)?;
    file.sync_all()?;
    Ok(())
}

/// Runs `write` on a temporary path, then renames it to `path` (for writers that want a path)
/// and syncs the folder.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = temporary(path);
    write(&tmp)?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    sync_folder(path)
}

/// Syncs the folder that holds `path`, so that a rename into it is durable.
pub fn sync_folder(path: &Path) -> Result<()> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::File::open(folder)
        .and_then(|f| f.sync_all())
        .with_context(|| format!("syncing the folder {}", folder.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_secret_is_created_once_owner_only_and_never_replaced() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("tal-secret-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("snapshot.key");
        let _ = std::fs::remove_file(&path);
        assert!(create_secret(&path, b"first").unwrap());
        assert!(
            !create_secret(&path, b"second").unwrap(),
            "an existing secret is kept"
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"first");
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o077, 0, "readable by its owner only: {mode:o}");
        assert!(
            !temporary(&path).exists(),
            "no temporary file is left behind"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
