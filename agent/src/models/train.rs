//! Training the AFE (with its classifier) and the APN on a dataset's training split, with a
//! fixed subsample of the validation split measured after every epoch: each loss term, the
//! accuracies and the figure the checkpoint is chosen by go to a CSV file and an SVG plot, and
//! the best epoch's weights by that figure are kept as a checkpoint: the latest epoch within one
//! standard error of the best figure ([`replaces_checkpoint`]), since on a subsample of a few
//! thousand a difference below that is noise and the later epoch is the better trained.
//!
//! - AFE loss per batch of triplets: L_cls(a12) + L_cls(a23) + L_f + L_add (or L_cls only),
//!   L_cls a softmax cross-entropy per one-hot block (`loss.rs`). Its checkpoint is chosen by
//!   CAG recall@10 (is a val sample's next action among the ten candidates CAG reads off the
//!   task feature?), since candidate sets are what planning takes from the AFE.
//! - APN loss: the same per-block cross-entropy; chosen by top-1 (the executable action with
//!   the highest score, the sum of its four probabilities, is the plan's).
//! - CQL (a baseline, `cql.rs`): TD loss + α · conservative term on the APN's transitions, with
//!   a target network copied every `target_update` steps; chosen by top-1 of the summed values.
//! - TD-MPC2 (a baseline, `tdmpc2.rs`): its world model's, values' and policy prior's losses
//!   over segments of up to three transitions, TD targets from a target network copied every
//!   `target_update` steps; chosen by the policy prior's top-1.
//! - The Plan Transformer (a baseline, `pt.rs`): the per-block cross-entropy of the current
//!   action given the goal and the last steps of the path; chosen by top-1 as the APN.
//! - Meta-DT (a baseline, `metadt.rs`), in two stages: its context model on the reward
//!   decoder's cross-entropy over Eq. 16's three rewards, chosen by that accuracy; then, that
//!   model frozen, its decision transformer on the per-block cross-entropy, chosen by top-1.
//!
//! The node features are standardised with statistics of the training split's states
//! ([`NodeStats`]), saved with each checkpoint.
//!
//! A step is data-parallel: the batch is cut into `shards` consecutive parts, each part's loss
//! and gradients are computed on its own thread with its own copy of the model's leaves, and
//! the gradients are summed in part order. burn's CPU backend keeps a step of these small
//! matrices on one core, so two shards use both cores of the machine. The number of shards is
//! part of the configuration, not of the machine, so the same seed gives the same weights
//! anywhere (L_f compares the pairs within a part).

use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::RwLock;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use burn::optim::{AdamWConfig, GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use tal_proto::v1 as pb;
use tal_vocab::ActionSpace;
use tal_vocab::rng::SceneRng;

use super::afe::{Afe, AfeModel};
use super::apn::Apn;
use super::checkpoint::{self, Checkpointed};
use super::cql::{QNetwork, conservative_penalty, taken_values, td_loss, td_targets};
use super::dropout::Dropout;
use super::featurize::{GraphBatch, GraphTensors, NodeStats, change_scaled, l1_distance};
use super::loss::{additivity, block_cross_entropy, feature_cosine, mean_norm};
use super::metadt::{self, ContextInputs, ContextModel, ContextStep, MetaDt, reward_class};
use super::parts::{
    PARTS_LEN, block_softmax, executable_parts, one_hot, parts, right_per_block, score,
};
use super::pt::{self, PlanTransformer, action_slots};
use super::tdmpc2::{HORIZON as TDMPC2_HORIZON, SegmentInputs, TdMpc2};
use super::train_config::{Epoch, TrainConfig};
use super::validate::{cag_recall, cags, training_bank};
use crate::harness::dataset::Task;
use crate::harness::files::write_atomic;
use crate::harness::kg::KnowledgeGraph;
use crate::harness::samples::{
    COMPLETION_REWARD, History, Labelled, PlanStep, ProposalSample, Segment, Transition, Triplet,
    histories, plan_steps, segments, stitched_proposals, transitions,
};
use crate::methods::tal::cag::BankReading;

/// The scene graphs training needs, by knowledge-graph node.
pub struct Graphs(HashMap<i64, pb::SceneGraph>);

impl Graphs {
    /// Loads every node in `nodes` from the knowledge graph.
    pub fn load(kg: &KnowledgeGraph, nodes: impl IntoIterator<Item = i64>) -> Result<Graphs> {
        let mut map = HashMap::new();
        for n in nodes {
            if let std::collections::hash_map::Entry::Vacant(e) = map.entry(n) {
                e.insert(kg.graph(n)?);
            }
        }
        Ok(Graphs(map))
    }

    /// Graphs given by node (tests, and tools that hold their own).
    pub fn from_map(graphs: HashMap<i64, pb::SceneGraph>) -> Graphs {
        Graphs(graphs)
    }

    /// The graph of node `n`.
    pub fn get(&self, n: i64) -> &pb::SceneGraph {
        &self.0[&n]
    }

    /// The node-feature statistics of a training split's states and of its steps' changes (what
    /// every model's inputs are standardised with).
    pub fn training_stats(&self, train: &[Task]) -> NodeStats {
        let mut nodes: Vec<i64> = train.iter().flat_map(|t| t.nodes.iter().copied()).collect();
        nodes.sort_unstable();
        nodes.dedup();
        let mut steps: Vec<(i64, i64)> = train
            .iter()
            .flat_map(|t| t.nodes.windows(2).map(|w| (w[0], w[1])))
            .collect();
        steps.sort_unstable();
        steps.dedup();
        let steps: Vec<_> = steps
            .iter()
            .map(|&(a, b)| (self.get(a), self.get(b)))
            .collect();
        NodeStats::fit(nodes.iter().map(|&n| self.get(n)), &steps)
    }

    /// `task`'s rewarded transitions (paper Eq. 16; see [`transitions`]), the L1 distance taken
    /// over node features scaled by `stats`' typical changes.
    pub fn rewarded(&self, task: &Task, every_goal: bool, stats: &NodeStats) -> Vec<Transition> {
        let scaled: Vec<Vec<f32>> = task
            .nodes
            .iter()
            .map(|&n| change_scaled(self.get(n), stats))
            .collect();
        transitions(task, every_goal, |i, j| l1_distance(&scaled[i], &scaled[j]))
    }

    /// The graphs of `nodes`, standardised with `stats` and batched into one disjoint graph on `device`.
    pub fn batch(
        &self,
        nodes: impl Iterator<Item = i64>,
        stats: &NodeStats,
        device: &Device,
    ) -> GraphTensors {
        GraphBatch::tensors(nodes.map(|n| &self.0[&n]), stats, device)
    }

    /// Each list's states encoded by `encode`, [list length, width] per list. The distinct
    /// states of all the lists go through the encoder once, as one batch: one pass of larger
    /// matrix products instead of a pass per list (a triplet's three states, a sample's current
    /// state and goal), and a state that two rows share is encoded once.
    pub fn encoded<const N: usize>(
        &self,
        lists: &[Vec<i64>; N],
        stats: &NodeStats,
        device: &Device,
        encode: impl Fn(&GraphTensors) -> Tensor<2>,
    ) -> [Tensor<2>; N] {
        let mut distinct: Vec<i64> = Vec::new();
        let mut row_of: HashMap<i64, i64> = HashMap::new();
        let rows: Vec<Vec<i64>> = lists
            .iter()
            .map(|list| {
                list.iter()
                    .map(|&n| {
                        *row_of.entry(n).or_insert_with(|| {
                            distinct.push(n);
                            distinct.len() as i64 - 1
                        })
                    })
                    .collect()
            })
            .collect();
        let encoded = encode(&self.batch(distinct.into_iter(), stats, device));
        let mut rows = rows.into_iter();
        std::array::from_fn(|_| {
            let r = rows.next().expect("one row list per list");
            let n = r.len();
            encoded.clone().select(
                0,
                Tensor::<1, Int>::from_data(TensorData::new(r, [n]), device),
            )
        })
    }

    /// SHA-256 of the `train` and `val` tasks and of these graphs, in node order.
    fn digest(&self, train: &[Task], val: &[Task]) -> Result<String> {
        use prost::Message;
        let tasks = serde_json::to_vec(&(train, val))?;
        let mut nodes: Vec<&i64> = self.0.keys().collect();
        nodes.sort();
        let graphs: Vec<u8> = nodes
            .into_iter()
            .flat_map(|n| {
                let mut bytes = n.to_le_bytes().to_vec();
                bytes.extend(self.0[n].encode_length_delimited_to_vec());
                bytes
            })
            .collect();
        Ok(checkpoint::sha256_hex(&[&tasks, &graphs]))
    }

    /// A batch of triplets' F12, F23 and F13 by `afe`, their states encoded once.
    pub fn triplet_features(
        &self,
        afe: &Afe,
        batch: &[Triplet],
        stats: &NodeStats,
        device: &Device,
    ) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
        let [e1, e2, e3] = self.encoded(
            &[
                batch.iter().map(|t| t.s1).collect(),
                batch.iter().map(|t| t.s2).collect(),
                batch.iter().map(|t| t.s3).collect(),
            ],
            stats,
            device,
            |g| afe.encode(g),
        );
        afe.triplet(e1, e2, e3)
    }
}

/// A dataset's learning samples and the scene graphs they need.
pub struct Samples {
    /// The training split's tasks (the action-feature bank is built from their edges).
    pub train_tasks: Vec<Task>,
    /// AFE triplets of the training and validation splits.
    pub triplets: (Vec<Triplet>, Vec<Triplet>),
    /// APN samples of the training and validation splits.
    pub proposals: (Vec<ProposalSample>, Vec<ProposalSample>),
    /// APN samples of the training split towards every later state of each path.
    pub proposals_to_every_state: Vec<ProposalSample>,
    /// CQL's rewarded transitions of the training and validation splits (towards each path's goal).
    pub transitions: (Vec<Transition>, Vec<Transition>),
    /// CQL's transitions of the training split towards every later state of each path.
    pub transitions_to_every_state: Vec<Transition>,
    /// The training path (an index into `train_tasks`) of each of `transitions.0` and of each
    /// of `transitions_to_every_state`, for batches drawn path by path ([`by_path`]).
    pub transition_paths: (Vec<usize>, Vec<usize>),
    /// The Plan Transformer's samples of the training and validation splits (towards each
    /// path's goal).
    pub plan_steps: (Vec<PlanStep>, Vec<PlanStep>),
    /// Its samples of the training split towards every later state of each path.
    pub plan_steps_to_every_state: Vec<PlanStep>,
    /// Every state the samples use.
    pub graphs: Graphs,
    /// Node-feature statistics of the training split's states.
    pub stats: NodeStats,
    /// SHA-256 of what every sample derives from (both splits' tasks and their states'
    /// graphs): validation figures measured from other samples are not these samples' figures.
    pub digest: String,
}

impl Samples {
    /// The samples of `train` and `val` tasks, with their graphs from `kg`.
    pub fn new(kg: &KnowledgeGraph, train: Vec<Task>, val: &[Task]) -> Result<Samples> {
        let graphs = Graphs::load(
            kg,
            train
                .iter()
                .chain(val)
                .flat_map(|t| t.nodes.iter().copied()),
        )?;
        let stats = graphs.training_stats(&train);
        let digest = graphs.digest(&train, val)?;
        // Each transition with the index of the task it comes from.
        let rewarded = |tasks: &[Task], every_goal: bool| -> (Vec<Transition>, Vec<usize>) {
            tasks
                .iter()
                .enumerate()
                .flat_map(|(k, t)| {
                    let path = graphs.rewarded(t, every_goal, &stats);
                    path.into_iter().map(move |transition| (transition, k))
                })
                .unzip()
        };
        let (train_to_goal, paths_to_goal) = rewarded(&train, false);
        let (transitions_to_every_state, paths_to_every_state) = rewarded(&train, true);
        let transitions = (train_to_goal, rewarded(val, false).0);
        let steps = |tasks: &[Task], every_goal: bool| -> Vec<PlanStep> {
            tasks
                .iter()
                .flat_map(|t| plan_steps(t, every_goal, pt::CONTEXT))
                .collect()
        };
        Ok(Samples {
            transitions,
            transitions_to_every_state,
            transition_paths: (paths_to_goal, paths_to_every_state),
            plan_steps: (steps(&train, false), steps(val, false)),
            plan_steps_to_every_state: steps(&train, true),
            triplets: (
                crate::harness::samples::all_triplets(&train),
                crate::harness::samples::all_triplets(val),
            ),
            proposals: (
                crate::harness::samples::all_proposals(&train),
                crate::harness::samples::all_proposals(val),
            ),
            proposals_to_every_state: train
                .iter()
                .flat_map(crate::harness::samples::proposals_to_every_state)
                .collect(),
            train_tasks: train,
            graphs,
            stats,
            digest,
        })
    }
}

/// A model's training samples: those towards every later state of each path (`every_goal`, the
/// default), or towards each path's goal only (the paper's).
pub fn training_set<'s, S>(every_goal: bool, to_every_state: &'s [S], to_goal: &'s [S]) -> &'s [S] {
    if every_goal { to_every_state } else { to_goal }
}

/// Meta-DT's training histories ([`training_set`]'s transitions, each with up to
/// [`metadt::STEPS_BEFORE`] before it).
pub fn metadt_training(samples: &Samples, every_goal: bool) -> Vec<History> {
    histories(
        training_set(
            every_goal,
            &samples.transitions_to_every_state,
            &samples.transitions.0,
        ),
        metadt::STEPS_BEFORE,
    )
}

/// The training path of each of [`metadt_training`]'s histories (one per transition).
pub fn metadt_training_paths(samples: &Samples, every_goal: bool) -> &[usize] {
    let (to_goal, to_every_state) = &samples.transition_paths;
    training_set(every_goal, to_every_state, to_goal)
}

/// The concatenated one-hots of `actions`, one row each.
pub fn one_hots(
    space: &ActionSpace,
    actions: impl Iterator<Item = u32>,
    device: &Device,
) -> Tensor<2> {
    let rows: Vec<f32> = actions.flat_map(|a| one_hot(space, a)).collect();
    let n = rows.len() / PARTS_LEN;
    Tensor::from_data(TensorData::new(rows, [n, PARTS_LEN]), device)
}

fn shuffled(n: usize, rng: &mut SceneRng) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.below(i + 1));
    }
    order
}

/// The generator a training run of `seed` orders its epochs' samples with, its first draws
/// the first epoch's order (so a bench that starts from it sees that epoch's batches).
pub fn epoch_order_rng(seed: u64) -> SceneRng {
    SceneRng::new(seed ^ 0x7EA1)
}

/// An epoch's order of samples whose training paths are `paths` (one per sample): the paths
/// shuffled and taken `per_batch` at a time, and each such bundle's samples shuffled together,
/// so that a batch holds the samples of about `per_batch` paths (a batch cut across two bundles,
/// of up to twice as many).
///
/// Meta-DT's samples read up to ten states each (its window, its contexts and its goal), all on
/// its own path, and a step encodes each distinct state once ([`Graphs::encoded`]): on
/// Dataset-I a batch of 32 shuffled samples reads about 115 distinct states, one from four paths
/// about 30, and its step is 2.6 times as fast. But the transformer learns far slower on such
/// batches (one epoch ended at 3 % validation top-1 against 46.6 %; README, Meta-DT), so
/// `--metadt-paths-per-batch` is off by default.
pub fn by_path(paths: &[usize], per_batch: usize, rng: &mut SceneRng) -> Vec<usize> {
    let mut of_path: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, &path) in paths.iter().enumerate() {
        of_path.entry(path).or_default().push(i);
    }
    let groups: Vec<Vec<usize>> = of_path.into_values().collect();
    let mut order = Vec::with_capacity(paths.len());
    for bundle in shuffled(groups.len(), rng).chunks(per_batch.max(1)) {
        let members: Vec<usize> = bundle
            .iter()
            .flat_map(|&g| groups[g].iter().copied())
            .collect();
        order.extend(shuffled(members.len(), rng).into_iter().map(|k| members[k]));
    }
    order
}

/// `order` rearranged so that samples with the same label come in consecutive pairs (each at an
/// even position), then the samples left without a partner, each sample once.
///
/// The cosine loss pulls the features of equal actions together, but among 800 actions a shard
/// of 16 random triplets holds a pair of equal a12 less than once on average, so the pull would
/// almost never act; paired, every shard has eight.
pub fn paired(order: &[usize], label: impl Fn(usize) -> u32) -> Vec<usize> {
    let mut waiting: HashMap<u32, usize> = HashMap::new();
    let mut pairs = Vec::with_capacity(order.len());
    for &i in order {
        match waiting.remove(&label(i)) {
            Some(j) => pairs.extend([j, i]),
            None => {
                waiting.insert(label(i), i);
            }
        }
    }
    let rank: HashMap<usize, usize> = order.iter().enumerate().map(|(k, &i)| (i, k)).collect();
    let mut single: Vec<usize> = waiting.into_values().collect();
    single.sort_by_key(|i| rank[i]);
    pairs.extend(single);
    pairs
}

/// A fixed, seeded subsample of `items` of at most `n` (all of them, in order, when they are fewer).
pub fn subsample<S: Clone>(items: &[S], n: usize, seed: u64) -> Vec<S> {
    if items.len() <= n {
        return items.to_vec();
    }
    let mut keep = shuffled(items.len(), &mut SceneRng::new(seed ^ 0x5AB5))[..n].to_vec();
    keep.sort_unstable();
    keep.into_iter().map(|i| items[i].clone()).collect()
}

/// Runs `work` on up to `shards` consecutive parts of `items` at once, one thread each, and
/// returns the results in part order.
pub fn in_shards<S: Sync, R: Send>(
    items: &[S],
    shards: usize,
    work: impl Fn(&[S]) -> R + Sync,
) -> Vec<R> {
    let size = items.len().div_ceil(shards.max(1)).max(1);
    if items.len() <= size {
        return vec![work(items)];
    }
    std::thread::scope(|s| {
        let work = &work;
        let handles: Vec<_> = items
            .chunks(size)
            .map(|part| s.spawn(move || work(part)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a training shard panicked"))
            .collect()
    })
}

/// A loss and the terms it is made of (each logged on its own).
pub struct Loss {
    /// What is minimised.
    pub total: Tensor<1>,
    /// Named terms and diagnostics (not necessarily summing to `total`).
    pub terms: Vec<(&'static str, Tensor<1>)>,
}

/// Counts of right answers over a set of samples; the first is the accuracy's.
pub type Tally = Vec<usize>;

/// The AFE tally's entries: all four parts, then each part.
pub const AFE_TALLY: [&str; 5] = ["all", "name", "object", "second", "state"];
/// The APN tally's entries: top-1, top-5, then each part's argmax.
pub const APN_TALLY: [&str; 6] = ["top1", "top5", "name", "object", "second", "state"];

/// The losses and accuracies of both models over the knowledge graph's states.
pub struct Objective<'a> {
    graphs: &'a Graphs,
    stats: &'a NodeStats,
    space: ActionSpace,
    /// The APN's candidates with their parts, looked up once.
    executable: Vec<(u32, [usize; 4])>,
    margin: f32,
    cls_only: bool,
    gamma: f32,
    cql_alpha: f32,
    apn_dropout: f32,
    seed: u64,
}

impl<'a> Objective<'a> {
    /// The objective of `config` over `graphs`, standardised with `stats`.
    pub fn new(graphs: &'a Graphs, stats: &'a NodeStats, config: &TrainConfig) -> Objective<'a> {
        let space = ActionSpace::new();
        let executable = executable_parts(&space);
        Objective {
            graphs,
            stats,
            space,
            executable,
            margin: config.margin,
            cls_only: config.cls_only,
            gamma: config.gamma,
            cql_alpha: config.cql_alpha,
            apn_dropout: config.apn_dropout,
            seed: config.seed,
        }
    }

    /// [`Graphs::encoded`] with the objective's statistics.
    fn encoded<const N: usize>(
        &self,
        lists: &[Vec<i64>; N],
        device: &Device,
        encode: impl Fn(&GraphTensors) -> Tensor<2>,
    ) -> [Tensor<2>; N] {
        self.graphs.encoded(lists, self.stats, device, encode)
    }

    /// The AFE's loss on `batch` and the classifier's logits for each a12.
    pub fn afe(&self, model: &AfeModel, batch: &[Triplet]) -> (Loss, Tensor<2>) {
        let d = &model.devices()[0];
        let (f12, f23, f13) = self
            .graphs
            .triplet_features(&model.afe, batch, self.stats, d);
        // a12 and a23 through the classifier in one pass.
        let n = batch.len();
        let logits = model
            .classifier
            .forward(Tensor::cat(vec![f12.clone(), f23.clone()], 0));
        let logits12 = logits.clone().narrow(0, 0, n);
        let cls = block_cross_entropy(
            logits12.clone(),
            one_hots(&self.space, batch.iter().map(|t| t.a12), d),
        ) + block_cross_entropy(
            logits.narrow(0, n, n),
            one_hots(&self.space, batch.iter().map(|t| t.a23), d),
        );
        let labels: Vec<u32> = batch
            .iter()
            .map(|t| t.a12)
            .chain(batch.iter().map(|t| t.a23))
            .collect();
        let cosine = feature_cosine(
            Tensor::cat(vec![f12.clone(), f23.clone()], 0),
            &labels,
            self.margin,
        );
        let norm = mean_norm(f12.clone()).detach();
        let add = additivity(f12, f23, f13);
        let total = if self.cls_only {
            cls.clone()
        } else {
            cls.clone() + cosine.clone() + add.clone()
        };
        (
            Loss {
                total,
                terms: vec![
                    ("cls", cls),
                    ("cosine", cosine),
                    ("additivity", add),
                    ("feature_norm", norm),
                ],
            },
            logits12,
        )
    }

    /// Per [`AFE_TALLY`] entry, the triplets of `batch` whose a12 the classifier gets right.
    pub fn afe_correct(&self, logits: &[f32], batch: &[Triplet]) -> Tally {
        let mut tally = vec![0; AFE_TALLY.len()];
        for (k, t) in batch.iter().enumerate() {
            let right = right_per_block(
                &logits[k * PARTS_LEN..(k + 1) * PARTS_LEN],
                parts(&self.space, t.a12),
            );
            tally[0] += right.iter().all(|&r| r) as usize;
            for b in 0..4 {
                tally[1 + b] += right[b] as usize;
            }
        }
        tally
    }

    /// The APN's loss on `batch` and its four blocks' probabilities.
    pub fn apn(&self, model: &Apn, batch: &[ProposalSample]) -> (Loss, Tensor<2>) {
        let d = &model.devices()[0];
        let [current, goal] = self.encoded(
            &[
                batch.iter().map(|s| s.current).collect(),
                batch.iter().map(|s| s.goal).collect(),
            ],
            d,
            |g| model.encode(g),
        );
        let dropout = Dropout::new(
            self.apn_dropout,
            self.seed,
            batch
                .iter()
                .flat_map(|s| [s.current, s.goal, s.action as i64]),
        );
        self.imitation(
            model.logits_dropped(current, goal, &dropout),
            batch.iter().map(|s| s.action),
            d,
        )
    }

    /// CQL's loss on `batch` (TD targets from `target`) and the online network's values.
    pub fn cql(
        &self,
        model: &QNetwork,
        target: &QNetwork,
        batch: &[Transition],
    ) -> (Loss, Tensor<2>) {
        let d = &model.devices()[0];
        let goals: Vec<i64> = batch.iter().map(|t| t.goal).collect();
        let [current, goal] = self.encoded(
            &[batch.iter().map(|t| t.current).collect(), goals.clone()],
            d,
            |g| model.encode(g),
        );
        let q = model.q_values(current, goal);
        let t = &target.devices()[0];
        let [next, goal] = self.encoded(&[batch.iter().map(|x| x.next).collect(), goals], t, |g| {
            target.encode(g)
        });
        let next = target.q_values(next, goal);
        let next = next.into_data().try_to_vec::<f32>().expect("f32 values");
        let rewards: Vec<f32> = batch.iter().map(|x| x.reward).collect();
        let done: Vec<bool> = batch.iter().map(|x| x.done).collect();
        let targets = Tensor::<2>::from_data(
            TensorData::new(
                td_targets(&next, &rewards, &done, self.gamma),
                [batch.len(), 4],
            ),
            d,
        );
        let taken = one_hots(&self.space, batch.iter().map(|x| x.action), d);
        let td = td_loss(q.clone(), taken.clone(), targets);
        let conservative = conservative_penalty(q.clone(), taken.clone());
        let data_value = taken_values(q.clone(), taken).sum_dim(1).mean().detach();
        (
            Loss {
                total: td.clone() + conservative.clone().mul_scalar(self.cql_alpha),
                terms: vec![
                    ("td", td),
                    ("conservative", conservative),
                    ("data_value", data_value),
                ],
            },
            q,
        )
    }

    /// TD-MPC2's loss on a batch of segments (TD targets bootstrapped from `target`) and its
    /// policy prior's four blocks' probabilities at each segment's first state.
    pub fn tdmpc2(&self, model: &TdMpc2, target: &TdMpc2, batch: &[Segment]) -> (Loss, Tensor<2>) {
        let d = &model.devices()[0];
        let (n, horizon) = (
            batch.len(),
            batch.iter().map(|s| s.steps.len()).max().unwrap_or(1),
        );
        // A segment shorter than the batch's horizon repeats its last step, masked out.
        let step = |s: &Segment, t: usize| s.steps[t.min(s.steps.len() - 1)];
        let per_step = |f: &dyn Fn(&Transition) -> i64| -> Vec<i64> {
            (0..horizon)
                .flat_map(|t| batch.iter().map(move |s| f(&step(s, t))))
                .collect()
        };
        let reached = per_step(&|x| x.next);
        let goals: Vec<i64> = batch.iter().map(|s| s.steps[0].goal).collect();
        let [first, reached_z, goal] = self.encoded(
            &[
                batch.iter().map(|s| s.steps[0].current).collect(),
                reached.clone(),
                goals.clone(),
            ],
            d,
            |g| model.encode(g),
        );
        // The bootstrap: the target network's two Q-functions (chosen by the batch, so the same
        // seed gives the same pairs) at the state reached, with the target policy's action.
        let t = &target.devices()[0];
        let [target_reached, target_goal] =
            self.encoded(&[reached, goals], t, |g| target.encode(g));
        let target_goal = Tensor::cat(vec![target_goal; horizon], 0);
        let action =
            block_softmax(target.policy_logits(target_reached.clone(), target_goal.clone()));
        let qs = target.q_logits(target_reached, target_goal, action);
        let members = qs.len();
        let i = batch[0].steps[0].current.unsigned_abs() as usize % members;
        let j = (i + 1 + n % members.saturating_sub(1).max(1)) % members;
        let (qi, qj) = (
            target.expected_values(qs[i].clone()),
            target.expected_values(qs[j].clone()),
        );
        let rows = |f: &dyn Fn(usize, &Segment) -> f32| -> Vec<Vec<f32>> {
            (0..horizon)
                .map(|t| {
                    batch
                        .iter()
                        .enumerate()
                        .map(|(k, s)| f(t * n + k, s))
                        .collect()
                })
                .collect()
        };
        let inputs = SegmentInputs {
            first,
            reached: (0..horizon)
                .map(|t| reached_z.clone().narrow(0, t * n, n))
                .collect(),
            goal,
            actions: (0..horizon)
                .map(|t| one_hots(&self.space, batch.iter().map(|s| step(s, t).action), d))
                .collect(),
            rewards: rows(&|r, s| step(s, r / n).reward),
            bootstrap: rows(&|r, s| {
                if step(s, r / n).done {
                    0.0
                } else {
                    self.gamma * qi[r].min(qj[r])
                }
            }),
            mask: rows(&|r, s| ((r / n) < s.steps.len()) as u8 as f32)
                .into_iter()
                .map(|m| Tensor::<2>::from_data(TensorData::new(m, [n, 1]), d))
                .collect(),
        };
        let out = model.segment_loss(inputs);
        (
            Loss {
                total: out.total,
                terms: vec![
                    ("consistency", out.consistency),
                    ("reward", out.reward),
                    ("value", out.value),
                    ("policy", out.policy),
                    ("prior", out.prior),
                ],
            },
            out.first_probabilities,
        )
    }

    /// The Plan Transformer's loss on `batch` and its four blocks' probabilities. Each state the
    /// batch holds is encoded once.
    pub fn pt(&self, model: &PlanTransformer, batch: &[PlanStep]) -> (Loss, Tensor<2>) {
        let d = &model.devices()[0];
        // Slots after a row's current state repeat it: they are never attended to.
        let states: Vec<i64> = batch
            .iter()
            .flat_map(|s| (0..pt::CONTEXT).map(|k| s.states[k.min(s.states.len() - 1)]))
            .collect();
        let [goal, states] =
            self.encoded(&[batch.iter().map(|s| s.goal).collect(), states], d, |g| {
                model.encode(g)
            });
        let width = states.dims()[1];
        let states = states.reshape([batch.len(), pt::CONTEXT, width]);
        let history: Vec<&[u32]> = batch.iter().map(|s| s.actions.as_slice()).collect();
        let lengths: Vec<usize> = batch.iter().map(|s| s.states.len()).collect();
        let logits = model.logits(
            goal,
            states,
            action_slots(&self.space, &history, d),
            &lengths,
        );
        self.imitation(logits, batch.iter().map(|s| s.action), d)
    }

    /// The one-hots of each step's action in `histories`, history by history (the current
    /// step's included), to borrow from.
    fn history_one_hots(&self, batch: &[History]) -> Vec<Vec<Vec<f32>>> {
        batch
            .iter()
            .map(|h| {
                h.steps
                    .iter()
                    .map(|t| one_hot(&self.space, t.action))
                    .collect()
            })
            .collect()
    }

    /// Meta-DT's context model's loss on `batch` (the reward decoder's cross-entropy over the
    /// three classes of each sample's own reward, in the context of the up to
    /// [`metadt::HISTORY`] transitions before it) and the classes' probabilities.
    pub fn metadt_context(&self, model: &ContextModel, batch: &[History]) -> (Loss, Tensor<2>) {
        let d = &model.devices()[0];
        let before =
            |h: &History| h.steps.len().saturating_sub(metadt::HISTORY + 1)..h.steps.len() - 1;
        let [context_states, current, goal] = self.encoded(
            &[
                batch
                    .iter()
                    .flat_map(|h| h.steps[before(h)].iter().map(|t| t.current))
                    .collect(),
                batch.iter().map(|h| h.current().current).collect(),
                batch.iter().map(|h| h.current().goal).collect(),
            ],
            d,
            |g| model.encode(g),
        );
        let hots = self.history_one_hots(batch);
        let mut row = 0;
        let contexts: Vec<Vec<ContextStep>> = batch
            .iter()
            .zip(&hots)
            .map(|(h, hots)| {
                before(h)
                    .map(|k| {
                        row += 1;
                        ContextStep {
                            state_row: row - 1,
                            action: &hots[k],
                            reward: h.steps[k].reward,
                        }
                    })
                    .collect()
            })
            .collect();
        let z = model.context(ContextInputs::new(context_states, &contexts, goal.clone()));
        let logits = model.reward_logits(
            current,
            one_hots(&self.space, batch.iter().map(|h| h.action()), d),
            z,
            goal,
        );
        let classes: Vec<i64> = batch
            .iter()
            .map(|h| reward_class(h.current().reward) as i64)
            .collect();
        let targets = Tensor::<1, Int>::from_data(TensorData::new(classes, [batch.len()]), d)
            .one_hot(metadt::REWARD_CLASSES)
            .float();
        let loss = burn::tensor::loss::cross_entropy_with_logits(logits.clone(), targets);
        (
            Loss {
                total: loss.clone(),
                terms: vec![("reward", loss)],
            },
            burn::tensor::activation::softmax(logits, 1),
        )
    }

    /// How many rows of `p` (the reward decoder's three probabilities each) put the highest on
    /// `batch`'s own reward class.
    pub fn reward_correct(&self, p: &[f32], batch: &[History]) -> Tally {
        let right = p
            .chunks(metadt::REWARD_CLASSES)
            .zip(batch)
            .filter(|(row, h)| {
                let best = (0..row.len()).fold(0, |b, i| if row[i] > row[b] { i } else { b });
                best == reward_class(h.current().reward)
            })
            .count();
        vec![right]
    }

    /// Meta-DT's decision transformer's loss on `batch` (the per-block cross-entropy of each
    /// sample's own action given the goal, the window's returns to go, states, contexts and
    /// actions) and the four blocks' probabilities, its frozen context model inferring the
    /// contexts in the step.
    pub fn metadt(&self, model: &MetaDt, batch: &[History]) -> (Loss, Tensor<2>) {
        let hots = self.history_one_hots(batch);
        let plans = metadt_plans(batch, &hots);
        let contexts = self.metadt_window_contexts(&model.context, batch, &plans);
        self.metadt_logits(model, batch, &plans, contexts)
    }

    /// Each of `batch`'s histories with the context z of every slot of its window, from the
    /// frozen `context` model. A sample's contexts do not depend on the batch it is inferred in,
    /// so they can be inferred once for a whole split (`tal-agent bench metadt-contexts` times
    /// training that way against inferring them in every step).
    pub fn metadt_contexts(&self, context: &ContextModel, batch: &[History]) -> Vec<Contexted> {
        let hots = self.history_one_hots(batch);
        let z = self.metadt_window_contexts(context, batch, &metadt_plans(batch, &hots));
        let per_sample = z.dims()[1] * z.dims()[2];
        let z = z.into_data().try_to_vec::<f32>().expect("f32 contexts");
        batch
            .iter()
            .zip(z.chunks(per_sample))
            .map(|(h, z)| Contexted {
                history: h.clone(),
                contexts: z.to_vec(),
            })
            .collect()
    }

    /// [`Objective::metadt`] over histories whose contexts were inferred before.
    pub fn metadt_given(&self, model: &MetaDt, batch: &[Contexted]) -> (Loss, Tensor<2>) {
        let d = &model.devices()[0];
        let histories: Vec<History> = batch.iter().map(|c| c.history.clone()).collect();
        let hots = self.history_one_hots(&histories);
        let contexts: Vec<f32> = batch
            .iter()
            .flat_map(|c| c.contexts.iter().copied())
            .collect();
        let n = contexts.len();
        let contexts = Tensor::<1>::from_data(TensorData::new(contexts, [n]), d).reshape([
            batch.len(),
            metadt::WINDOW,
            n / (batch.len() * metadt::WINDOW),
        ]);
        self.metadt_logits(
            model,
            &histories,
            &metadt_plans(&histories, &hots),
            contexts,
        )
    }

    /// The contexts [batch, WINDOW, context_dim] of `batch`'s windows ([`metadt_plans`]' rows),
    /// every step's state and the goals encoded by the context model's own encoder.
    fn metadt_window_contexts(
        &self,
        context: &ContextModel,
        batch: &[History],
        plans: &[Vec<metadt::PlanStep>],
    ) -> Tensor<3> {
        let [context_states, context_goal] = self.encoded(
            &[
                batch
                    .iter()
                    .flat_map(|h| h.steps.iter().map(|t| t.current))
                    .collect(),
                batch.iter().map(|h| h.current().goal).collect(),
            ],
            &context.devices()[0],
            |g| context.encode(g),
        );
        metadt::window_contexts(context, context_states, context_goal, plans)
    }

    /// The decision transformer's loss and probabilities on `batch` ([`metadt_plans`]' rows)
    /// with its windows' `contexts`.
    fn metadt_logits(
        &self,
        model: &MetaDt,
        batch: &[History],
        plans: &[Vec<metadt::PlanStep>],
        contexts: Tensor<3>,
    ) -> (Loss, Tensor<2>) {
        let d = &model.devices()[0];
        let [states, goal] = self.encoded(
            &[
                batch
                    .iter()
                    .flat_map(|h| h.steps[metadt_window(h)].iter().map(|t| t.current))
                    .collect(),
                batch.iter().map(|h| h.current().goal).collect(),
            ],
            d,
            |g| model.encode(g),
        );
        let logits = model.windowed_logits(states, goal, contexts, plans);
        self.imitation(logits, batch.iter().map(|h| h.action()), d)
    }

    /// An imitation loss (the APN's, PT's): the per-block cross-entropy of `logits` against the
    /// data's `actions`, and the four blocks' probabilities.
    fn imitation(
        &self,
        logits: Tensor<2>,
        actions: impl Iterator<Item = u32>,
        device: &Device,
    ) -> (Loss, Tensor<2>) {
        let loss = block_cross_entropy(logits.clone(), one_hots(&self.space, actions, device));
        (
            Loss {
                total: loss.clone(),
                terms: vec![("cls", loss)],
            },
            super::parts::block_softmax(logits),
        )
    }

    /// Per [`APN_TALLY`] entry, how many rows of `p` (four blocks of scores each, an action
    /// scored by the sum of its parts') rank the data's action of `batch`'s sample first, in
    /// their top five, and per block: the figures of every action-scoring network.
    pub fn action_correct<S: Labelled>(&self, p: &[f32], batch: &[S]) -> Tally {
        let mut tally = vec![0; APN_TALLY.len()];
        for (k, action) in batch.iter().map(Labelled::action).enumerate() {
            let row = &p[k * PARTS_LEN..(k + 1) * PARTS_LEN];
            let ranked = self.apn_ranked(row, 5);
            tally[0] += (ranked.first() == Some(&action)) as usize;
            tally[1] += ranked.contains(&action) as usize;
            for (b, right) in right_per_block(row, parts(&self.space, action))
                .into_iter()
                .enumerate()
            {
                tally[2 + b] += right as usize;
            }
        }
        tally
    }

    /// The `k` executable actions with the highest scores in one row of APN probabilities,
    /// highest first (ties: lower id first).
    pub fn apn_ranked(&self, row: &[f32], k: usize) -> Vec<u32> {
        let mut scored: Vec<(f32, u32)> = self
            .executable
            .iter()
            .map(|(a, p)| (score(row, *p), *a))
            .collect();
        let k = k.min(scored.len());
        if k == 0 {
            return Vec::new();
        }
        scored.select_nth_unstable_by(k - 1, |x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
        scored.truncate(k);
        scored.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
        scored.into_iter().map(|x| x.1).collect()
    }
}

/// A Meta-DT history with the frozen context model's z for each slot of its window
/// ([`metadt::WINDOW`] × context_dim numbers, slot by slot), inferred before the step that
/// reads it ([`Objective::metadt_given`]).
#[derive(Clone, Debug)]
pub struct Contexted {
    /// The history.
    pub history: History,
    /// The contexts of its window's slots.
    pub contexts: Vec<f32>,
}

impl Labelled for Contexted {
    fn action(&self) -> u32 {
        self.history.action()
    }
}

/// Each of `histories` with its window's contexts from the frozen `context` model, a training
/// batch at a time in `config.shards` threads.
pub fn infer_contexts(
    objective: &Objective,
    context: &ContextModel,
    histories: &[History],
    config: &TrainConfig,
) -> Vec<Contexted> {
    histories
        .chunks(config.batch)
        .flat_map(|b| {
            in_shards(b, config.shards, |part| {
                objective.metadt_contexts(context, part)
            })
        })
        .flatten()
        .collect()
}

/// The steps of a history that its decision-transformer window holds.
fn metadt_window(h: &History) -> std::ops::Range<usize> {
    h.steps.len().saturating_sub(metadt::WINDOW)..h.steps.len()
}

/// Meta-DT's plan rows of `batch`, every step of each history: `state_row` counts the window's
/// steps in batch order (steps before the window are read as context only, row 0) and
/// `context_row` every step in batch order, as [`Objective::metadt_given`] and
/// [`Objective::metadt_contexts`] encode them.
fn metadt_plans<'a>(
    batch: &[History],
    hots: &'a [Vec<Vec<f32>>],
) -> Vec<Vec<metadt::PlanStep<'a>>> {
    let (mut row, mut context_row) = (0, 0);
    batch
        .iter()
        .zip(hots)
        .map(|(h, hots)| {
            let in_window = metadt_window(h);
            (0..h.steps.len())
                .map(|k| {
                    context_row += 1;
                    let state_row = if in_window.contains(&k) {
                        row += 1;
                        row - 1
                    } else {
                        0
                    };
                    metadt::PlanStep {
                        state_row,
                        context_row: context_row - 1,
                        action: &hots[k],
                        reward: h.steps[k].reward,
                        to_go: h.returns[k],
                    }
                })
                .collect()
        })
        .collect()
}

/// The loss, its named terms' values, and the gradients of `model` on `batch`, computed in
/// `shards` parts at once.
pub fn gradients<M: Module + Sync, S: Sync>(
    model: &M,
    batch: &[S],
    shards: usize,
    loss: &(impl Fn(&M, &[S]) -> Loss + Sync),
) -> (f32, Vec<(&'static str, f32)>, GradientsParams) {
    let device = model.devices()[0].clone();
    let parts = in_shards(batch, shards, |part| {
        // Own leaves (same parameter ids), so the parts' graphs are independent.
        let copy = model.clone().fork(&device);
        let weight = part.len() as f32 / batch.len() as f32;
        let l = loss(&copy, part);
        let terms: Vec<(&'static str, f32)> = l
            .terms
            .iter()
            .map(|(n, t)| (*n, t.clone().into_scalar::<f32>() * weight))
            .collect();
        let total = l.total.mul_scalar(weight);
        let value = total.clone().into_scalar::<f32>();
        (
            value,
            terms,
            GradientsParams::from_grads(total.backward(), &copy),
        )
    });
    let mut sum = GradientsAccumulator::new();
    let mut total = 0.0;
    let mut terms: Vec<(&'static str, f32)> = Vec::new();
    for (value, t, grads) in parts {
        total += value;
        add_terms(&mut terms, &t);
        sum.accumulate(model, grads);
    }
    (total, terms, sum.grads())
}

/// Adds `more` to `sum` term by term (an empty `sum` takes `more`'s names).
fn add_terms(sum: &mut Vec<(&'static str, f32)>, more: &[(&'static str, f32)]) {
    if sum.is_empty() {
        sum.extend(more.iter().map(|t| (t.0, 0.0)));
    }
    sum.iter_mut().zip(more).for_each(|(a, x)| a.1 += x.1);
}

/// Adds `more` to `sum` entry by entry (an empty `sum` takes `more`'s length).
pub fn add_tally(sum: &mut Tally, more: Tally) {
    sum.resize(more.len(), 0);
    sum.iter_mut().zip(more).for_each(|(a, x)| *a += x);
}

/// The mean loss and the tally of a model without autodiff over `samples`.
pub fn measure<M: Module + Sync, S: Sync>(
    model: &M,
    samples: &[S],
    config: &TrainConfig,
    loss: &(impl Fn(&M, &[S]) -> (Loss, Tensor<2>) + Sync),
    correct: &(impl Fn(&[f32], &[S]) -> Tally + Sync),
) -> Result<(f32, Tally)> {
    let mut total = 0.0;
    let mut tally: Tally = Vec::new();
    for batch in samples.chunks(config.batch.max(64) * config.shards.max(1)) {
        for r in in_shards(batch, config.shards, |part| -> Result<(f32, Tally)> {
            let (l, out) = loss(model, part);
            let out = out
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| anyhow!("{e:?}"))?;
            Ok((
                l.total.into_scalar::<f32>() * part.len() as f32,
                correct(&out, part),
            ))
        }) {
            let (l, t) = r?;
            total += l;
            add_tally(&mut tally, t);
        }
    }
    Ok((total / samples.len().max(1) as f32, tally))
}

struct Run<'a> {
    config: &'a TrainConfig,
    stats: &'a NodeStats,
    dir: PathBuf,
}

/// A model's loss on a batch: the loss (with its named terms) and the outputs it was computed from.
type LossFn<'f, M, S> = dyn Fn(&M, &[S]) -> (Loss, Tensor<2>) + Sync + 'f;

/// What runs after each step, with the model and the steps taken so far.
type StepHook<'f, M> = dyn Fn(&M, usize) + 'f;

/// One model's training: its samples, its loss and tally, and the figure its checkpoint is
/// chosen by (measured on the validation subsample after every epoch).
struct Fit<'f, M, S> {
    epochs: usize,
    train: &'f [S],
    val: &'f [S],
    loss: &'f LossFn<'f, M, S>,
    correct: &'f (dyn Fn(&[f32], &[S]) -> Tally + Sync),
    selection: &'f dyn Fn(&M, f32) -> Result<f32>,
    /// How an epoch's samples are ordered into batches.
    order: Order<'f, S>,
    /// Called with the model and the number of steps taken after each step (CQL's target copy).
    after_step: Option<&'f StepHook<'f, M>>,
}

/// How [`Run::fit`] orders an epoch's samples before cutting them into batches.
enum Order<'f, S> {
    /// A seeded shuffle.
    Shuffled,
    /// Shuffled, then samples with the same label side by side (see [`paired`]).
    Paired(&'f dyn Fn(&S) -> u32),
    /// Each sample's training path given, the samples of `per_batch` paths at a time together
    /// (see [`by_path`]).
    ByPath {
        paths: &'f [usize],
        per_batch: usize,
    },
}

impl<'f, M, S> Fit<'f, M, S> {
    /// A model chosen by its tally's first figure (top-1), with no pairing and no step hook.
    fn by_top1(
        epochs: usize,
        train: &'f [S],
        val: &'f [S],
        loss: &'f LossFn<'f, M, S>,
        correct: &'f (dyn Fn(&[f32], &[S]) -> Tally + Sync),
    ) -> Fit<'f, M, S> {
        Fit {
            epochs,
            train,
            val,
            loss,
            correct,
            selection: &|_, top1| Ok(top1),
            order: Order::Shuffled,
            after_step: None,
        }
    }
}

impl Run<'_> {
    /// The shared epoch loop: train, measure the validation subsample, keep the best weights.
    fn fit<M: Checkpointed + Sync, S: Clone + Sync>(
        &self,
        mut model: M,
        fit: Fit<'_, M, S>,
        mut progress: impl FnMut(&str, usize, usize),
    ) -> Result<Vec<Epoch>> {
        let name = M::NAME;
        anyhow::ensure!(
            !fit.train.is_empty() && !fit.val.is_empty(),
            "{name}: the training and validation splits must both have samples"
        );
        let val = subsample(fit.val, self.config.val_subsample.max(1), self.config.seed);
        let mut optim = AdamWConfig::new()
            .with_weight_decay(self.config.weight_decay)
            .init();
        let mut rng = epoch_order_rng(self.config.seed);
        let steps_per_epoch = fit.train.len().div_ceil(self.config.batch);
        let total_steps = (steps_per_epoch * fit.epochs).max(1);
        let mut step = 0usize;
        let mut history: Vec<Epoch> = Vec::new();
        let loss_only = |m: &M, b: &[S]| (fit.loss)(m, b).0;
        for epoch in 1..=fit.epochs {
            let started = Instant::now();
            let order = match fit.order {
                Order::Shuffled => shuffled(fit.train.len(), &mut rng),
                Order::Paired(label) => paired(&shuffled(fit.train.len(), &mut rng), |i| {
                    label(&fit.train[i])
                }),
                Order::ByPath { paths, per_batch } => by_path(paths, per_batch, &mut rng),
            };
            let (mut total, mut terms, mut steps, mut done) = (0.0, Vec::new(), 0, 0);
            for chunk in order.chunks(self.config.batch) {
                let batch: Vec<S> = chunk.iter().map(|&i| fit.train[i].clone()).collect();
                let (l, t, grads) = gradients(&model, &batch, self.config.shards, &loss_only);
                model = optim.step(
                    learning_rate(self.config.lr, step, total_steps),
                    model,
                    grads,
                );
                step += 1;
                if let Some(after_step) = fit.after_step {
                    after_step(&model, step);
                }
                total += l;
                add_terms(&mut terms, &t);
                steps += 1;
                done += batch.len();
                progress(name, epoch, done);
            }
            let eval = model.valid();
            let (val_loss, tally) = measure(&eval, &val, self.config, &fit.loss, &fit.correct)?;
            let val_accuracy = tally.first().copied().unwrap_or(0) as f32 / val.len() as f32;
            let selection = (fit.selection)(&eval, val_accuracy)?;
            let record = Epoch {
                epoch,
                train_loss: total / steps.max(1) as f32,
                terms: terms
                    .iter()
                    .map(|(n, v)| (n.to_string(), v / steps.max(1) as f32))
                    .collect(),
                val_loss,
                val_accuracy,
                selection,
                secs: started.elapsed().as_secs_f64(),
            };
            tracing::info!(model = name, ?record, "epoch");
            let best = history
                .iter()
                .map(|h| h.selection)
                .fold(record.selection, f32::max);
            let keep = replaces_checkpoint(record.selection, best, val.len());
            history.push(record);
            if keep {
                let e = &history[epoch - 1];
                checkpoint::save(
                    &self.dir,
                    &eval,
                    epoch,
                    e.selection,
                    self.config,
                    self.stats,
                )?;
            }
            self.save_history(name, &history)?;
        }
        Ok(history)
    }

    fn save_history(&self, name: &str, history: &[Epoch]) -> Result<()> {
        let mut csv = Vec::new();
        let terms: Vec<&str> = history
            .first()
            .map(|e| e.terms.iter().map(|t| t.0.as_str()).collect())
            .unwrap_or_default();
        writeln!(
            csv,
            "epoch,train_loss,{},val_loss,val_accuracy,selection,secs",
            terms.join(",")
        )?;
        for e in history {
            let values: Vec<String> = e.terms.iter().map(|t| t.1.to_string()).collect();
            writeln!(
                csv,
                "{},{},{},{},{},{},{:.2}",
                e.epoch,
                e.train_loss,
                values.join(","),
                e.val_loss,
                e.val_accuracy,
                e.selection,
                e.secs
            )?;
        }
        write_atomic(&self.dir.join(format!("{name}_history.csv")), &csv)?;
        let selection = match name {
            "afe" => "CAG recall@10",
            "metadt_context" => "reward accuracy",
            _ => "top-1",
        };
        crate::harness::plot::curves(
            &self.dir.join(format!("{name}_history.svg")),
            &format!("{name}: losses and validation figures"),
            selection,
            history,
        )
    }
}

/// A target network (CQL's, TD-MPC2's): a copy of the online network without autodiff,
/// renewed every `every` steps, that the TD targets are computed with.
struct Target<M> {
    network: RwLock<M>,
    every: usize,
}

impl<M: Module> Target<M> {
    fn of(online: &M, every: usize) -> Target<M> {
        Target {
            network: RwLock::new(online.valid()),
            every,
        }
    }

    /// Copies `online` when `steps` (the steps taken so far) is a multiple of the interval.
    fn renew(&self, online: &M, steps: usize) {
        if steps.is_multiple_of(self.every) {
            *self.network.write().expect("the target network's lock") = online.valid();
        }
    }

    fn get(&self) -> std::sync::RwLockReadGuard<'_, M> {
        self.network.read().expect("the target network's lock")
    }
}

/// Whether an epoch whose selection figure (a fraction of `n` validation samples) is `figure`
/// replaces the checkpoint, `best` being the best figure of the epochs so far, this one
/// included: when it is within one standard error, √(best (1 − best) / n), of the best. A
/// later epoch is trained longer, and a difference below the subsample's noise does not say
/// that the earlier one is better (with 2000 samples and a figure near 0.77 that is 0.9 points).
pub fn replaces_checkpoint(figure: f32, best: f32, n: usize) -> bool {
    let p = best.clamp(0.0, 1.0) as f64;
    let standard_error = (p * (1.0 - p) / n.max(1) as f64).sqrt();
    figure as f64 >= best as f64 - standard_error
}

/// The learning rate of step `step` of `total`: `lr` falling along half a cosine to `lr / 10`.
pub fn learning_rate(lr: f64, step: usize, total: usize) -> f64 {
    let progress = step as f64 / total.max(1) as f64;
    lr * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos()))
}

/// What to train.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Which {
    /// The AFE and its classifier.
    Afe,
    /// The APN.
    Apn,
    /// Both the AFE and the APN (TAL's networks).
    All,
    /// The CQL baseline's Q-network (not part of `all`).
    Cql,
    /// The Plan Transformer baseline (not part of `all`).
    Pt,
    /// The TD-MPC2 baseline (not part of `all`).
    Tdmpc2,
    /// The Meta-DT baseline: its context model, then its decision transformer (not part of `all`).
    Metadt,
    /// Meta-DT's decision transformer alone, over the context model already in the folder (to
    /// change the transformer without training the world model again).
    MetadtTransformer,
}

/// The training device: burn's CPU backend with autodiff, seeded.
pub fn training_device(seed: u64) -> Device {
    let device = Device::flex().autodiff();
    device.seed(seed);
    device
}

/// Trains the chosen models on `samples` into `dir`; returns each one's epochs.
pub fn train(
    which: Which,
    samples: &Samples,
    config: &TrainConfig,
    dir: &Path,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<Vec<(String, Vec<Epoch>)>> {
    anyhow::ensure!(
        config.afe_epochs > 0
            && config.apn_epochs > 0
            && config.cql_epochs > 0
            && config.pt_epochs > 0
            && config.tdmpc2_epochs > 0
            && config.metadt_context_epochs > 0
            && config.metadt_epochs > 0
            && config.target_update > 0
            && config.batch > 1
            && config.shards > 0,
        "epochs, shards and the target update interval must be at least 1, batch at least 2"
    );
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let device = training_device(config.seed);
    let objective = Objective::new(&samples.graphs, &samples.stats, config);
    let run = Run {
        config,
        stats: &samples.stats,
        dir: dir.to_path_buf(),
    };
    let mut out = Vec::new();
    // Each model is initialised from its own seeding, so training one alone gives the same
    // weights as training both.
    if matches!(which, Which::Afe | Which::All) {
        device.seed(config.seed);
        let model = AfeModel::new(&config.model, &device);
        let recall_samples = subsample(
            &samples.proposals.1,
            config.val_subsample.max(1),
            config.seed,
        );
        let selection = |m: &AfeModel, _: f32| -> Result<f32> {
            let bank = training_bank(&m.afe, samples, &samples.stats, config);
            let recall = cag_recall(
                &m.afe,
                &cags(&bank, &[BankReading::default()])?,
                samples,
                &samples.stats,
                &recall_samples,
                &[10],
                config,
            )?;
            Ok(recall[0][0])
        };
        let fit = Fit {
            epochs: config.afe_epochs,
            train: &samples.triplets.0,
            val: &samples.triplets.1,
            loss: &|m, b| objective.afe(m, b),
            correct: &|o, b| objective.afe_correct(o, b),
            selection: &selection,
            order: if config.cls_only {
                Order::Shuffled
            } else {
                Order::Paired(&|t: &Triplet| t.a12)
            },
            after_step: None,
        };
        out.push(("afe".to_string(), run.fit(model, fit, &mut progress)?));
    }
    if matches!(which, Which::Apn | Which::All) {
        device.seed(config.seed ^ 0xA9_17);
        let model = Apn::new(&config.model, &device);
        let loss = |m: &Apn, b: &[ProposalSample]| objective.apn(m, b);
        let correct = |o: &[f32], b: &[ProposalSample]| objective.action_correct(o, b);
        let mut train = training_set(
            config.every_goal,
            &samples.proposals_to_every_state,
            &samples.proposals.0,
        )
        .to_vec();
        if config.stitch > 0 {
            let stitched = stitched_proposals(&samples.train_tasks, config.stitch, config.seed);
            tracing::info!(
                paths = train.len(),
                stitched = stitched.len(),
                up_to = config.stitch,
                "APN samples: the paths' own and those stitched from the training split"
            );
            train.extend(stitched);
        }
        let fit = Fit::by_top1(
            config.apn_epochs,
            &train,
            &samples.proposals.1,
            &loss,
            &correct,
        );
        out.push(("apn".to_string(), run.fit(model, fit, &mut progress)?));
    }
    if which == Which::Cql {
        device.seed(config.seed ^ 0xC_0_1);
        let model = QNetwork::new(&config.model, &device);
        let target = Target::of(&model, config.target_update);
        let copy_target = |m: &QNetwork, step: usize| target.renew(m, step);
        let loss = |m: &QNetwork, b: &[Transition]| objective.cql(m, &target.get(), b);
        let correct = |o: &[f32], b: &[Transition]| objective.action_correct(o, b);
        let fit = Fit {
            after_step: Some(&copy_target),
            ..Fit::by_top1(
                config.cql_epochs,
                training_set(
                    config.every_goal,
                    &samples.transitions_to_every_state,
                    &samples.transitions.0,
                ),
                &samples.transitions.1,
                &loss,
                &correct,
            )
        };
        out.push(("cql".to_string(), run.fit(model, fit, &mut progress)?));
    }
    if which == Which::Pt {
        device.seed(config.seed ^ 0x97_7F);
        let model = PlanTransformer::new(&config.model, &device);
        let loss = |m: &PlanTransformer, b: &[PlanStep]| objective.pt(m, b);
        let correct = |o: &[f32], b: &[PlanStep]| objective.action_correct(o, b);
        let fit = Fit::by_top1(
            config.pt_epochs,
            training_set(
                config.every_goal,
                &samples.plan_steps_to_every_state,
                &samples.plan_steps.0,
            ),
            &samples.plan_steps.1,
            &loss,
            &correct,
        );
        out.push(("pt".to_string(), run.fit(model, fit, &mut progress)?));
    }
    if which == Which::Tdmpc2 {
        device.seed(config.seed ^ 0x7D_3C2);
        let model = TdMpc2::new(&config.model, &device);
        let target = Target::of(&model, config.target_update);
        let copy_target = |m: &TdMpc2, step: usize| target.renew(m, step);
        let loss = |m: &TdMpc2, b: &[Segment]| objective.tdmpc2(m, &target.get(), b);
        let correct = |o: &[f32], b: &[Segment]| objective.action_correct(o, b);
        let train = segments(
            training_set(
                config.every_goal,
                &samples.transitions_to_every_state,
                &samples.transitions.0,
            ),
            TDMPC2_HORIZON,
        );
        let val = segments(&samples.transitions.1, TDMPC2_HORIZON);
        let fit = Fit {
            after_step: Some(&copy_target),
            ..Fit::by_top1(config.tdmpc2_epochs, &train, &val, &loss, &correct)
        };
        out.push(("tdmpc2".to_string(), run.fit(model, fit, &mut progress)?));
    }
    if matches!(which, Which::Metadt | Which::MetadtTransformer) {
        let train = metadt_training(samples, config.every_goal);
        let val = histories(&samples.transitions.1, metadt::STEPS_BEFORE);
        let order = || match config.metadt_paths_per_batch {
            0 => Order::Shuffled,
            per_batch => Order::ByPath {
                paths: metadt_training_paths(samples, config.every_goal),
                per_batch,
            },
        };
        if which == Which::Metadt {
            device.seed(config.seed ^ 0xD7_C0);
            let context = ContextModel::new(&config.model, &device);
            let loss = |m: &ContextModel, b: &[History]| objective.metadt_context(m, b);
            let correct = |o: &[f32], b: &[History]| objective.reward_correct(o, b);
            let fit = Fit {
                order: order(),
                ..Fit::by_top1(config.metadt_context_epochs, &train, &val, &loss, &correct)
            };
            out.push((
                ContextModel::NAME.to_string(),
                run.fit(context, fit, &mut progress)?,
            ));
        }
        anyhow::ensure!(
            checkpoint::exists::<ContextModel>(dir),
            "{}: no Meta-DT context model to train the transformer over; train both with `--model metadt`",
            dir.display()
        );
        // The kept epoch's context model, frozen under the transformer.
        let (context, _) = checkpoint::load::<ContextModel>(dir, &device)?;
        device.seed(config.seed ^ 0xD7_D7);
        let highest = train
            .iter()
            .flat_map(|h| &h.returns)
            .fold(0.0f32, |a, &r| a.max(r));
        let model = MetaDt::new(&config.model, context, highest / COMPLETION_REWARD, &device);
        // The frozen context model infers each step's contexts in the step: inferring them once
        // for the whole split before the epochs measured no faster per step (`tal-agent bench
        // metadt-contexts`), and the inference itself costs about a tenth of an epoch.
        let loss = |m: &MetaDt, b: &[History]| objective.metadt(m, b);
        let correct = |o: &[f32], b: &[History]| objective.action_correct(o, b);
        let fit = Fit {
            order: order(),
            ..Fit::by_top1(config.metadt_epochs, &train, &val, &loss, &correct)
        };
        out.push(("metadt".to_string(), run.fit(model, fit, &mut progress)?));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_encoded_once_for_several_lists_are_each_lists_own_encodings() {
        use crate::models::encoder::test_support::{houses, small};
        let device = Device::flex();
        device.seed(6);
        let (graphs, stats) = houses(4);
        let encoder = crate::models::encoder::StateEncoder::new(&small(), &device);
        // Lists that share states and repeat one.
        let lists = [vec![0, 1, 1], vec![2, 0], vec![3]];
        let encodes = std::cell::Cell::new(0);
        let encoded = graphs.encoded(&lists, &stats, &device, |g| {
            encodes.set(encodes.get() + 1);
            assert_eq!(g.graphs, 4, "each distinct state once");
            encoder.forward(g)
        });
        assert_eq!(encodes.get(), 1, "one pass of the encoder");
        for (list, rows) in lists.iter().zip(encoded) {
            let own = encoder.forward(&graphs.batch(list.iter().copied(), &stats, &device));
            assert_eq!(rows.dims(), own.dims());
            assert!((rows - own).abs().max().into_scalar::<f32>() < 1e-5);
        }
    }

    #[test]
    fn meta_dt_contexts_inferred_once_give_the_loss_of_contexts_inferred_in_the_step() {
        use crate::harness::samples::{PROGRESS_REWARD, histories};
        use crate::models::encoder::test_support::{houses, small};
        let device = Device::flex();
        device.seed(8);
        // One path of eight actions through nine houses, so that windows start after the path's
        // start and contexts reach before the window.
        let (graphs, stats) = houses(9);
        let objective = Objective::new(&graphs, &stats, &TrainConfig::default());
        let executable = ActionSpace::new().executable().to_vec();
        let path: Vec<Transition> = (0..8)
            .map(|k| Transition {
                current: k,
                action: executable[7 * k as usize + 3],
                next: k + 1,
                goal: 8,
                reward: if k == 7 {
                    COMPLETION_REWARD
                } else {
                    PROGRESS_REWARD * (k % 2) as f32
                },
                done: k == 7,
            })
            .collect();
        let samples = histories(&path, metadt::STEPS_BEFORE);
        let dt = MetaDt::new(&small(), ContextModel::new(&small(), &device), 1.0, &device);
        let together = objective.metadt_contexts(&dt.context, &samples);
        let alone: Vec<Contexted> = samples
            .iter()
            .flat_map(|h| objective.metadt_contexts(&dt.context, std::slice::from_ref(h)))
            .collect();
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
        for (t, a) in together.iter().zip(&alone) {
            assert_eq!(t.history, a.history);
            assert!(
                close(&t.contexts, &a.contexts),
                "a sample's contexts are its own"
            );
        }
        // The last sample's window slots have different pasts, so different contexts.
        let last = &together[7].contexts;
        let c = last.len() / metadt::WINDOW;
        assert!(!close(&last[..c], &last[c * (metadt::WINDOW - 1)..]));
        let loss = |l: Loss| l.total.into_scalar::<f32>();
        let live = loss(objective.metadt(&dt, &samples[2..]).0);
        let given = loss(objective.metadt_given(&dt, &alone[2..]).0);
        assert!((live - given).abs() < 1e-5, "{live} against {given}");
    }

    #[test]
    fn a_later_epoch_within_the_noise_of_the_best_replaces_the_checkpoint() {
        // (figure, best, samples, replaces, why); near 0.77 on 2000 samples one standard error
        // is 0.0094.
        let cases = [
            (0.770, 0.772, 2000, true, "0.2 points below the best"),
            (0.772, 0.772, 2000, true, "the best itself"),
            (0.760, 0.772, 2000, false, "1.2 points below"),
            (0.760, 0.772, 500, true, "noisier on fewer samples"),
            (0.5, 1.0, 2000, false, "a perfect best has no noise"),
            (0.0, 0.0, 10, true, "the first epoch of a bad model"),
        ];
        for (figure, best, n, replaces, why) in cases {
            assert_eq!(replaces_checkpoint(figure, best, n), replaces, "{why}");
        }
    }

    #[test]
    fn paired_orders_put_equal_labels_side_by_side_and_keep_every_sample_once() {
        let labels = [5u32, 7, 5, 9, 7, 5, 1, 9];
        let order = [3, 0, 6, 1, 2, 7, 4, 5];
        let p = paired(&order, |i| labels[i]);
        assert_eq!(
            p,
            vec![0, 2, 3, 7, 1, 4, 6, 5],
            "pairs in the order they complete, then the singles in order"
        );
        let mut sorted = p.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..8).collect::<Vec<_>>());
        for pair in p[..6].chunks(2) {
            assert_eq!(labels[pair[0]], labels[pair[1]]);
        }
    }

    #[test]
    fn orders_by_path_keep_each_bundles_samples_together_and_every_sample_once() {
        // Paths of sizes 3, 2, 4, 1 and 5, interleaved as no dataset lays them out.
        let paths = [0, 1, 2, 0, 3, 2, 4, 1, 2, 4, 4, 0, 2, 4, 4];
        for per_batch in [1, 2, 3] {
            let order = by_path(&paths, per_batch, &mut SceneRng::new(7));
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..paths.len()).collect::<Vec<_>>());
            // The paths in the order they first appear, taken per_batch at a time: each such
            // bundle's samples fill one block of consecutive positions.
            let mut appearing: Vec<usize> = Vec::new();
            for &i in &order {
                if !appearing.contains(&paths[i]) {
                    appearing.push(paths[i]);
                }
            }
            for bundle in appearing.chunks(per_batch) {
                let at: Vec<usize> = (0..order.len())
                    .filter(|&k| bundle.contains(&paths[order[k]]))
                    .collect();
                assert_eq!(
                    at.last().unwrap() - at[0] + 1,
                    at.len(),
                    "paths {bundle:?} in one block with {per_batch} per batch: {order:?}"
                );
            }
            assert_eq!(order, by_path(&paths, per_batch, &mut SceneRng::new(7)));
        }
        assert_ne!(
            by_path(&paths, 2, &mut SceneRng::new(7)),
            by_path(&paths, 2, &mut SceneRng::new(8)),
            "the seed shuffles the paths and the samples within"
        );
    }

    #[test]
    fn the_learning_rate_falls_along_a_cosine_to_a_tenth() {
        assert!((learning_rate(1e-3, 0, 100) - 1e-3).abs() < 1e-12);
        assert!((learning_rate(1e-3, 50, 100) - 0.55e-3).abs() < 1e-9);
        assert!((learning_rate(1e-3, 100, 100) - 1e-4).abs() < 1e-12);
    }

    #[test]
    fn a_subsample_is_fixed_by_its_seed_and_keeps_the_order() {
        let items: Vec<u32> = (0..100).collect();
        let a = subsample(&items, 10, 3);
        assert_eq!(a, subsample(&items, 10, 3));
        assert_ne!(a, subsample(&items, 10, 4));
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(subsample(&items[..5], 10, 3), items[..5].to_vec());
    }
}
