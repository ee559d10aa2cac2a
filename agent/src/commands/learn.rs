//! The learning stage: training the AFE and the APN (and the baselines' networks), and measuring
//! saved checkpoints.

use crate::commands::stdout::outln;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use tal_agent::harness::dataset;
use tal_agent::harness::files::write_atomic;
use tal_agent::harness::kg::KnowledgeGraph;
use tal_agent::harness::run_dir::RunDir;
use tal_agent::models::encoder::ModelConfig;
use tal_agent::models::gnn::EncoderConfig;
use tal_agent::models::train::{Samples, Which, train, training_set};
use tal_agent::models::train_config::{Retrained, TrainConfig};
use tal_agent::models::validate::{Validation, validate};

#[derive(Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub data: ModelData,
    /// Which networks to train: `all` is TAL's two (the AFE and the APN, which BC uses too);
    /// `cql` the CQL baseline's Q-network, `pt` the Plan Transformer, `tdmpc2` TD-MPC2's
    /// world model, values and policy prior, and `metadt` Meta-DT's context model and then its
    /// decision transformer (`metadt-transformer`: the transformer alone, over the saved context
    /// model), into the same folder.
    #[arg(long, value_enum, default_value = "all")]
    pub model: Which,
    /// Passes over the training split for every network (sets --afe-epochs, --apn-epochs,
    /// --cql-epochs, --pt-epochs, --tdmpc2-epochs, --metadt-context-epochs and --metadt-epochs).
    #[arg(long, conflicts_with_all = ["afe_epochs", "apn_epochs", "cql_epochs", "pt_epochs", "tdmpc2_epochs", "metadt_context_epochs", "metadt_epochs"])]
    pub epochs: Option<usize>,
    /// Passes of the AFE over the training split's triplets.
    #[arg(long, default_value_t = TrainConfig::default().afe_epochs)]
    pub afe_epochs: usize,
    /// Passes of the APN over its training samples (with every later state as a goal, about 4
    /// times as many as the paper's on Dataset-I).
    #[arg(long, default_value_t = TrainConfig::default().apn_epochs)]
    pub apn_epochs: usize,
    /// Passes of CQL's Q-network over its transitions (the APN's samples, rewarded by the paper's
    /// Eq. 16).
    #[arg(long, default_value_t = TrainConfig::default().cql_epochs)]
    pub cql_epochs: usize,
    /// CQL's α: the weight of the conservative term (log Σ exp Q − Q of the data's action, per head).
    #[arg(long, default_value_t = TrainConfig::default().cql_alpha)]
    pub cql_alpha: f32,
    /// CQL's discount γ.
    #[arg(long, default_value_t = TrainConfig::default().gamma)]
    pub gamma: f32,
    /// CQL and TD-MPC2: steps between copies of the online network into the target network.
    #[arg(long, default_value_t = TrainConfig::default().target_update)]
    pub target_update: usize,
    /// Passes of the Plan Transformer over its samples (the APN's, each with the last four
    /// states and actions before it).
    #[arg(long, default_value_t = TrainConfig::default().pt_epochs)]
    pub pt_epochs: usize,
    /// Passes of TD-MPC2 over its segments (up to three transitions from each of CQL's).
    #[arg(long, default_value_t = TrainConfig::default().tdmpc2_epochs)]
    pub tdmpc2_epochs: usize,
    /// Passes of Meta-DT's context model (its context encoder and reward decoder) over CQL's
    /// transitions, each with the four before it.
    #[arg(long, default_value_t = TrainConfig::default().metadt_context_epochs)]
    pub metadt_context_epochs: usize,
    /// Passes of Meta-DT's decision transformer over the same samples, its context model frozen.
    #[arg(long, default_value_t = TrainConfig::default().metadt_epochs)]
    pub metadt_epochs: usize,
    /// Meta-DT's batches (both stages) drawn from this many training paths each, their samples
    /// shuffled within: the states a batch reads are then shared, and a step encodes fewer of
    /// them (beyond the official Meta-DT; 0: samples shuffled one by one). Measured: 4 paths
    /// make a step 2.6x as fast, but the transformer's epoch then learns almost nothing.
    #[arg(long, default_value_t = TrainConfig::default().metadt_paths_per_batch)]
    pub metadt_paths_per_batch: usize,
    /// Samples per step (the graphs of a step are batched into one disjoint graph).
    #[arg(long, default_value_t = TrainConfig::default().batch)]
    pub batch: usize,
    /// Parts of each step computed in parallel, one thread each. Part of the training
    /// configuration (the cosine loss compares pairs within a part), so keep it when comparing runs.
    #[arg(long, default_value_t = TrainConfig::default().shards)]
    pub shards: usize,
    /// Adam's learning rate at the first step (it falls along a cosine to a tenth of it by the last).
    #[arg(long, default_value_t = TrainConfig::default().lr)]
    pub lr: f64,
    /// AdamW's decoupled weight decay.
    #[arg(long, default_value_t = TrainConfig::default().weight_decay)]
    pub weight_decay: f32,
    /// Hidden size of the graph encoders (paper: 128).
    #[arg(long, default_value_t = EncoderConfig::default().hidden)]
    pub hidden: usize,
    /// Size of the action feature (paper: 4096).
    #[arg(long, default_value_t = ModelConfig::default().feature)]
    pub feature: usize,
    /// ε of the cosine loss: different actions are pushed below this cosine.
    #[arg(long, default_value_t = TrainConfig::default().margin)]
    pub margin: f32,
    /// Validation samples measured after every epoch to choose the checkpoint (a fixed, seeded
    /// subsample; the whole validation split is measured once at the end).
    #[arg(long, default_value_t = TrainConfig::default().val_subsample)]
    pub val_subsample: usize,
    /// Ablation (the paper's "AFE" column): train the AFE with the classification loss only.
    /// Only the AFE is trained, into RUN_DIR/models/DATASET/seed-S/cls-only (TAL plans with it and
    /// the main APN: `eval --cls-only`).
    #[arg(long)]
    pub cls_only: bool,
    /// The paper's APN samples: towards each training path's last state only (default: towards
    /// every later state of the path, (s_i, s_j) → a_i for all j > i).
    #[arg(long)]
    pub final_goal_only: bool,
    /// Beyond the paper: also train the APN (and so BC) towards goals up to N actions away,
    /// reached by linking the training split's transitions where its paths share a state
    /// (one goal per state and distance; nothing outside the training split). 0: off
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub stitch: usize,
    /// Ablation (the paper's "GNN" column): an MLP in place of the graph network, in both
    /// networks, trained into RUN_DIR/models/DATASET/seed-S/mlp (`eval --mlp` plans with them).
    #[arg(long)]
    pub mlp: bool,
    /// The paper's AFE: ReLU between the up-sampling layers (default: linear, so that features
    /// add up exactly along a path; see the README).
    #[arg(long)]
    pub relu_up: bool,
    /// Beyond the paper: object pointers in the APN, a per-object term of the object logits
    /// from a shared MLP of this hidden size over each object's own change (0: none; see the
    /// README)
    #[arg(long, default_value_t = 0, value_name = "HIDDEN")]
    pub apn_pointer: usize,
    /// Beyond the paper: dropout with this probability on the APN's MLP_h hidden layers and h1
    /// while training (in [0, 1); 0: none). Its masks are seeded, so a run is reproducible.
    #[arg(long, default_value_t = TrainConfig::default().apn_dropout, value_name = "P")]
    pub apn_dropout: f32,
    /// Print the validation figures as one JSON object on stdout (no progress bar).
    #[arg(long)]
    pub json: bool,
}

/// `tal-agent validate`'s flags.
#[derive(Args)]
pub struct ValidateArgs {
    #[command(flatten)]
    pub data: ModelData,
    /// The AFE ablation trained with `train --cls-only` (its own models folder).
    #[arg(long)]
    pub cls_only: bool,
    /// The ablation trained with `train --mlp` (its own models folder).
    #[arg(long)]
    pub mlp: bool,
    /// Print the figures as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Where a dataset's samples and models live.
#[derive(Args)]
pub struct ModelData {
    /// The run folder (holding kg.sqlite and datasets/).
    #[arg(long)]
    pub run: PathBuf,
    /// The dataset (`I`, `II`, or a --name given to `dataset`).
    #[arg(long)]
    pub dataset: String,
    /// Seeds initialisation and shuffling; the models go to RUN_DIR/models/DATASET/seed-SEED.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// A dataset's samples and where its models go.
pub struct ModelRun {
    pub samples: Samples,
    pub models: PathBuf,
}

impl ModelData {
    pub fn load(&self) -> Result<ModelRun> {
        self.load_retrained(Retrained::default())
    }

    /// The samples, with the models of a retrained ablation (their own folder).
    pub fn load_retrained(&self, retrained: Retrained) -> Result<ModelRun> {
        let run = RunDir::new(&self.run);
        let kg = KnowledgeGraph::open(&run.require_kg()?)?;
        let (train, val) = (
            dataset::load(&run, &self.dataset, "train")?,
            dataset::load(&run, &self.dataset, "val")?,
        );
        Ok(ModelRun {
            samples: Samples::new(&kg, train, &val)?,
            models: run.retrained_models(&self.dataset, self.seed, retrained),
        })
    }
}

impl ModelRun {
    /// Measures the saved checkpoints on the validation split into `validation.json`, and
    /// writes the AFE's bank (`bank.bin`) that planning reads. With `keep_unchanged`, the
    /// figures of checkpoints that the last `validation.json` measured from the same checkpoint
    /// and samples are kept (what `train` does for the models it did not train); their names
    /// come back beside the figures.
    pub fn validate(&self, keep_unchanged: bool) -> Result<(Validation, Vec<&'static str>)> {
        let path = self.models.join("validation.json");
        // An unreadable or older file only means that everything is measured.
        let earlier: Option<Validation> = keep_unchanged
            .then(|| std::fs::read_to_string(&path).ok())
            .flatten()
            .and_then(|text| serde_json::from_str(&text).ok());
        let (v, kept) = validate(&self.models, &self.samples, earlier.as_ref())?;
        write_atomic(&path, serde_json::to_string_pretty(&v)?.as_bytes())?;
        Ok((v, kept))
    }
}

pub fn print_validation(v: &Validation, json: bool) -> Result<()> {
    if json {
        outln!("{}", serde_json::to_string(v)?);
        return Ok(());
    }
    let pct = |x: Option<f32>| x.map_or("-".to_string(), |x| format!("{:.1}%", 100.0 * x));
    let num = |x: Option<f32>| x.map_or("-".to_string(), |x| format!("{x:.3}"));
    outln!(
        "validation ({} triplets, {} APN samples):",
        v.afe_val_samples,
        v.apn_val_samples
    );
    // Each model's lines only when its checkpoint was there to measure.
    if v.afe_val_accuracy.is_some() {
        outln!(
            "  classifier accuracy (all four parts)  {:>7}   majority class {:>7}",
            pct(v.afe_val_accuracy),
            pct(v.afe_val_baseline)
        );
        outln!(
            "    by part: name {}, object {}, second object {}, state {}",
            pct(v.afe_val_name),
            pct(v.afe_val_object),
            pct(v.afe_val_second),
            pct(v.afe_val_state)
        );
        outln!(
            "  CAG recall@1 / @5 / @10 / @30          {} / {} / {} / {}",
            pct(v.cag_recall_at_1),
            pct(v.cag_recall_at_5),
            pct(v.cag_recall_at_10),
            pct(v.cag_recall_at_30)
        );
        outln!(
            "    the paper's bank, one mean per action  {} / {} / {} / {}",
            pct(v.cag_means_recall_at_1),
            pct(v.cag_means_recall_at_5),
            pct(v.cag_means_recall_at_10),
            pct(v.cag_means_recall_at_30)
        );
        outln!(
            "  additivity cos(F12 + F23, F13)         {:>7}   another F13    {:>7}   (untrained AFE: {})",
            num(v.additivity_cos),
            num(v.additivity_baseline),
            num(v.additivity_untrained)
        );
    }
    if v.apn_val_top1.is_some() {
        outln!(
            "  APN top-1 accuracy                     {:>7}   majority class {:>7}",
            pct(v.apn_val_top1),
            pct(v.apn_val_baseline)
        );
        outln!(
            "    top-5 {}; by part: name {}, object {}, second object {}, state {}",
            pct(v.apn_val_top5),
            pct(v.apn_val_name),
            pct(v.apn_val_object),
            pct(v.apn_val_second),
            pct(v.apn_val_state)
        );
    }
    if v.cql_val_top1.is_some() {
        outln!(
            "  CQL top-1 / top-5 (summed values)      {} / {}",
            pct(v.cql_val_top1),
            pct(v.cql_val_top5)
        );
    }
    if v.pt_val_top1.is_some() {
        outln!(
            "  PT top-1 / top-5                       {} / {}",
            pct(v.pt_val_top1),
            pct(v.pt_val_top5)
        );
    }
    if v.tdmpc2_val_top1.is_some() {
        outln!(
            "  TD-MPC2 prior top-1 / top-5            {} / {}",
            pct(v.tdmpc2_val_top1),
            pct(v.tdmpc2_val_top5)
        );
    }
    if v.metadt_reward_accuracy.is_some() {
        outln!(
            "  Meta-DT reward decoder accuracy        {:>7}   majority class {:>7}",
            pct(v.metadt_reward_accuracy),
            pct(v.metadt_reward_baseline)
        );
    }
    if v.metadt_val_top1.is_some() {
        outln!(
            "  Meta-DT top-1 / top-5                  {} / {}",
            pct(v.metadt_val_top1),
            pct(v.metadt_val_top5)
        );
    }
    Ok(())
}

pub fn run_train(mut args: TrainArgs) -> Result<()> {
    let model = ModelConfig {
        encoder: EncoderConfig {
            hidden: args.hidden,
            mlp: args.mlp,
            ..EncoderConfig::default()
        },
        feature: args.feature,
        relu_up: args.relu_up,
        pointer_hidden: args.apn_pointer,
        ..ModelConfig::default()
    };
    let config = TrainConfig {
        model,
        afe_epochs: args.epochs.unwrap_or(args.afe_epochs),
        apn_epochs: args.epochs.unwrap_or(args.apn_epochs),
        batch: args.batch,
        shards: args.shards,
        lr: args.lr,
        weight_decay: args.weight_decay,
        seed: args.data.seed,
        margin: args.margin,
        cls_only: args.cls_only,
        val_subsample: args.val_subsample,
        every_goal: !args.final_goal_only,
        stitch: args.stitch,
        apn_dropout: args.apn_dropout,
        cql_epochs: args.epochs.unwrap_or(args.cql_epochs),
        cql_alpha: args.cql_alpha,
        gamma: args.gamma,
        target_update: args.target_update,
        pt_epochs: args.epochs.unwrap_or(args.pt_epochs),
        tdmpc2_epochs: args.epochs.unwrap_or(args.tdmpc2_epochs),
        metadt_context_epochs: args.epochs.unwrap_or(args.metadt_context_epochs),
        metadt_epochs: args.epochs.unwrap_or(args.metadt_epochs),
        metadt_paths_per_batch: args.metadt_paths_per_batch,
    };
    anyhow::ensure!(
        config.val_subsample > 0,
        "--val-subsample must be at least 1"
    );
    anyhow::ensure!(
        (0.0..1.0).contains(&config.apn_dropout),
        "--apn-dropout must be in [0, 1), not {}",
        config.apn_dropout
    );
    anyhow::ensure!(
        config.afe_epochs > 0
            && config.apn_epochs > 0
            && config.cql_epochs > 0
            && config.pt_epochs > 0
            && config.tdmpc2_epochs > 0
            && config.metadt_context_epochs > 0
            && config.metadt_epochs > 0,
        "--epochs and every --*-epochs must be at least 1"
    );
    anyhow::ensure!(
        config.target_update > 0,
        "--target-update must be at least 1"
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&config.gamma)
            && config.cql_alpha.is_finite()
            && config.cql_alpha >= 0.0,
        "--gamma must be in [0, 1] and --cql-alpha at least 0"
    );
    anyhow::ensure!(config.batch > 1, "--batch must be at least 2");
    anyhow::ensure!(
        config.shards > 0 && config.shards <= config.batch,
        "--shards must be between 1 and --batch"
    );
    let retrained = Retrained::of(&config);
    if retrained
        == (Retrained {
            cls_only: true,
            mlp: false,
        })
    {
        anyhow::ensure!(
            matches!(args.model, Which::Afe | Which::All),
            "--cls-only changes the AFE's loss only: train it with --model afe (or all); the APN of this ablation is the main one's"
        );
        // The same seed would give the main APN again: planning takes the main one.
        args.model = Which::Afe;
    }
    let data = args.data.load_retrained(retrained)?;
    if let Some(tag) = retrained.tag() {
        tracing::info!(ablation = tag, models = %data.models.display(), "a retrained ablation: its networks go beside the main ones");
    }
    let s = &data.samples;
    let every = config.every_goal;
    let sizes = |name: &str| match name {
        "afe" => s.triplets.0.len(),
        "cql" => training_set(every, &s.transitions_to_every_state, &s.transitions.0).len(),
        "pt" => training_set(every, &s.plan_steps_to_every_state, &s.plan_steps.0).len(),
        // One segment (TD-MPC2) or history (Meta-DT) per transition.
        "tdmpc2" | "metadt_context" | "metadt" => {
            training_set(every, &s.transitions_to_every_state, &s.transitions.0).len()
        }
        _ => training_set(every, &s.proposals_to_every_state, &s.proposals.0).len(),
    };
    let bar = super::progress::bar(0, "samples", args.json);
    let started = std::time::Instant::now();
    let results = train(
        args.model,
        &data.samples,
        &config,
        &data.models,
        |name, epoch, done| {
            if bar.position() > done as u64 {
                bar.reset();
            }
            bar.set_length(sizes(name) as u64);
            let epochs = match name {
                "afe" => config.afe_epochs,
                "cql" => config.cql_epochs,
                "pt" => config.pt_epochs,
                "tdmpc2" => config.tdmpc2_epochs,
                "metadt_context" => config.metadt_context_epochs,
                "metadt" => config.metadt_epochs,
                _ => config.apn_epochs,
            };
            bar.set_message(format!("{name} epoch {epoch}/{epochs}"));
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    let (validation, kept) = data.validate(true)?;
    if !args.json {
        for (name, history) in &results {
            let selection = match name.as_str() {
                "afe" => "recall@10",
                "metadt_context" => "   reward",
                _ => "    top-1",
            };
            let terms: Vec<&str> = history
                .first()
                .map(|e| e.terms.iter().map(|t| t.0.as_str()).collect())
                .unwrap_or_default();
            outln!(
                "{name}: epoch  train loss  val loss  val accuracy  {selection}  secs  ({})",
                terms.join(", ")
            );
            for e in history {
                let values: Vec<String> = e.terms.iter().map(|t| format!("{:.4}", t.1)).collect();
                outln!(
                    "{name}: {:5}  {:10.4}  {:8.4}  {:11.1}%  {:8.1}%  {:4.0}  ({})",
                    e.epoch,
                    e.train_loss,
                    e.val_loss,
                    100.0 * e.val_accuracy,
                    100.0 * e.selection,
                    e.secs,
                    values.join(", ")
                );
            }
        }
        let wrote = match args.model {
            Which::Cql => "cql.{bpk,json}",
            Which::Pt => "pt.{bpk,json}",
            Which::Tdmpc2 => "tdmpc2.{bpk,json}",
            Which::Metadt => "{metadt_context,metadt}.{bpk,json}",
            Which::MetadtTransformer => "metadt.{bpk,json}",
            Which::Apn => "apn.{bpk,json}",
            Which::Afe => "afe.{bpk,json}, bank.bin",
            Which::All => "{afe,apn}.{bpk,json}, bank.bin",
        };
        outln!(
            "trained in {:.0} s; wrote {}/{wrote}, *_history.csv, *_history.svg, validation.json",
            started.elapsed().as_secs_f64(),
            data.models.display()
        );
        if !kept.is_empty() {
            outln!(
                "figures of {} kept from the last validation.json (checkpoint and samples unchanged; `tal-agent validate` measures everything)",
                kept.join(", ")
            );
        }
    }
    print_validation(&validation, args.json)
}

pub fn run_validate(args: ValidateArgs) -> Result<()> {
    let retrained = Retrained {
        cls_only: args.cls_only,
        mlp: args.mlp,
    };
    print_validation(
        &args.data.load_retrained(retrained)?.validate(false)?.0,
        args.json,
    )
}
