//! The journal of an evaluation under way, so that one cut off goes on from where it stopped.
//!
//! `eval` appends each wave's lines to `RUN_DIR/eval/DATASET/VARIANT.journal.jsonl` as the wave
//! ends (synced to disk), and deletes the journal once the results are written. An evaluation
//! that was killed, lost its server or was stopped by `--stop-after` then goes on with `eval
//! --resume` from the waves it finished, not from the start: TD-MPC2's MPC takes hours over
//! Dataset-II's test split here. A resumed evaluation writes the lines an uninterrupted one
//! would, since its waves are the same chunks of the same tasks and a wave's plans depend on
//! nothing planned beside it; the journal's header refuses a resume that would break that (other
//! tasks, wave size, step limit, candidate sets, bank format, seeds or models).
//!
//! The file is JSON lines: `{"header": {...}}` first, then one `{"wave": {...}}` per wave and
//! seed planned. A last line cut short by a kill is dropped on resume.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use super::evaluate::TaskLine;
use super::files::sync_folder;

/// The journal's format, in its header.
pub const JOURNAL_FORMAT: u32 = 1;

/// How a journal's file name ends, after the variant's name.
pub const JOURNAL_SUFFIX: &str = ".journal.jsonl";

/// What an evaluation's lines depend on beyond its waves: a resume must match it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// [`JOURNAL_FORMAT`].
    pub format: u32,
    /// The variant evaluated.
    pub variant: String,
    /// Tasks per wave.
    pub wave: usize,
    /// How many tasks.
    pub task_count: usize,
    /// The SHA-256 of their ids, in order ([`tasks_sha256`]).
    pub tasks_sha256: String,
    /// The step limit.
    pub max_steps: usize,
    /// The plans of each task, by label.
    pub labels: Vec<String>,
    /// The action-feature bank's format (TAL's family).
    pub bank_version: Option<u32>,
    /// Each seed planned, with [`models_fingerprint`] of its models.
    pub models: BTreeMap<u64, String>,
}

/// One wave planned with one seed's models.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WaveRecord {
    /// The models' seed.
    pub seed: u64,
    /// The wave's index in the evaluation's order.
    pub wave: usize,
    /// Seconds of planning when it ended, those of earlier attempts included.
    pub secs: f64,
    /// Steps the server ran for it.
    pub stepped: usize,
    /// Its tasks' lines, in task order.
    pub lines: Vec<TaskLine>,
}

/// A line of the journal, written from borrowed values, read into owned ones.
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Entry<H, W> {
    Header(H),
    Wave(W),
}

/// An entry as read.
type Read = Entry<Header, WaveRecord>;

/// An open journal: waves are appended from any planning thread.
pub struct Journal {
    path: PathBuf,
    file: Mutex<std::fs::File>,
}

/// The SHA-256 of a task list's ids, in order.
pub fn tasks_sha256<'a>(ids: impl Iterator<Item = &'a str>) -> String {
    use sha2::Digest;
    let mut hash = sha2::Sha256::new();
    for id in ids {
        hash.update(id.as_bytes());
        hash.update(b"\n");
    }
    hex(&hash.finalize())
}

/// A fingerprint of the weights in a seed's models folder, its retrained ablations' folders
/// included: the SHA-256 of every `.bpk` and `.bin` file's path and contents. Any network
/// trained again changes it, so a journal is never resumed on other models (retraining a
/// network another method uses changes it too: that resume is refused, never wrong).
pub fn models_fingerprint(dir: &Path) -> Result<String> {
    use sha2::Digest;
    let mut files = Vec::new();
    weight_files(dir, dir, &mut files)?;
    files.sort();
    let mut hash = sha2::Sha256::new();
    for relative in files {
        let path = dir.join(&relative);
        let mut file =
            std::fs::File::open(&path).with_context(|| format!("reading {}", path.display()))?;
        hash.update(relative.to_string_lossy().as_bytes());
        hash.update(file.metadata()?.len().to_le_bytes());
        std::io::copy(&mut file, &mut hash)
            .with_context(|| format!("reading {}", path.display()))?;
    }
    Ok(hex(&hash.finalize()))
}

fn weight_files(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))?;
    for entry in entries {
        let path = entry?.path();
        if path.is_dir() {
            weight_files(root, &path, out)?;
        } else if path.extension().is_some_and(|e| e == "bpk" || e == "bin") {
            out.push(path.strip_prefix(root)?.to_path_buf());
        }
    }
    Ok(())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl Journal {
    /// Begins the journal at `path` for an evaluation described by `header`, or with `resume`
    /// goes on with the one there (beginning afresh where there is none), returning the waves it
    /// holds. Refused, leaving the file as it was, where a journal exists and `resume` is off,
    /// or where the journal there was begun for other tasks, rules or models.
    pub fn open(path: &Path, header: &Header, resume: bool) -> Result<(Journal, Vec<WaveRecord>)> {
        if path.exists() {
            let (journalled, good_bytes) = read(path)?;
            if !resume {
                bail!(
                    "{}: an evaluation of this variant was cut off with {} task plans journalled; add --resume to go on from them, or delete the file to plan every task again",
                    path.display(),
                    journalled.1.iter().map(|w| w.lines.len()).sum::<usize>()
                );
            }
            check(path, &journalled.0, header)?;
            let mut file = std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .with_context(|| format!("opening {}", path.display()))?;
            lock(&file, path)?;
            if file.metadata()?.len() > good_bytes {
                tracing::warn!(path = %path.display(), "the journal's last line was cut short (the evaluation was killed while writing it): dropped, its wave is planned again");
                file.set_len(good_bytes)?;
            }
            file.seek(std::io::SeekFrom::End(0))?;
            let journal = Journal {
                path: path.to_path_buf(),
                file: Mutex::new(file),
            };
            return Ok((journal, journalled.1));
        }
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let file = std::fs::File::create_new(path)
            .with_context(|| format!("creating {}", path.display()))?;
        lock(&file, path)?;
        let journal = Journal {
            path: path.to_path_buf(),
            file: Mutex::new(file),
        };
        journal.append(&Entry::<&Header, &WaveRecord>::Header(header))?;
        sync_folder(path)?;
        Ok((journal, Vec::new()))
    }

    /// Appends a planned wave, on disk when this returns.
    pub fn record(&self, wave: &WaveRecord) -> Result<()> {
        self.append(&Entry::<&Header, &WaveRecord>::Wave(wave))
    }

    /// Where it is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn append(&self, entry: &Entry<&Header, &WaveRecord>) -> Result<()> {
        let mut line = serde_json::to_vec(entry)?;
        line.push(b'\n');
        let mut file = self.file.lock().unwrap_or_else(|e| e.into_inner());
        file.write_all(&line)
            .and_then(|()| file.sync_data())
            .with_context(|| format!("writing {}", self.path.display()))
    }

    /// Deletes the journal: its evaluation's results are written.
    pub fn finish(self) -> Result<()> {
        std::fs::remove_file(&self.path)
            .with_context(|| format!("removing {}", self.path.display()))?;
        sync_folder(&self.path)
    }
}

/// An evaluation that has not finished, from its journal: its header and how many task plans
/// it holds (for the report; a last line cut short is not counted).
pub fn unfinished(path: &Path) -> Result<(Header, usize)> {
    let ((header, waves), _) = read(path)?;
    Ok((header, waves.iter().map(|w| w.lines.len()).sum()))
}

/// The journals in an evaluation folder (`RunDir::eval`), by file name.
pub fn journals_in(dir: &Path) -> Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
        let path = entry?.path();
        if path.to_string_lossy().ends_with(JOURNAL_SUFFIX) {
            found.push(path);
        }
    }
    found.sort();
    Ok(found)
}

/// Holds `file` for this process alone while the journal is open, so that two evaluations of
/// one variant never append to one journal.
fn lock(file: &std::fs::File, path: &Path) -> Result<()> {
    match file.try_lock() {
        Ok(()) => Ok(()),
        Err(std::fs::TryLockError::WouldBlock) => bail!(
            "{}: another tal-agent is evaluating this variant now (it holds the journal); wait for it, or stop it and go on with --resume",
            path.display()
        ),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("locking {}", path.display()))
        }
    }
}

/// A journal's header and waves, and how many of its bytes hold whole lines (a last line cut
/// short is left out; any other bad line is an error).
fn read(path: &Path) -> Result<((Header, Vec<WaveRecord>), u64)> {
    let text = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    // Only the bytes after the last newline can be a write cut short: each line is written
    // whole and synced, so a bad line that ends is damage, not a kill.
    let good = text
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |end| end + 1);
    let mut header = None;
    let mut waves = Vec::new();
    for (index, line) in text[..good].split_inclusive(|&b| b == b'\n').enumerate() {
        let number = index + 1;
        match serde_json::from_slice::<Read>(&line[..line.len() - 1]) {
            Ok(Entry::Header(h)) if number == 1 => header = Some(h),
            Ok(Entry::Wave(w)) if number > 1 => waves.push(w),
            Ok(_) => bail!(
                "{}:{number}: the header must be the first line, and only it",
                path.display()
            ),
            Err(e) => bail!(
                "{}:{number}: not a journal line ({e}); delete the file to plan every task again",
                path.display()
            ),
        }
    }
    let header = header.with_context(|| {
        format!(
            "{}: no header; delete the file to plan every task again",
            path.display()
        )
    })?;
    Ok(((header, waves), good as u64))
}

/// Refuses a resume whose evaluation differs from the journal's, naming what differs.
fn check(path: &Path, journalled: &Header, now: &Header) -> Result<()> {
    let differs = |what: String| {
        anyhow::anyhow!(
            "--resume: {} was begun with {what}; run the command it was begun with, or delete the file to plan every task again",
            path.display()
        )
    };
    if journalled.format != now.format {
        return Err(differs(format!(
            "journal format {}, this tal-agent writes {}",
            journalled.format, now.format
        )));
    }
    if journalled.variant != now.variant {
        return Err(differs(format!("the variant {}", journalled.variant)));
    }
    if journalled.wave != now.wave {
        return Err(differs(format!(
            "--wave {}, not {}",
            journalled.wave, now.wave
        )));
    }
    if (journalled.task_count, &journalled.tasks_sha256) != (now.task_count, &now.tasks_sha256) {
        return Err(differs(format!(
            "other tasks ({} of them; --split, --per-length, --limit, or the dataset sampled again)",
            journalled.task_count
        )));
    }
    if journalled.max_steps != now.max_steps {
        return Err(differs(format!("--max-steps {}", journalled.max_steps)));
    }
    if journalled.labels != now.labels {
        return Err(differs(format!(
            "other candidate sets ({}: --mcas or an ablation)",
            journalled.labels.join(", ")
        )));
    }
    if journalled.bank_version != now.bank_version {
        return Err(differs(format!(
            "another action-feature bank format ({:?})",
            journalled.bank_version
        )));
    }
    let seeds = |h: &Header| h.models.keys().map(u64::to_string).collect::<Vec<_>>();
    if seeds(journalled) != seeds(now) {
        return Err(differs(format!("--seeds {}", seeds(journalled).join(","))));
    }
    if let Some(seed) = now
        .models
        .iter()
        .find(|(seed, print)| journalled.models.get(seed) != Some(print))
        .map(|(seed, _)| seed)
    {
        return Err(differs(format!(
            "other models for seed {seed} (trained again since)"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::harness::evaluate::tests::line;
    use crate::harness::lockstep::Outcome;

    fn header() -> Header {
        Header {
            format: JOURNAL_FORMAT,
            variant: "tal".into(),
            wave: 2,
            task_count: 4,
            tasks_sha256: tasks_sha256(["a", "b", "c", "d"].into_iter()),
            max_steps: 30,
            labels: vec!["all".into()],
            bank_version: None,
            models: BTreeMap::from([(0, "m0".into()), (1, "m1".into())]),
        }
    }

    fn wave(seed: u64, wave: usize) -> WaveRecord {
        WaveRecord {
            seed,
            wave,
            secs: 1.5 * (wave + 1) as f64,
            stepped: 7,
            lines: vec![
                line(seed, 1, Outcome::Success),
                line(seed, 2, Outcome::Error),
            ],
        }
    }

    fn fresh(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("tal-journal-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir.join("eval/I/tal.journal.jsonl")
    }

    #[test]
    fn waves_journalled_come_back_on_resume_and_the_journal_goes_when_finished() {
        let path = fresh("resume");
        let (journal, earlier) = Journal::open(&path, &header(), false).unwrap();
        assert!(earlier.is_empty());
        journal.record(&wave(0, 0)).unwrap();
        journal.record(&wave(1, 0)).unwrap();
        drop(journal);
        let err = Journal::open(&path, &header(), false).err().unwrap();
        assert!(
            err.to_string()
                .contains("4 task plans journalled; add --resume"),
            "{err}"
        );
        let (journal, earlier) = Journal::open(&path, &header(), true).unwrap();
        assert_eq!(earlier, vec![wave(0, 0), wave(1, 0)]);
        let err = Journal::open(&path, &header(), true).err().unwrap();
        assert!(
            err.to_string().contains("another tal-agent is evaluating"),
            "{err}"
        );
        journal.record(&wave(0, 1)).unwrap();
        drop(journal);
        let (journal, earlier) = Journal::open(&path, &header(), true).unwrap();
        assert_eq!(earlier, vec![wave(0, 0), wave(1, 0), wave(0, 1)]);
        journal.finish().unwrap();
        assert!(!path.exists());
        let (_, earlier) = Journal::open(&path, &header(), true).unwrap();
        assert!(earlier.is_empty(), "--resume with nothing to resume begins");
        std::fs::remove_dir_all(path.ancestors().nth(3).unwrap()).unwrap();
    }

    #[test]
    fn a_last_line_cut_short_is_dropped_and_overwritten() {
        let path = fresh("torn");
        let (journal, _) = Journal::open(&path, &header(), false).unwrap();
        journal.record(&wave(0, 0)).unwrap();
        drop(journal);
        let whole = std::fs::read(&path).unwrap();
        let mut torn = whole.clone();
        torn.extend_from_slice(br#"{"wave":{"seed":1,"wave":0,"se"#);
        std::fs::write(&path, &torn).unwrap();
        let (journal, earlier) = Journal::open(&path, &header(), true).unwrap();
        assert_eq!(earlier, vec![wave(0, 0)]);
        assert_eq!(
            std::fs::read(&path).unwrap(),
            whole,
            "the torn line is cut off"
        );
        journal.record(&wave(1, 0)).unwrap();
        drop(journal);
        let (_, earlier) = Journal::open(&path, &header(), true).unwrap();
        assert_eq!(earlier, vec![wave(0, 0), wave(1, 0)]);

        // A bad line before the last is not a cut-off write: refused, the file kept.
        let mut bad = whole.clone();
        bad.extend_from_slice(b"garbage\n");
        bad.extend_from_slice(&whole[whole.iter().position(|&b| b == b'\n').unwrap() + 1..]);
        std::fs::write(&path, &bad).unwrap();
        let err = Journal::open(&path, &header(), true).err().unwrap();
        assert!(err.to_string().contains(":3: not a journal line"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), bad);

        // Nor is a bad last line that ends with its newline.
        let mut bad_last = whole.clone();
        bad_last.extend_from_slice(b"garbage\n");
        std::fs::write(&path, &bad_last).unwrap();
        let err = Journal::open(&path, &header(), true).err().unwrap();
        assert!(err.to_string().contains(":3: not a journal line"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), bad_last);
        std::fs::remove_dir_all(path.ancestors().nth(3).unwrap()).unwrap();
    }

    #[test]
    fn a_resume_of_another_evaluation_is_refused_by_what_differs() {
        let path = fresh("differs");
        Journal::open(&path, &header(), false).unwrap();
        let before = std::fs::read(&path).unwrap();
        let changed: Vec<(Header, &str)> = vec![
            (
                Header {
                    wave: 8,
                    ..header()
                },
                "--wave 2, not 8",
            ),
            (
                Header {
                    tasks_sha256: tasks_sha256(["a", "b", "d", "c"].into_iter()),
                    ..header()
                },
                "other tasks (4 of them",
            ),
            (
                Header {
                    max_steps: 40,
                    ..header()
                },
                "--max-steps 30",
            ),
            (
                Header {
                    labels: vec!["5/2".into()],
                    ..header()
                },
                "other candidate sets (all",
            ),
            (
                Header {
                    bank_version: Some(2),
                    ..header()
                },
                "bank format (None)",
            ),
            (
                Header {
                    models: BTreeMap::from([(0, "m0".into())]),
                    ..header()
                },
                "--seeds 0,1",
            ),
            (
                Header {
                    models: BTreeMap::from([(0, "m0".into()), (1, "new".into())]),
                    ..header()
                },
                "other models for seed 1",
            ),
        ];
        for (now, says) in changed {
            let err = Journal::open(&path, &now, true).err().unwrap();
            assert!(err.to_string().contains(says), "{says}: {err}");
        }
        assert_eq!(
            std::fs::read(&path).unwrap(),
            before,
            "refusals leave it alone"
        );
        std::fs::remove_dir_all(path.ancestors().nth(3).unwrap()).unwrap();
    }

    #[test]
    fn models_are_fingerprinted_by_their_weights_alone() {
        let dir = std::env::temp_dir().join(format!("tal-fingerprint-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("mlp")).unwrap();
        std::fs::write(dir.join("afe.bpk"), b"weights").unwrap();
        std::fs::write(dir.join("bank.bin"), b"bank").unwrap();
        std::fs::write(dir.join("mlp/afe.bpk"), b"ablation").unwrap();
        std::fs::write(dir.join("validation.json"), b"{}").unwrap();
        let first = models_fingerprint(&dir).unwrap();
        std::fs::write(dir.join("validation.json"), b"{\"again\": 1}").unwrap();
        assert_eq!(models_fingerprint(&dir).unwrap(), first, "metadata aside");
        std::fs::write(dir.join("mlp/afe.bpk"), b"retrained").unwrap();
        assert_ne!(
            models_fingerprint(&dir).unwrap(),
            first,
            "a retrained ablation"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
