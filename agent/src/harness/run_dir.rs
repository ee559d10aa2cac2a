//! The run folder: the one owner of every artifact's path, and `run.json`, written before
//! anything else, that says which format and which house the artifacts belong to.
//!
//! ```text
//! RUN_DIR/run.json                         format version, scene fingerprint, settings
//! RUN_DIR/snapshot.key                     the secret that seals the run's snapshots (0600)
//! RUN_DIR/kg.sqlite                        the knowledge graph           (tal-agent explore)
//! RUN_DIR/{stats.json,actions.svg,objects.svg}   what exploration reached (tal-agent explore)
//! RUN_DIR/datasets/NAME/SPLIT.jsonl        a dataset's tasks             (tal-agent dataset)
//! RUN_DIR/models/DATASET/seed-S/           one seed's networks and bank  (tal-agent train)
//! RUN_DIR/eval/DATASET/VARIANT.jsonl       one line per test task and seed (tal-agent eval)
//! RUN_DIR/eval/DATASET/VARIANT.summary.json    R_S, R_I, R_E (deterministic)
//! RUN_DIR/eval/DATASET/VARIANT.timing.json     how long it took (not deterministic)
//! RUN_DIR/eval/DATASET/SPLIT/VARIANT.*     the same for another split (`eval --split val`)
//! RUN_DIR/report.md, report_success_by_length.svg                        (tal-agent report)
//! ```
//!
//! Each stage asks for what it needs through a `require_*` method, whose error names the
//! command that makes the missing artifact.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use tal_server::scene::snapshot::{SnapshotKey, random_secret};

use super::files::{create_secret, write_atomic};
use crate::models::train_config::Retrained;

/// Bumped whenever the layout of a run folder changes.
pub const RUN_FORMAT_VERSION: u32 = 1;

/// `run.json`: what every artifact of the folder was made for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// [`RUN_FORMAT_VERSION`] of the agent that created the folder.
    pub format_version: u32,
    /// The house's fingerprint, as the server that explored it reported (`GetServerInfo`).
    pub scene_fingerprint: String,
    /// The version of the tal-agent that created the folder.
    pub agent_version: String,
    /// The exploration's settings.
    pub explore: serde_json::Value,
}

/// A run folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// The run folder at `root` (nothing is read or made yet).
    pub fn new(root: impl Into<PathBuf>) -> RunDir {
        RunDir { root: root.into() }
    }

    /// The folder itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `run.json`.
    pub fn info_path(&self) -> PathBuf {
        self.root.join("run.json")
    }

    /// Creates the folder and writes `run.json`, or, when it exists, checks that it was made by
    /// this format for the same house.
    pub fn create(&self, info: &RunInfo) -> Result<()> {
        std::fs::create_dir_all(&self.root)
            .with_context(|| format!("creating {}", self.root.display()))?;
        match self.info()? {
            Some(old) => self.check(&old, &info.scene_fingerprint),
            None => write_atomic(
                &self.info_path(),
                serde_json::to_string_pretty(info)?.as_bytes(),
            ),
        }
    }

    /// `run.json`, when the folder has one (folders made before it existed do not).
    pub fn info(&self) -> Result<Option<RunInfo>> {
        let path = self.info_path();
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let info = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a run description", path.display()))?;
        Ok(Some(info))
    }

    /// Refuses a folder of another format, or one whose artifacts belong to another house than
    /// the server's (`fingerprint`, as `GetServerInfo` reports it).
    pub fn check_scene(&self, fingerprint: &str) -> Result<()> {
        match self.info()? {
            Some(info) => self.check(&info, fingerprint),
            None => Ok(()),
        }
    }

    fn check(&self, info: &RunInfo, fingerprint: &str) -> Result<()> {
        if info.format_version != RUN_FORMAT_VERSION {
            bail!(
                "{}: a run folder of format {} (this tal-agent reads format {RUN_FORMAT_VERSION}); start a new run in another folder",
                self.info_path().display(),
                info.format_version
            );
        }
        if info.scene_fingerprint != fingerprint {
            bail!(
                "{}: this run was explored in a house with scene fingerprint {}, the server's is {fingerprint}; use a server of that house, or start a new run",
                self.info_path().display(),
                info.scene_fingerprint
            );
        }
        Ok(())
    }

    /// `snapshot.key`: the secret the embedded server seals and checks this run's snapshots
    /// with (the knowledge graph stores thousands, and later commands restore them).
    pub fn snapshot_key_path(&self) -> PathBuf {
        self.root.join("snapshot.key")
    }

    /// The run's snapshot key, made (random, readable by its owner only) on first use. A
    /// tal-server given `--snapshot-key-file` with this file serves the run too.
    pub fn snapshot_key(&self) -> Result<SnapshotKey> {
        let path = self.snapshot_key_path();
        if !path.exists() {
            std::fs::create_dir_all(&self.root)
                .with_context(|| format!("creating {}", self.root.display()))?;
            create_secret(&path, &random_secret())?;
        }
        SnapshotKey::read(&path).map_err(anyhow::Error::msg)
    }

    /// The knowledge graph.
    pub fn kg(&self) -> PathBuf {
        self.root.join("kg.sqlite")
    }

    /// The knowledge graph, which must exist.
    pub fn require_kg(&self) -> Result<PathBuf> {
        self.require(
            self.kg(),
            format!("tal-agent explore --out {}", self.root.display()),
        )
    }

    /// The folder exploration's statistics and plots go to (the run folder itself).
    pub fn stats_dir(&self) -> &Path {
        &self.root
    }

    /// A dataset's folder.
    pub fn dataset(&self, name: &str) -> PathBuf {
        self.root.join("datasets").join(name)
    }

    /// One split of a dataset.
    pub fn dataset_split(&self, name: &str, split: &str) -> PathBuf {
        self.dataset(name).join(format!("{split}.jsonl"))
    }

    /// One split of a dataset, which must exist.
    pub fn require_dataset_split(&self, name: &str, split: &str) -> Result<PathBuf> {
        let kind = match name {
            "II" => "2",
            _ => "1",
        };
        let naming = if matches!(name, "I" | "II") {
            String::new()
        } else {
            format!(" --name {name}")
        };
        self.require(
            self.dataset_split(name, split),
            format!(
                "tal-agent dataset --run {} --kind {kind}{naming}",
                self.root.display()
            ),
        )
    }

    /// A dataset split's paths as offline-RL episodes (`tal-agent episodes`).
    pub fn episodes(&self, dataset: &str, split: &str) -> PathBuf {
        self.root
            .join("episodes")
            .join(dataset)
            .join(format!("{split}.jsonl"))
    }

    /// Where the models trained on `dataset` with `seed` go.
    pub fn models(&self, dataset: &str, seed: u64) -> PathBuf {
        self.root
            .join("models")
            .join(dataset)
            .join(format!("seed-{seed}"))
    }

    /// The models trained on `dataset` with `seed`, which must exist.
    pub fn require_models(&self, dataset: &str, seed: u64) -> Result<PathBuf> {
        self.require_retrained_models(dataset, seed, Retrained::default())
    }

    /// The networks of a retrained ablation (`train --cls-only`, `--mlp`): a folder of their own
    /// below the seed's main models; the main models themselves for none.
    pub fn retrained_models(&self, dataset: &str, seed: u64, retrained: Retrained) -> PathBuf {
        let main = self.models(dataset, seed);
        match retrained.tag() {
            Some(tag) => main.join(tag),
            None => main,
        }
    }

    /// [`RunDir::retrained_models`], which must exist.
    pub fn require_retrained_models(
        &self,
        dataset: &str,
        seed: u64,
        retrained: Retrained,
    ) -> Result<PathBuf> {
        self.require(
            self.retrained_models(dataset, seed, retrained),
            format!(
                "tal-agent train --run {} --dataset {dataset} --seed {seed}{}",
                self.root.display(),
                retrained.switches()
            ),
        )
    }

    /// Where the evaluations on a dataset's split go: the test split's (what the report reads)
    /// in `eval/DATASET`, another split's in its own folder below it, so that evaluating on
    /// the validation split while tuning never replaces a test figure.
    pub fn eval(&self, dataset: &str, split: &str) -> PathBuf {
        let dir = self.root.join("eval").join(dataset);
        if split == "test" {
            dir
        } else {
            dir.join(split)
        }
    }

    /// A variant's lines, one per task and seed.
    pub fn eval_lines(&self, dataset: &str, split: &str, variant: &str) -> PathBuf {
        self.eval(dataset, split).join(format!("{variant}.jsonl"))
    }

    /// A variant's summary (deterministic: no wall-clock figures).
    pub fn eval_summary(&self, dataset: &str, split: &str, variant: &str) -> PathBuf {
        self.eval(dataset, split)
            .join(format!("{variant}.summary.json"))
    }

    /// The journal of a variant's evaluation under way (`journal.rs`), gone once it ends.
    pub fn eval_journal(&self, dataset: &str, split: &str, variant: &str) -> PathBuf {
        self.eval(dataset, split)
            .join(format!("{variant}{}", super::journal::JOURNAL_SUFFIX))
    }

    /// How long a variant's evaluation took.
    pub fn eval_timing(&self, dataset: &str, split: &str, variant: &str) -> PathBuf {
        self.eval(dataset, split)
            .join(format!("{variant}.timing.json"))
    }

    /// The stages of `tal-agent run` that ended, for `run --resume`.
    pub fn stages_log(&self) -> PathBuf {
        self.root.join("stages.jsonl")
    }

    /// The report.
    pub fn report(&self) -> PathBuf {
        self.root.join("report.md")
    }

    /// The report's plot of R_S by plan length.
    pub fn report_plot(&self) -> PathBuf {
        self.root.join("report_success_by_length.svg")
    }

    fn require(&self, path: PathBuf, command: String) -> Result<PathBuf> {
        if path.exists() {
            Ok(path)
        } else {
            bail!("{} is missing; `{command}` makes it", path.display())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(fingerprint: &str) -> RunInfo {
        RunInfo {
            format_version: RUN_FORMAT_VERSION,
            scene_fingerprint: fingerprint.into(),
            agent_version: "test".into(),
            explore: serde_json::json!({"rounds": 3}),
        }
    }

    #[test]
    fn a_missing_artifact_names_the_command_that_makes_it() {
        let run = RunDir::new("/nonexistent/r");
        let err = |r: Result<PathBuf>| r.unwrap_err().to_string();
        assert!(err(run.require_kg()).contains("`tal-agent explore --out /nonexistent/r`"));
        assert!(
            err(run.require_dataset_split("II", "val"))
                .contains("`tal-agent dataset --run /nonexistent/r --kind 2`")
        );
        assert!(err(run.require_dataset_split("mine", "val")).contains("--kind 1 --name mine"));
        assert!(
            err(run.require_models("I", 2))
                .contains("`tal-agent train --run /nonexistent/r --dataset I --seed 2`")
        );
        assert_eq!(
            run.eval_summary("I", "test", "tal"),
            PathBuf::from("/nonexistent/r/eval/I/tal.summary.json")
        );
        assert_eq!(
            run.eval_lines("I", "val", "tal"),
            PathBuf::from("/nonexistent/r/eval/I/val/tal.jsonl"),
            "another split's results never replace the test split's"
        );
    }

    #[test]
    fn run_json_is_written_first_and_refuses_another_house_or_format() {
        let root = std::env::temp_dir().join(format!("tal-run-dir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let run = RunDir::new(&root);
        run.check_scene("anything")
            .expect("a folder without run.json is accepted");
        run.create(&info("0000abcd")).unwrap();
        assert_eq!(run.info().unwrap(), Some(info("0000abcd")));
        run.create(&info("0000abcd"))
            .expect("the same house again: resumed");
        run.check_scene("0000abcd").unwrap();
        let err = run.check_scene("12345678").unwrap_err().to_string();
        assert!(
            err.contains("0000abcd") && err.contains("12345678"),
            "{err}"
        );
        assert!(run.create(&info("12345678")).is_err());
        let mut old = info("0000abcd");
        old.format_version = 0;
        write_atomic(
            &run.info_path(),
            serde_json::to_string(&old).unwrap().as_bytes(),
        )
        .unwrap();
        assert!(
            run.check_scene("0000abcd")
                .unwrap_err()
                .to_string()
                .contains("format 0")
        );
        std::fs::remove_dir_all(&root).unwrap();
    }
}
