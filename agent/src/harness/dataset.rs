//! Datasets of tasks sampled from the knowledge graph (paper §IV-A): a task is a path of the
//! graph; its first node is the task's start, its last the goal, its actions a solution plan.
//!
//! - Dataset-I: `per_length` paths for each length, split 6:2:2 per length.
//! - Dataset-II: `train_per_length` paths for each short length (train), and `eval_per_length`
//!   paths each for validation and test for each long length.
//!
//! The knowledge graph is a tree (every node is reached once, from the node its round was at),
//! so a path is fixed by its goal node and its length. Paths are chosen in preference order:
//! goal nodes not used by any other task and paths that neither contain nor are contained in a
//! chosen one; then containment allowed; then goal nodes shared with tasks of other lengths.
//! Each task appears once, and a length that cannot supply enough distinct paths says so.
//! A path whose goal check already holds at its start (its actions changed nothing the check
//! compares, e.g. a push that left the object within its threshold) is not a task and is passed
//! over ([`goal_unmet_at_start`]).
//!
//! Paths start anywhere in the graph by default; `from_root` keeps only paths from the initial
//! node (see the README for why that cannot give the paper's sizes).

use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::{BufRead, Write};
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use tal_vocab::rng::SceneRng;

use crate::harness::files::write_atomic;
use crate::harness::kg::{Edge, KnowledgeGraph};
use crate::harness::run_dir::RunDir;

/// One task: a path of the knowledge graph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Unique within the dataset: `I-test-3-0007` (dataset, split, length, index).
    pub id: String,
    /// Actions in the plan.
    pub length: usize,
    /// The start node (restore its snapshot to begin).
    pub start_node: i64,
    /// The goal node.
    pub goal_node: i64,
    /// Every node on the path, start to goal (length + 1 of them).
    pub nodes: Vec<i64>,
    /// The plan's action ids.
    pub action_ids: Vec<u32>,
    /// The plan's action texts.
    pub actions: Vec<String>,
}

/// The splits of a dataset.
pub const SPLITS: [&str; 3] = ["train", "val", "test"];

/// How a dataset is sampled.
#[derive(Clone, Debug)]
pub struct DatasetSpec {
    /// Name (the folder under `RUN_DIR/datasets`).
    pub name: String,
    /// For each split, the number of tasks wanted per length.
    pub wanted: BTreeMap<&'static str, BTreeMap<usize, usize>>,
    /// Seeds the sampling.
    pub seed: u64,
    /// Only paths that start at the initial node.
    pub from_root: bool,
}

impl DatasetSpec {
    /// Dataset-I: `per_length` tasks for each length in `lengths`, split 6:2:2.
    pub fn one(
        per_length: usize,
        lengths: std::ops::RangeInclusive<usize>,
        seed: u64,
        from_root: bool,
    ) -> DatasetSpec {
        let val = per_length / 5;
        let test = per_length / 5;
        let train = per_length - val - test;
        let per = |n: usize| lengths.clone().map(|l| (l, n)).collect::<BTreeMap<_, _>>();
        let wanted = BTreeMap::from([
            ("train", per(train)),
            ("val", per(val)),
            ("test", per(test)),
        ]);
        DatasetSpec {
            name: "I".into(),
            wanted,
            seed,
            from_root,
        }
    }

    /// Dataset-II: `train` tasks per short length; `eval` each for validation and test per long length.
    pub fn two(
        train: usize,
        short: std::ops::RangeInclusive<usize>,
        eval: usize,
        long: std::ops::RangeInclusive<usize>,
        seed: u64,
        from_root: bool,
    ) -> DatasetSpec {
        let per = |lengths: &std::ops::RangeInclusive<usize>, n: usize| {
            lengths.clone().map(|l| (l, n)).collect::<BTreeMap<_, _>>()
        };
        let wanted = BTreeMap::from([
            ("train", per(&short, train)),
            ("val", per(&long, eval)),
            ("test", per(&long, eval)),
        ]);
        DatasetSpec {
            name: "II".into(),
            wanted,
            seed,
            from_root,
        }
    }
}

/// What sampling produced: the tasks per split, and the lengths that fell short.
pub struct Dataset {
    /// Tasks per split.
    pub splits: BTreeMap<&'static str, Vec<Task>>,
    /// Lengths with fewer distinct paths than asked: (length, asked over all splits, found).
    pub short: Vec<(usize, usize, usize)>,
    /// Paths passed over because the goal check already held at their start.
    pub not_tasks: usize,
}

/// The knowledge graph's tree: each node's parent edge and depth.
pub struct Tree {
    parent: Vec<Option<Edge>>,
    depth: Vec<usize>,
}

impl Tree {
    /// Builds it from the edges (each node but 0 is reached by exactly one edge).
    pub fn new(nodes: usize, edges: &[Edge]) -> Result<Tree> {
        let mut parent: Vec<Option<Edge>> = vec![None; nodes];
        for e in edges {
            let to = e.to as usize;
            if to >= nodes || e.from >= e.to || parent[to].is_some() {
                bail!(
                    "the knowledge graph is not a tree of nodes 0..{nodes} (edge {} -> {})",
                    e.from,
                    e.to
                );
            }
            parent[to] = Some(e.clone());
        }
        let mut depth = vec![0; nodes];
        for n in 1..nodes {
            let p = parent[n]
                .as_ref()
                .with_context(|| format!("node {n} has no incoming edge"))?;
            depth[n] = depth[p.from as usize] + 1;
        }
        Ok(Tree { parent, depth })
    }

    /// The deepest node's depth.
    pub fn max_depth(&self) -> usize {
        self.depth.iter().copied().max().unwrap_or(0)
    }

    /// Whether a path of `length` edges ends at `goal` (with `from_root`, one from node 0).
    pub fn ends_path(&self, goal: i64, length: usize, from_root: bool) -> bool {
        let depth = self.depth[goal as usize];
        if from_root {
            depth == length
        } else {
            depth >= length
        }
    }

    /// The path of `length` edges that ends at `goal`, if it is deep enough (and, with
    /// `from_root`, starts at node 0).
    pub fn path(
        &self,
        goal: i64,
        length: usize,
        from_root: bool,
    ) -> Option<(Vec<i64>, Vec<&Edge>)> {
        if !self.ends_path(goal, length, from_root) {
            return None;
        }
        let mut nodes = vec![goal];
        let mut edges = Vec::with_capacity(length);
        let mut at = goal;
        for _ in 0..length {
            let e = self.parent[at as usize].as_ref()?;
            edges.push(e);
            at = e.from;
            nodes.push(at);
        }
        nodes.reverse();
        edges.reverse();
        Some((nodes, edges))
    }
}

/// Samples a dataset from the tree.
pub fn sample(
    tree: &Tree,
    spec: &DatasetSpec,
    is_task: &dyn Fn(&[i64]) -> Result<bool>,
) -> Result<Dataset> {
    let lengths: std::collections::BTreeSet<usize> = spec
        .wanted
        .values()
        .flat_map(|m| m.keys().copied())
        .collect();
    let nodes = tree.depth.len() as i64;
    let mut rng = SceneRng::new(SceneRng::new(spec.seed ^ 0x0DA7_A5E7).next_u64());
    let mut used_goals: HashSet<i64> = HashSet::new();
    // For containment: the chosen paths through each node, as (path index, position).
    let mut through: HashMap<i64, Vec<(usize, usize)>> = HashMap::new();
    let mut chosen_paths: Vec<Vec<i64>> = Vec::new();
    let mut by_length: BTreeMap<usize, Vec<Vec<i64>>> = BTreeMap::new();
    let mut short = Vec::new();
    let mut not_tasks = 0;
    // Longest first: long paths are the scarce ones, and the ones that contain others.
    for &length in lengths.iter().rev() {
        let asked: usize = spec.wanted.values().filter_map(|m| m.get(&length)).sum();
        let mut candidates: Vec<i64> = (0..nodes)
            .filter(|&n| tree.ends_path(n, length, spec.from_root))
            .collect();
        if candidates.is_empty() {
            bail!(
                "the knowledge graph has no path of length {length} (its deepest node is {} actions from the initial one{}); ask for shorter lengths or explore more",
                tree.max_depth(),
                if spec.from_root {
                    ", and paths must start there"
                } else {
                    ""
                }
            );
        }
        for i in (1..candidates.len()).rev() {
            candidates.swap(i, rng.below(i + 1));
        }
        let mut picked: Vec<Vec<i64>> = Vec::new();
        let mut taken: HashSet<i64> = HashSet::new();
        for pass in 0..3 {
            for &goal in &candidates {
                if picked.len() == asked {
                    break;
                }
                if taken.contains(&goal) || (pass < 2 && used_goals.contains(&goal)) {
                    continue;
                }
                let (path, _) = tree
                    .path(goal, length, spec.from_root)
                    .expect("a candidate");
                if pass == 0 && contains_or_contained(&path, &chosen_paths, &through) {
                    continue;
                }
                // Judged once per path: a path of this length is fixed by its goal.
                taken.insert(goal);
                if !is_task(&path)? {
                    not_tasks += 1;
                    continue;
                }
                picked.push(path);
            }
        }
        if picked.len() < asked {
            short.push((length, asked, picked.len()));
        }
        for path in &picked {
            used_goals.insert(*path.last().expect("non-empty"));
            let index = chosen_paths.len();
            for (pos, &n) in path.iter().enumerate() {
                through.entry(n).or_default().push((index, pos));
            }
            chosen_paths.push(path.clone());
        }
        by_length.insert(length, picked);
    }
    // Deal each length's paths out to the splits in the asked proportions.
    let mut splits: BTreeMap<&'static str, Vec<Task>> =
        SPLITS.iter().map(|&s| (s, Vec::new())).collect();
    for (&length, paths) in &by_length {
        let asked: Vec<(&'static str, usize)> = SPLITS
            .iter()
            .map(|&s| {
                (
                    s,
                    spec.wanted
                        .get(s)
                        .and_then(|m| m.get(&length))
                        .copied()
                        .unwrap_or(0),
                )
            })
            .collect();
        let total: usize = asked.iter().map(|a| a.1).sum();
        let mut next = paths.iter();
        let mut dealt = 0;
        for (k, (split, want)) in asked.iter().enumerate() {
            // When short, every split gets its share of what was found.
            let share = if k + 1 == asked.len() {
                paths.len() - dealt
            } else {
                want * paths.len() / total.max(1)
            };
            for index in 0..share {
                let path = next.next().expect("shares add up to the paths found");
                splits.get_mut(split).expect("known split").push(task(
                    tree,
                    &spec.name,
                    split,
                    length,
                    index,
                    path,
                    spec.from_root,
                ));
            }
            dealt += share;
        }
    }
    Ok(Dataset {
        splits,
        short,
        not_tasks,
    })
}

/// [`sample`]'s `is_task` for a knowledge graph: whether the server's goal check (the scene's
/// own, `scene/goal.rs`) still fails at the path's start, its goal being the path's last state.
pub fn goal_unmet_at_start(kg: &KnowledgeGraph) -> impl Fn(&[i64]) -> Result<bool> + '_ {
    move |path| {
        let graph = |node: i64| -> Result<tal_server::scene::graph::SceneGraph> {
            tal_server::service::convert::graph_from_proto("graph", &kg.graph(node)?)
                .map_err(|e| anyhow::anyhow!("node {node}'s scene graph: {e}"))
        };
        let (start, goal) = (graph(path[0])?, graph(*path.last().expect("non-empty"))?);
        Ok(!tal_server::scene::goal::goal_reached(&start, &start, &goal).reached)
    }
}

fn contains_or_contained(
    path: &[i64],
    chosen: &[Vec<i64>],
    through: &HashMap<i64, Vec<(usize, usize)>>,
) -> bool {
    let on_path: HashMap<i64, usize> = path.iter().enumerate().map(|(i, &n)| (n, i)).collect();
    let end = |q: usize| *chosen[q].last().expect("non-empty");
    // A chosen path inside this one: it starts on this path and ends further down it.
    let inside = path.iter().enumerate().any(|(i, n)| {
        through
            .get(n)
            .into_iter()
            .flatten()
            .any(|&(q, pos)| pos == 0 && on_path.get(&end(q)).is_some_and(|&j| j >= i))
    });
    // This path inside a chosen one: its start and its end are both on that path, in order.
    let (first, last) = (path[0], *path.last().expect("non-empty"));
    let around = through.get(&first).into_iter().flatten().any(|&(q, s)| {
        through
            .get(&last)
            .into_iter()
            .flatten()
            .any(|&(r, e)| q == r && e >= s)
    });
    inside || around
}

fn task(
    tree: &Tree,
    dataset: &str,
    split: &str,
    length: usize,
    index: usize,
    path: &[i64],
    from_root: bool,
) -> Task {
    let goal = *path.last().expect("non-empty");
    let (nodes, edges) = tree.path(goal, length, from_root).expect("a chosen path");
    Task {
        id: format!("{dataset}-{split}-{length}-{index:04}"),
        length,
        start_node: nodes[0],
        goal_node: goal,
        nodes,
        action_ids: edges.iter().map(|e| e.action_id).collect(),
        actions: edges.iter().map(|e| e.action.clone()).collect(),
    }
}

/// Writes the splits as `train.jsonl`, `val.jsonl`, `test.jsonl` (each atomically) and returns
/// the dataset's folder.
pub fn save(run: &RunDir, name: &str, dataset: &Dataset) -> Result<PathBuf> {
    let dir = run.dataset(name);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    for (split, tasks) in &dataset.splits {
        let mut lines = Vec::new();
        for t in tasks {
            serde_json::to_writer(&mut lines, t)?;
            lines.write_all(b"\n")?;
        }
        write_atomic(&run.dataset_split(name, split), &lines)?;
    }
    Ok(dir)
}

/// Reads one split of a dataset.
pub fn load(run: &RunDir, name: &str, split: &str) -> Result<Vec<Task>> {
    let path = run.require_dataset_split(name, split)?;
    let file = std::fs::File::open(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut tasks = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let task: Task = serde_json::from_str(&line?)
            .with_context(|| format!("{} line {}: not a task", path.display(), i + 1))?;
        tasks.push(task);
    }
    Ok(tasks)
}

/// The counts per split and length, as `{"train": {"1": n, ...}, ...}`.
pub fn counts(dataset: &Dataset) -> BTreeMap<&'static str, BTreeMap<String, usize>> {
    dataset
        .splits
        .iter()
        .map(|(&split, tasks)| {
            let mut per: BTreeMap<usize, usize> = BTreeMap::new();
            for t in tasks {
                *per.entry(t.length).or_insert(0) += 1;
            }
            (
                split,
                per.into_iter().map(|(l, n)| (l.to_string(), n)).collect(),
            )
        })
        .collect()
}

/// Loads the knowledge graph's tree.
pub fn tree_of(kg: &KnowledgeGraph) -> Result<Tree> {
    Tree::new(kg.node_count()? as usize, &kg.edges()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(from: i64, to: i64) -> Edge {
        Edge {
            from,
            to,
            action_id: to as u32,
            action: format!("a{to}"),
        }
    }

    fn every_path(_: &[i64]) -> Result<bool> {
        Ok(true)
    }

    /// 0 → 1 → 2 → 3 → 4 and 0 → 5 → 6, 2 → 7.
    fn tree() -> Tree {
        Tree::new(
            8,
            &[
                edge(0, 1),
                edge(1, 2),
                edge(2, 3),
                edge(3, 4),
                edge(0, 5),
                edge(5, 6),
                edge(2, 7),
            ],
        )
        .unwrap()
    }

    #[test]
    fn paths_end_at_their_goal_and_follow_the_tree() {
        let t = tree();
        let (nodes, edges) = t.path(4, 2, false).unwrap();
        assert_eq!(nodes, vec![2, 3, 4]);
        assert_eq!(
            edges.iter().map(|e| e.action_id).collect::<Vec<_>>(),
            vec![3, 4]
        );
        assert!(t.path(4, 5, false).is_none(), "node 4 is only 4 deep");
        assert!(
            t.path(4, 2, true).is_none(),
            "from the root only paths as long as the goal is deep"
        );
        assert_eq!(t.path(6, 2, true).unwrap().0, vec![0, 5, 6]);
        assert_eq!(t.max_depth(), 4);
        assert!(
            Tree::new(3, &[edge(0, 1), edge(0, 1)]).is_err(),
            "a node reached twice is not a tree"
        );
    }

    #[test]
    fn sampling_prefers_new_goals_and_paths_that_do_not_contain_each_other() {
        let spec = DatasetSpec {
            name: "x".into(),
            wanted: BTreeMap::from([("train", BTreeMap::from([(3, 1), (1, 2)]))]),
            seed: 1,
            from_root: false,
        };
        let d = sample(&tree(), &spec, &every_path).unwrap();
        let train = &d.splits["train"];
        assert!(d.short.is_empty());
        assert_eq!(train.len(), 3);
        let long = train.iter().find(|t| t.length == 3).unwrap();
        for short in train.iter().filter(|t| t.length == 1) {
            assert!(
                !long.nodes.contains(&short.start_node) || !long.nodes.contains(&short.goal_node),
                "{short:?} lies inside {long:?}"
            );
            assert_ne!(short.goal_node, long.goal_node);
        }
        let mut goals: Vec<i64> = train.iter().map(|t| t.goal_node).collect();
        goals.sort();
        goals.dedup();
        assert_eq!(goals.len(), 3, "three different goal nodes");
    }

    #[test]
    fn a_short_length_is_reported_and_an_impossible_one_refused() {
        // Length 4 has exactly one path (to node 4).
        let spec = DatasetSpec::one(5, 4..=4, 0, false);
        let d = sample(&tree(), &spec, &every_path).unwrap();
        assert_eq!(d.short, vec![(4, 5, 1)]);
        assert_eq!(d.splits.values().map(Vec::len).sum::<usize>(), 1);
        let e = sample(&tree(), &DatasetSpec::one(5, 5..=5, 0, false), &every_path)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("no path of length 5") && e.contains("deepest node is 4"),
            "{e}"
        );
    }

    #[test]
    fn dataset_one_splits_six_two_two_and_ids_are_unique() {
        let spec = DatasetSpec::one(10, 1..=1, 0, false);
        assert_eq!(spec.wanted["train"][&1], 6);
        assert_eq!((spec.wanted["val"][&1], spec.wanted["test"][&1]), (2, 2));
        let d = sample(&tree(), &spec, &every_path).unwrap();
        assert_eq!(
            d.short,
            vec![(1, 10, 7)],
            "seven edges, so seven paths of length 1"
        );
        let ids: HashSet<&String> = d.splits.values().flatten().map(|t| &t.id).collect();
        assert_eq!(ids.len(), 7);
    }

    #[test]
    fn a_path_whose_goal_already_holds_at_its_start_is_passed_over() {
        // Seven paths of length 1; the one that ends at node 3 is no task.
        let spec = DatasetSpec::one(10, 1..=1, 0, false);
        let d = sample(&tree(), &spec, &|path: &[i64]| {
            Ok(*path.last().unwrap() != 3)
        })
        .unwrap();
        let tasks: Vec<&Task> = d.splits.values().flatten().collect();
        assert_eq!(tasks.len(), 6);
        assert!(tasks.iter().all(|t| t.goal_node != 3), "{tasks:?}");
        assert_eq!(d.not_tasks, 1);
        assert_eq!(d.short, vec![(1, 10, 6)]);
        let e = sample(&tree(), &spec, &|_: &[i64]| {
            anyhow::bail!("node 9 is corrupt")
        })
        .err()
        .unwrap();
        assert!(e.to_string().contains("node 9"), "{e}");
    }
}
