//! `tal-agent bench`: training throughput (samples per second of the AFE and the APN, with one
//! thread as the baseline beside the default two shards) and evaluation throughput (tasks per
//! minute and simulated actions per second of TAL with MCAS, beside replaying the same tasks'
//! dataset plans, which is the physics alone; optionally several seeds side by side against one
//! alone). Medians of per-step figures; noisy machines should compare the ratios. And Meta-DT's
//! token variants trained side by side from the same weights on the same batches, which is how
//! the embedding layer norm was found to stop the transformer learning (`models/metadt.rs`); and
//! its transformer's training steps with the frozen context model's contexts inferred in the
//! step against inferred once before, which showed that the context model is not where a step's
//! time goes; and both of its stages' steps on batches drawn path by path against shuffled
//! samples, since a step encodes each distinct state once.

use crate::commands::stdout::outln;
use std::collections::HashSet;
use std::time::Instant;

use anyhow::{Context, Result};
use burn::module::Module;
use burn::optim::AdamWConfig;
use clap::Subcommand;
use tal_agent::harness::evaluate::{EvalConfig, Evaluation, evaluate};
use tal_agent::harness::kg::KnowledgeGraph;
use tal_agent::harness::replay::replay;
use tal_agent::harness::run_dir::RunDir;
use tal_agent::harness::samples::History;
use tal_agent::models::afe::AfeModel;
use tal_agent::models::apn::Apn;
use tal_agent::models::checkpoint::{self, Checkpointed};
use tal_agent::models::encoder::ModelConfig;
use tal_agent::models::flops;
use tal_agent::models::metadt::{ContextModel, MetaDt, MetaDtShape};
use tal_agent::models::pt::PlanTransformer;
use tal_agent::models::train::{
    Loss, Objective, Samples, by_path, epoch_order_rng, gradients, infer_contexts, metadt_training,
    metadt_training_paths, training_device, training_set,
};
use tal_agent::models::train_config::TrainConfig;
use tal_vocab::rng::SceneRng;

use super::learn::ModelData;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Training samples per second for the AFE and the APN at the default sizes, one shard against two.
    Train {
        #[command(flatten)]
        data: ModelData,
        /// Timed steps per model and shard count (after one untimed step).
        #[arg(long, default_value_t = 12)]
        steps: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Tasks per minute and simulated actions per second of a planner (TAL with MCAS by default)
    /// on a dataset's first test tasks: one wave at a time, then one lane per core (whose plans
    /// must be the same).
    Eval {
        #[command(flatten)]
        data: ModelData,
        /// Test tasks planned.
        #[arg(long, default_value_t = 48)]
        tasks: usize,
        /// The planner: `tal`, `bc` or `tal-plus`.
        #[arg(long, default_value = "tal", value_parser = clap::builder::PossibleValuesParser::new(tal_agent::methods::names()))]
        method: String,
        /// Also plan the same tasks with these seeds' models side by side (a thread and a
        /// connection each, as `eval --seeds` does), against the one seed of --seed alone.
        #[arg(long, value_delimiter = ',')]
        side_by_side: Vec<u64>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Meta-DT's decision transformer: training samples per second with the frozen context
    /// model's contexts inferred in every step against inferred once before the epochs (what
    /// `train` does), what inferring them costs, and the epoch each gives on the seed's training
    /// split. A freshly initialised context model stands in for a trained one (the time does not
    /// depend on the weights), so none needs to be saved.
    MetadtContexts {
        #[command(flatten)]
        data: ModelData,
        /// Timed steps each way (after one untimed step), on the first (steps + 1) batches'
        /// histories.
        #[arg(long, default_value_t = 12)]
        steps: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Meta-DT's training steps, its context model's and its transformer's, on batches drawn
    /// path by path (`train --metadt-paths-per-batch`) against shuffled samples, every order
    /// from the same initial weights: samples per second, the distinct states a batch reads, the
    /// epoch each gives on the seed's training split, and the training loss by quarter. Freshly initialised models stand in for
    /// trained ones (the time does not depend on the weights).
    MetadtBatches {
        #[command(flatten)]
        data: ModelData,
        /// Counts of training paths a path-drawn batch takes its samples from, comma-separated:
        /// each is measured beside the shuffled samples.
        #[arg(long, value_delimiter = ',', default_value = "4")]
        paths_per_batch: Vec<usize>,
        /// Timed steps each way and stage (after one untimed step); their training losses are
        /// printed by quarter, so a few hundred show whether batches by path learn as fast.
        #[arg(long, default_value_t = 12)]
        steps: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Meta-DT's token variants (the official embedding layer norm, without z, without R̂)
    /// and PT, each trained from the same initial weights on the same training batches at the
    /// default batch size and learning rate: their losses side by side, averaged over every
    /// --every steps, each row printed as its variant finishes. Needs the seed's Meta-DT
    /// context model (`train --model metadt`). A Meta-DT variant takes about 9 minutes here.
    MetadtVariants {
        #[command(flatten)]
        data: ModelData,
        /// The variants, comma-separated: `pt` (PT on its own samples), `metadt` (as trained:
        /// no embedding norm), `no-z`, `no-r`, `bare` (neither z nor R̂), `norm` (the official
        /// embedding norm), `norm-no-z`, `norm-no-r`.
        #[arg(long, value_delimiter = ',', default_value = "pt,metadt,no-z,no-r,bare,norm,norm-no-z,norm-no-r",
              value_parser = clap::builder::PossibleValuesParser::new(["pt", "metadt", "no-z", "no-r", "bare", "norm", "norm-no-z", "norm-no-r"]))]
        variants: Vec<String>,
        /// Training steps per variant.
        #[arg(long, default_value_t = 300)]
        steps: usize,
        /// Steps averaged per printed loss.
        #[arg(long, default_value_t = 25)]
        every: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

/// The Meta-DT variants `bench metadt-variants` can train beside PT: a name, and the switches
/// of [`MetaDtShape`] (embedding layer norm, z in the state tokens, R̂ in the return tokens).
const METADT_VARIANTS: [(&str, [bool; 3]); 7] = [
    ("metadt", [false, true, true]),
    ("no-z", [false, false, true]),
    ("no-r", [false, true, false]),
    ("bare", [false, false, false]),
    ("norm", [true, true, true]),
    ("norm-no-z", [true, false, true]),
    ("norm-no-r", [true, true, false]),
];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { 0.0 } else { v[v.len() / 2] }
}

/// `steps` random batches of `samples`, drawn with replacement (the same batches for the same
/// `samples` and batch size).
fn random_batches<S: Clone>(samples: &[S], steps: usize, batch: usize) -> Vec<Vec<S>> {
    let mut rng = SceneRng::new(1);
    (0..steps)
        .map(|_| {
            (0..batch)
                .map(|_| samples[rng.below(samples.len())].clone())
                .collect()
        })
        .collect()
}

/// Trains `model` for one AdamW step on each of `batches`; each step's loss and seconds.
fn train_on<M: Checkpointed + Sync, S: Clone + Sync>(
    mut model: M,
    batches: &[Vec<S>],
    config: &TrainConfig,
    loss: &(impl Fn(&M, &[S]) -> Loss + Sync),
) -> Vec<(f32, f64)> {
    let mut optim = AdamWConfig::new()
        .with_weight_decay(config.weight_decay)
        .init();
    let mut curve = Vec::with_capacity(batches.len());
    for batch in batches {
        let started = Instant::now();
        let (value, _, grads) = gradients(&model, batch, config.shards, loss);
        model = optim.step(config.lr, model, grads);
        curve.push((value, started.elapsed().as_secs_f64()));
    }
    curve
}

/// Trains `model` for `steps` AdamW steps on [`random_batches`] of `samples`; each step's loss
/// and seconds.
fn train_steps<M: Checkpointed + Sync, S: Clone + Sync>(
    model: M,
    samples: &[S],
    config: &TrainConfig,
    steps: usize,
    loss: &(impl Fn(&M, &[S]) -> Loss + Sync),
) -> Vec<(f32, f64)> {
    train_on(
        model,
        &random_batches(samples, steps, config.batch),
        config,
        loss,
    )
}

/// Median samples/s of training steps of `model` on `batches` (the first untimed).
fn samples_per_second<M: Checkpointed + Sync, S: Clone + Sync>(
    model: M,
    batches: &[Vec<S>],
    config: &TrainConfig,
    loss: &(impl Fn(&M, &[S]) -> Loss + Sync),
) -> f64 {
    median_rate(&train_on(model, batches, config, loss), batches)
}

/// The median samples/s of `timed` steps (a loss and the seconds of each) on `batches`, the
/// first step left out.
fn median_rate<S>(timed: &[(f32, f64)], batches: &[Vec<S>]) -> f64 {
    median(
        timed
            .iter()
            .zip(batches)
            .skip(1)
            .map(|(&(_, secs), batch)| batch.len() as f64 / secs)
            .collect(),
    )
}

/// The mean loss of each `every` steps of `curve` (and of the steps left at its end).
fn block_means(curve: &[(f32, f64)], every: usize) -> Vec<f32> {
    curve
        .chunks(every.max(1))
        .map(|c| c.iter().map(|&(l, _)| l).sum::<f32>() / c.len() as f32)
        .collect()
}

/// `bench metadt-variants`: each of `variants` (`pt` or a name of [`METADT_VARIANTS`]) trained
/// alike; `done` is given each one's name and its losses averaged over each `every` steps as
/// it finishes.
fn metadt_variants(
    data: &ModelData,
    variants: &[String],
    steps: usize,
    every: usize,
    mut done: impl FnMut(&str, Vec<f32>),
) -> Result<()> {
    let loaded = data.load()?;
    let samples = &loaded.samples;
    let config = TrainConfig {
        seed: data.seed,
        ..TrainConfig::default()
    };
    let objective = Objective::new(&samples.graphs, &samples.stats, &config);
    let device = training_device(config.seed);
    let (context, _) = checkpoint::load::<ContextModel>(&loaded.models, &device).with_context(
        || {
            format!(
                "bench metadt-variants trains over the saved Meta-DT context model of --seed {}: train it with `tal-agent train --model metadt`",
                data.seed
            )
        },
    )?;
    let every_goal = config.every_goal;
    let plan_steps = training_set(
        every_goal,
        &samples.plan_steps_to_every_state,
        &samples.plan_steps.0,
    );
    let train = metadt_training(samples, every_goal);
    for name in variants {
        // Every variant starts from the same generator state, so equal shapes get equal weights.
        device.seed(config.seed);
        if name == "pt" {
            let pt = PlanTransformer::new(&config.model, &device);
            let curve = train_steps(pt, plan_steps, &config, steps, &|m, b| objective.pt(m, b).0);
            done(name, block_means(&curve, every));
            continue;
        }
        let Some(&(_, [embed_norm, context_tokens, return_tokens])) =
            METADT_VARIANTS.iter().find(|(n, _)| n == name)
        else {
            anyhow::bail!("--variants: no variant `{name}`");
        };
        let model = ModelConfig {
            metadt: MetaDtShape {
                embed_norm,
                context_tokens,
                return_tokens,
                ..config.model.metadt.clone()
            },
            ..config.model.clone()
        };
        let dt = MetaDt::new(&model, context.clone(), 1.0, &device);
        let curve = train_steps(dt, &train, &config, steps, &|m, b| objective.metadt(m, b).0);
        done(name, block_means(&curve, every));
    }
    Ok(())
}

/// The samples of `data` and the default training configuration with its seed.
fn seeded_samples(data: &ModelData) -> Result<(Samples, TrainConfig)> {
    let config = TrainConfig {
        seed: data.seed,
        ..TrainConfig::default()
    };
    Ok((data.load()?.samples, config))
}

/// The states `batch`'s histories read: each step's and the goal, each counted once.
fn distinct_states(batch: &[History]) -> usize {
    let mut states: HashSet<i64> = HashSet::new();
    for h in batch {
        states.extend(h.steps.iter().map(|t| t.current));
        states.insert(h.current().goal);
    }
    states.len()
}

/// Mean edges per scene graph of the first 1000 training triplets' states, rounded.
fn mean_edges(samples: &Samples) -> usize {
    let states: Vec<i64> = samples
        .triplets
        .0
        .iter()
        .take(1000)
        .flat_map(|t| [t.s1, t.s2, t.s3])
        .collect();
    let edges: usize = states
        .iter()
        .map(|&n| samples.graphs.get(n).edge_from.len())
        .sum();
    (edges as f64 / states.len().max(1) as f64).round() as usize
}

/// Median seconds of `reps` runs (after one untimed) of `products`, each made with random
/// matrices of its shape on `device` at burn's own parallelism: a step's matrix products
/// without the rest of the step (element-wise work, allocation, autodiff bookkeeping).
fn products_secs(products: &[flops::Product], device: &burn::prelude::Device, reps: usize) -> f64 {
    use burn::prelude::Tensor;
    use burn::tensor::Distribution;
    let operands: Vec<_> = products
        .iter()
        .map(|p| {
            (
                Tensor::<2>::random([p.m, p.k], Distribution::Default, device),
                Tensor::<2>::random([p.k, p.n], Distribution::Default, device),
                p.count,
            )
        })
        .collect();
    let mut secs = Vec::new();
    for rep in 0..=reps.max(1) {
        let started = Instant::now();
        for (a, b, count) in &operands {
            for _ in 0..*count {
                // flex computes eagerly: the product is made here (a copy out would be timed too).
                drop(a.clone().matmul(b.clone()));
            }
        }
        if rep > 0 {
            secs.push(started.elapsed().as_secs_f64());
        }
    }
    median(secs)
}

pub fn run_bench(command: BenchCommand) -> Result<()> {
    match command {
        BenchCommand::Train { data, steps, json } => {
            let samples = data.load()?.samples;
            // [afe, apn] samples/s with one shard, then with two.
            let mut rates = [[0.0; 2]; 2];
            for (k, shards) in [1, 2].into_iter().enumerate() {
                let config = TrainConfig {
                    shards,
                    ..TrainConfig::default()
                };
                let objective = Objective::new(&samples.graphs, &samples.stats, &config);
                let device = training_device(0);
                rates[k][0] = samples_per_second(
                    AfeModel::new(&config.model, &device),
                    &random_batches(&samples.triplets.0, steps + 1, config.batch),
                    &config,
                    &|m, b| objective.afe(m, b).0,
                );
                rates[k][1] = samples_per_second(
                    Apn::new(&config.model, &device),
                    &random_batches(&samples.proposals.0, steps + 1, config.batch),
                    &config,
                    &|m, b| objective.apn(m, b).0,
                );
            }
            // The matrix products of a step, and how long the same products take alone.
            let model = TrainConfig::default().model;
            let (batch, edges) = (TrainConfig::default().batch, mean_edges(&samples));
            let device = training_device(0);
            let steps_products = [
                flops::afe_step(&model, batch, edges),
                flops::apn_step(&model, batch, edges),
            ];
            let work = steps_products
                .each_ref()
                .map(|p| flops::total(p) / batch as f64);
            let alone = steps_products
                .each_ref()
                .map(|p| batch as f64 / products_secs(p, &device, steps));
            // About what the machine's matrix products do at their best (the networks' are
            // smaller and do less).
            let square = [flops::Product {
                m: 1024,
                k: 1024,
                n: 1024,
                count: 1,
            }];
            let peak = flops::total(&square) / products_secs(&square, &device, steps);
            let out = serde_json::json!({
                "afe_samples_per_sec_1_shard": rates[0][0], "afe_samples_per_sec_2_shards": rates[1][0], "afe_speedup": rates[1][0] / rates[0][0],
                "apn_samples_per_sec_1_shard": rates[0][1], "apn_samples_per_sec_2_shards": rates[1][1], "apn_speedup": rates[1][1] / rates[0][1],
                "afe_gflop_per_sample": work[0] / 1e9, "apn_gflop_per_sample": work[1] / 1e9,
                "afe_samples_per_sec_products_alone": alone[0], "apn_samples_per_sec_products_alone": alone[1],
                "mean_edges": edges, "matmul_1024_gflops": peak / 1e9,
            });
            if json {
                outln!("{out}");
            } else {
                outln!(
                    "training samples/s at the default sizes (batch {}; median of {steps} steps):",
                    TrainConfig::default().batch
                );
                for (name, m) in [("AFE (triplets)", 0), ("APN (samples) ", 1)] {
                    outln!(
                        "  {name}: {:6.1} with 1 shard, {:6.1} with 2 shards ({:.2}x); {:.3} GFLOP of matrix products each, {:.1} GFLOP/s; the same products alone: {:6.1}/s",
                        rates[0][m],
                        rates[1][m],
                        rates[1][m] / rates[0][m],
                        work[m] / 1e9,
                        rates[1][m] * work[m] / 1e9,
                        alone[m],
                    );
                }
                outln!(
                    "  the machine's matrix products at their best (1024 x 1024 x 1024, median of {steps}): {:.1} GFLOP/s, {:.0} AFE triplets/s and {:.0} APN samples/s at that rate (mean {edges} edges per graph)",
                    peak / 1e9,
                    peak / work[0],
                    peak / work[1],
                );
            }
            Ok(())
        }
        BenchCommand::MetadtContexts { data, steps, json } => {
            anyhow::ensure!(steps > 0, "--steps must be at least 1");
            let (samples, config) = seeded_samples(&data)?;
            let objective = Objective::new(&samples.graphs, &samples.stats, &config);
            let device = training_device(config.seed);
            let train = metadt_training(&samples, config.every_goal);
            let timed = &train[..train.len().min((steps + 1) * config.batch)];
            let context = ContextModel::new(&config.model, &device);
            let transformer = || MetaDt::new(&config.model, context.clone(), 1.0, &device);
            let in_step = samples_per_second(
                transformer(),
                &random_batches(timed, steps + 1, config.batch),
                &config,
                &|m, b| objective.metadt(m, b).0,
            );
            let started = Instant::now();
            let contexted = infer_contexts(&objective, &context.valid(), timed, &config);
            let inferred = timed.len() as f64 / started.elapsed().as_secs_f64();
            let given = samples_per_second(
                transformer(),
                &random_batches(&contexted, steps + 1, config.batch),
                &config,
                &|m, b| objective.metadt_given(m, b).0,
            );
            let n = train.len() as f64;
            let out = serde_json::json!({
                "training_histories": train.len(),
                "samples_per_sec_contexts_in_step": in_step,
                "samples_per_sec_contexts_given": given,
                "speedup": given / in_step,
                "contexts_inferred_per_sec": inferred,
                "epoch_secs_contexts_in_step": n / in_step,
                "epoch_secs_contexts_given": n / given,
                "inferring_secs": n / inferred,
            });
            if json {
                outln!("{out}");
            } else {
                outln!(
                    "Meta-DT's decision transformer, {} training histories of {} (batch {}; median of {steps} steps):",
                    train.len(),
                    data.dataset,
                    config.batch
                );
                outln!(
                    "  contexts inferred in every step: {in_step:6.1} samples/s, an epoch {:.0} s",
                    n / in_step
                );
                outln!(
                    "  contexts inferred once:          {given:6.1} samples/s ({:.2}x), an epoch {:.0} s, after {:.0} s inferring them ({inferred:.0}/s)",
                    given / in_step,
                    n / given,
                    n / inferred
                );
            }
            Ok(())
        }
        BenchCommand::MetadtBatches {
            data,
            paths_per_batch,
            steps,
            json,
        } => {
            anyhow::ensure!(steps > 0, "--steps must be at least 1");
            anyhow::ensure!(
                paths_per_batch.iter().all(|&k| k > 0),
                "--paths-per-batch: each count must be at least 1"
            );
            let (samples, config) = seeded_samples(&data)?;
            let objective = Objective::new(&samples.graphs, &samples.stats, &config);
            let device = training_device(config.seed);
            let train = metadt_training(&samples, config.every_goal);
            let paths = metadt_training_paths(&samples, config.every_goal);
            // Shuffled samples first (the baseline), then each count of paths.
            let mut orders = vec![(
                "shuffled".to_string(),
                random_batches(&train, steps + 1, config.batch),
            )];
            for &k in &paths_per_batch {
                // The first epoch's batches of `train --metadt-paths-per-batch k`.
                let order = by_path(paths, k, &mut epoch_order_rng(config.seed));
                let batches = order
                    .chunks(config.batch)
                    .take(steps + 1)
                    .map(|chunk| chunk.iter().map(|&i| train[i].clone()).collect())
                    .collect();
                orders.push((format!("by {k} paths"), batches));
            }
            let fresh = || {
                device.seed(config.seed);
                ContextModel::new(&config.model, &device)
            };
            let context = fresh();
            let quarter = (steps + 1).div_ceil(4);
            let n = train.len() as f64;
            let mut rows = Vec::new();
            if !json {
                outln!(
                    "Meta-DT's training steps on {} training histories of {} (batch {}), each order from the same weights: median samples/s of {steps} steps, and the training loss by quarter of the steps",
                    train.len(),
                    data.dataset,
                    config.batch
                );
            }
            for (name, batches) in &orders {
                let states = batches
                    .iter()
                    .map(|b| distinct_states(b) as f64)
                    .sum::<f64>()
                    / batches.len() as f64;
                let context_steps = train_on(fresh(), batches, &config, &|m, b| {
                    objective.metadt_context(m, b).0
                });
                device.seed(config.seed ^ 0xD7_D7);
                let transformer = MetaDt::new(&config.model, context.clone(), 1.0, &device);
                let transformer_steps = train_on(transformer, batches, &config, &|m, b| {
                    objective.metadt(m, b).0
                });
                let mut stages = Vec::new();
                for (stage, timed) in [
                    ("context model", context_steps),
                    ("transformer", transformer_steps),
                ] {
                    let rate = median_rate(&timed, batches);
                    let loss = block_means(&timed, quarter);
                    if !json {
                        let cells: Vec<String> = loss.iter().map(|l| format!("{l:.2}")).collect();
                        outln!(
                            "  {name:<12} {stage:<13} {rate:6.1} samples/s (an epoch {:5.0} s), {states:5.1} distinct states a batch; loss {}",
                            n / rate,
                            cells.join(" ")
                        );
                    }
                    stages.push(serde_json::json!({
                        "stage": stage,
                        "samples_per_sec": rate,
                        "epoch_secs": n / rate,
                        "mean_loss_by_quarter": loss,
                    }));
                }
                rows.push(serde_json::json!({
                    "order": name,
                    "distinct_states_per_batch": states,
                    "stages": stages,
                }));
            }
            if json {
                outln!(
                    "{}",
                    serde_json::json!({"training_histories": train.len(), "steps": steps, "orders": rows})
                );
            }
            Ok(())
        }
        BenchCommand::MetadtVariants {
            data,
            variants,
            steps,
            every,
            json,
        } => {
            anyhow::ensure!(steps > 0, "--steps must be at least 1");
            anyhow::ensure!(every > 0, "--every must be at least 1");
            if !json {
                outln!(
                    "training loss, mean of each {every} steps ({} samples per batch; the Meta-DT variants all see the same batches, PT its own):",
                    TrainConfig::default().batch
                );
            }
            let mut rows = Vec::new();
            metadt_variants(&data, &variants, steps, every, |name, losses| {
                if json {
                    rows.push(serde_json::json!({"variant": name, "mean_loss": losses}));
                } else {
                    let cells: Vec<String> = losses.iter().map(|l| format!("{l:5.2}")).collect();
                    outln!("  {name:<10} {}", cells.join(" "));
                }
            })?;
            if json {
                outln!(
                    "{}",
                    serde_json::json!({"steps": steps, "every": every, "variants": rows})
                );
            }
            Ok(())
        }
        BenchCommand::Eval {
            data,
            tasks,
            method,
            side_by_side,
            json,
        } => {
            let run = RunDir::new(&data.run);
            let mut env = tal_agent::harness::env::open(None, &run)?;
            let config = EvalConfig {
                limit: tasks,
                lanes: 1,
                ..EvalConfig::new(&data.dataset, "test", &method, vec![data.seed])
            };
            // The baseline: the same tasks' dataset plans replayed, the physics alone.
            let kg = KnowledgeGraph::open(&run.require_kg()?)?;
            let test: Vec<_> = tal_agent::harness::dataset::load(&run, &data.dataset, "test")?
                .into_iter()
                .take(tasks)
                .collect();
            let (instance, _) = env.create(0)?;
            let started = Instant::now();
            for task in &test {
                replay(env.as_mut(), &kg, instance, task)?;
            }
            let replay_secs = started.elapsed().as_secs_f64();
            env.destroy(instance)?;
            let replayed: usize = test.iter().map(|t| t.length).sum();
            // A bench's results are not the run's: they are not saved.
            let Evaluation {
                summary,
                timing,
                lines,
                ..
            } = evaluate(env.as_ref(), &run, &config, |_, _| {})?;
            let laned = EvalConfig {
                lanes: 0,
                ..config.clone()
            };
            let Evaluation {
                timing: laned_timing,
                lines: laned_lines,
                ..
            } = evaluate(env.as_ref(), &run, &laned, |_, _| {})?;
            anyhow::ensure!(
                laned_lines == lines,
                "planning in lanes changed the plans: a wave's plans depend on the others"
            );
            let mut out = serde_json::json!({
                "method": method,
                "tasks": summary.tasks,
                "tasks_per_minute": timing.tasks_per_minute,
                "simulated_actions_per_second": timing.simulated_actions_per_second,
                "server_steps_per_second": timing.server_steps_per_second,
                "lanes_tasks_per_minute": laned_timing.tasks_per_minute,
                "lanes_simulated_actions_per_second": laned_timing.simulated_actions_per_second,
                "lanes_speedup": laned_timing.tasks_per_minute / timing.tasks_per_minute,
                "replay_actions_per_second": replayed as f64 / replay_secs,
                "R_S": summary.R_S,
            });
            if !side_by_side.is_empty() {
                let config = EvalConfig {
                    seeds: side_by_side.clone(),
                    lanes: 1,
                    ..config
                };
                let many = evaluate(env.as_ref(), &run, &config, |_, _| {})?.timing;
                out["side_by_side_seeds"] = serde_json::json!(side_by_side);
                out["side_by_side_tasks_per_minute"] = serde_json::json!(many.tasks_per_minute);
                out["side_by_side_speedup"] =
                    serde_json::json!(many.tasks_per_minute / timing.tasks_per_minute);
            }
            if json {
                outln!("{out}");
            } else {
                outln!(
                    "{method} on the first {} test tasks of {}, one wave at a time: {:.1} tasks/min, {:.0} simulated actions/s ({:.0} server steps/s, plans sharing a state and an action sharing a step)",
                    summary.tasks,
                    data.dataset,
                    timing.tasks_per_minute,
                    timing.simulated_actions_per_second,
                    timing.server_steps_per_second
                );
                outln!(
                    "one lane of waves per core: {:.1} tasks/min, {:.0} simulated actions/s ({:.2}x; the same plans)",
                    laned_timing.tasks_per_minute,
                    laned_timing.simulated_actions_per_second,
                    laned_timing.tasks_per_minute / timing.tasks_per_minute
                );
                outln!(
                    "baseline, the same tasks' dataset plans replayed one step at a time: {:.0} actions/s",
                    out["replay_actions_per_second"].as_f64().unwrap_or(0.0)
                );
                if let Some(speedup) = out["side_by_side_speedup"].as_f64() {
                    outln!(
                        "seeds {side_by_side:?} side by side: {:.1} tasks/min (a task planned by each seed counts once per seed), {speedup:.2}x one seed alone",
                        out["side_by_side_tasks_per_minute"].as_f64().unwrap_or(0.0)
                    );
                }
            }
            Ok(())
        }
    }
}
