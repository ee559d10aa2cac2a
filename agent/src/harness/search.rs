//! Search in clones (TAL+, issue 19): instead of committing to a few fixed plans, each task of a
//! wave keeps a beam of states, each in its own server instance. Every level, each state of the
//! beam tries its most promising actions in clones of itself (all of the wave's in one
//! BatchStep), and with an endgame ([`SearchBudget::endgame`]) the closest state also tries
//! every action its guide has on the objects still wrong. The states reached are judged by the
//! server's goal check (how many things do not match yet, which every step reports) and then by
//! a [`Guide`]'s distance (how far from the goal it thinks they are), repeated states are
//! dropped, and the closest `beam` become the next beam; only those are asked for the actions
//! to try next ([`Guide::tries`]), since the others are dropped untried. Where every try of a
//! level fails or leads back, the beam stays and tries the guide's next actions. A task whose
//! fewest mismatches stop falling ([`SearchBudget::restart`]) searches once more from its start,
//! configured otherwise. A task ends when a step reaches the goal (the server's check), when
//! its simulation budget or the step limit is spent, or when nothing is left to try.
//!
//! The plan found is then executed once more from the start in a fresh clone, as one sequence
//! like the paper's plans, and what that execution does is the task's outcome. The budget counts
//! every simulated action of the search (failed ones included); the execution's steps are not
//! simulation but the plan itself, at most `max_steps`.

use std::collections::HashSet;
use std::hash::{Hash, Hasher};

use anyhow::Result;
use serde::{Deserialize, Serialize};
use tal_proto::v1 as pb;

use super::env::{Environment, GoalCheck};
use super::lockstep::{Outcome, PlanRecord, TaskPlans, TaskStart};

/// The search's limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SearchBudget {
    /// States kept per level.
    pub beam: usize,
    /// Actions tried from each state of the beam.
    pub branch: usize,
    /// Simulated actions per task, failed ones included.
    pub simulated: usize,
    /// Of the `branch` actions tried from a state, how many the guide gives to the objects the
    /// server's goal check found wrong there (its best actions on them that its own ranking
    /// left out), so that the last facts get tried even when the guide ranks their actions low.
    #[serde(default)]
    pub fixes: usize,
    /// When the closest state of a level has at most this many objects wrong by the server's
    /// goal check (and at least one), it also tries every action its guide has on them
    /// ([`Tries::on_wrong`]), within the budget: the goal check is exact, so a state one
    /// or two facts short is finished by trying them all rather than the few the guide ranks
    /// first. 0: never, as TAL+ searched before it (and as a saved budget without the field
    /// reads).
    #[serde(default)]
    pub endgame: usize,
    /// At most this many states of a beam may have the same objects wrong by the goal check
    /// (0: no limit, as TAL+ searched before it and as a saved budget without the field reads).
    /// Without a limit a stalled search fills its beam with one configuration whose robot or
    /// loose objects stand elsewhere: each is a new state with the fewest mismatches, and none
    /// is a way round what stalls it.
    #[serde(default)]
    pub same_wrong: usize,
    /// Tries from each state of a beam, beside its `branch`, that its guide gives to the
    /// objects the goal check found wrong there by where they should be (for TAL+: the actions
    /// whose target stands nearest an object's goal place). 0: none, as TAL+ searched before
    /// 2026-12-22 evening (and as a saved budget without the field reads).
    #[serde(default)]
    pub near: usize,
    /// When a task's fewest mismatches have not fallen for this many levels (or its search
    /// ended without the goal) and budget is left, it starts again from its start once, with
    /// a fresh memory of the states seen and [`SearchBudget::restart_near`] instead of `near`:
    /// a stalled beam holds one configuration, and a search configured otherwise goes other
    /// ways. 0: never, as TAL+ searched before 2026-12-23 (and as a saved budget without the
    /// field reads).
    #[serde(default)]
    pub restart: usize,
    /// `near` after a restart.
    #[serde(default)]
    pub restart_near: usize,
    /// The first search's share of the budget when `restart` is on: after this many simulated
    /// actions without the goal it restarts as if stalled, so that the second search has the
    /// rest however long the first went on falling slowly. 0: no share (it restarts only when
    /// stalled or ended), as TAL+ searched on 2026-12-23 (and as a saved budget without the
    /// field reads).
    #[serde(default)]
    pub restart_after: usize,
    /// Whether a state leaves out the tries its guide knows to be wasted there: those that
    /// lead back to a state seen ([`Guide::leads_back`]) and those that failed from its parent
    /// and fail again from it ([`Guide::fails_again`]). A third of a stalled search's budget
    /// went to tries that failed or led back, some of which can be told in advance (README,
    /// *TAL+*). False: every try is simulated, as TAL+ searched
    /// before 2026-12-24 (and as a saved budget without the field reads); true by default.
    #[serde(default)]
    pub prune: bool,
    /// Whether the guide's `near` tries rank an object's pushes by where each leaves it (beside
    /// the target, on the side the object comes from) rather than by where the target stands.
    /// False: by the target, as TAL+ searched before 2026-12-24 (and as a saved budget without
    /// the field reads).
    #[serde(default)]
    pub landing: bool,
    /// Whether the guide's `near` tries aim at a wrong object's place as the goal check
    /// measures it, from its reference ([`Probe::measured_from`]: the reference's current
    /// place plus the goal's offset from it) where the reference is not wrong itself, rather
    /// than at its place in the goal state, which is wrong wherever the reference has moved for
    /// good. False: the goal state's place, as TAL+ searched before 2026-12-24 (and as a saved
    /// budget without the field reads).
    #[serde(default)]
    pub relative: bool,
}

impl SearchBudget {
    /// Whether a state with these objects wrong by the goal check is in the endgame: at least
    /// one and at most [`SearchBudget::endgame`].
    pub fn in_endgame(&self, wrong: &[String]) -> bool {
        !wrong.is_empty() && wrong.len() <= self.endgame
    }

    /// The `near` tries of a search before and after its restart.
    pub fn near_for(&self, restarted: bool) -> usize {
        if restarted {
            self.restart_near
        } else {
            self.near
        }
    }
}

impl Default for SearchBudget {
    fn default() -> Self {
        SearchBudget {
            beam: 8,
            branch: 6,
            simulated: 2000,
            fixes: 0,
            // One: on both datasets' validation and test tasks it solved more with fewer
            // simulated actions than none, and two did worse (README, *TAL+*).
            endgame: 1,
            same_wrong: 0,
            // Two: on the 70 Dataset-II validation tasks it solved more on each of three
            // seeds' models, with fewer simulated actions, and four did no better (README,
            // *TAL+*).
            near: 2,
            // After eight levels without fewer mismatches, once, without the `near` tries: on
            // seed 0's validation tasks it solved 2 more of 120 (Dataset-I) and of 70
            // (Dataset-II), and five levels did the same (README, *TAL+*).
            restart: 8,
            restart_near: 0,
            restart_after: 0,
            // Leave out the tries known to be wasted: on the 120 Dataset-I validation tasks
            // it solved one more on each of three seeds' models (5 gained, 2 lost), with
            // fewer simulated actions on two (README, *TAL+*).
            prune: true,
            // Off: on three seeds' validation tasks it solved 11 more of 360 on Dataset-I but
            // 4 fewer of 210 on Dataset-II (README, *TAL+*).
            landing: false,
            // Off: on three seeds' validation tasks, aimed from every reference it solved as
            // many of 360 on Dataset-I and 3 fewer of 210 on Dataset-II; aimed from settled
            // references only (this rule) beside `landing`, 317 against landing's 318 and 187
            // against its 185, within the noise; this rule alone is not measured (README, *TAL+*).
            relative: false,
        }
    }
}

/// What a guide would try from one state.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tries {
    /// The actions to try from it, best first: the search tries the first `branch` and, where
    /// every try of a level failed, the next.
    pub actions: Vec<u32>,
    /// Actions on the objects the goal check found wrong there, tried beside `actions`: every
    /// one the guide has, best first, for a state asked about in the endgame
    /// ([`Probe::endgame`]), else the [`SearchBudget::near`] it gives them.
    pub on_wrong: Vec<u32>,
}

/// A state the search asks its guide about.
#[derive(Clone, Copy, Debug)]
pub struct Probe<'a> {
    /// The state's task, its index in the wave.
    pub task: usize,
    /// The state.
    pub graph: &'a pb::SceneGraph,
    /// The objects the server's goal check found not matching the goal there (at a task's
    /// start, by the check `SetGoal` answers with).
    pub wrong: &'a [String],
    /// Whether the search will also try every action on the `wrong` objects from this state
    /// (the closest of its level, in the endgame: [`SearchBudget::in_endgame`]).
    pub endgame: bool,
    /// How many tries the guide gives to the `wrong` objects by where they should be (see
    /// [`SearchBudget::near`]; whether the search restarted chooses it).
    pub near: usize,
    /// Which object each wrong place is measured from there ([`super::env::GoalCheck::measured_from`]).
    pub measured_from: &'a [(String, String)],
}

/// What the search asks of a method's networks.
pub trait Guide {
    /// A new wave of tasks, given their goal states in task order.
    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()>;
    /// How far each state is from its task's goal (lower is closer).
    fn distances(&mut self, states: &[Probe]) -> Result<Vec<f32>>;
    /// What to try from each state: its `actions` best first (more may follow them, ranked,
    /// for a beam whose every try fails), and the actions on its wrong objects where
    /// [`Probe::endgame`] or [`Probe::near`] asks for them.
    fn tries(&mut self, states: &[Probe], actions: usize) -> Result<Vec<Tries>>;
    /// Whether trying `action` from a state that `last` reached leads back to a state already
    /// seen, so that simulating it is wasted (repeating `last`, say). Default: never known.
    fn leads_back(&self, _last: u32, _action: u32) -> bool {
        false
    }
    /// Whether `action`, which failed with the reason code `failure` from `before`, fails again
    /// from `after`, one step on (nothing it depends on changed). Default: never known.
    fn fails_again(
        &self,
        _action: u32,
        _failure: &str,
        _before: &pb::SceneGraph,
        _after: &pb::SceneGraph,
    ) -> bool {
        false
    }
}

/// One state of a beam.
#[derive(Clone)]
struct Node {
    instance: u64,
    graph: pb::SceneGraph,
    actions: Vec<u32>,
    /// What the server's goal check found there: how much does not match, of which objects,
    /// measured from where, and why (for the trace).
    check: GoalCheck,
    /// The guide's distance to the goal.
    distance: f32,
    /// What to try from it, once it is in a beam.
    tries: Tries,
    /// How many of `tries.actions` it has tried: `branch` a level, more when its beam widens.
    tried: usize,
    /// Its parent's place in the beam it was tried from.
    parent: usize,
    /// Actions known to fail from it, with their reason codes ([`SearchBudget::prune`]):
    /// those that failed from its parent, or were known to fail there, and that its guide
    /// says fail from it too.
    fails_here: Vec<(u32, String)>,
}

impl Node {
    /// A state just reached (or a task's start) that the guide has not measured yet.
    fn new(
        instance: u64,
        graph: pb::SceneGraph,
        actions: Vec<u32>,
        check: GoalCheck,
        parent: usize,
    ) -> Node {
        Node {
            instance,
            graph,
            actions,
            check,
            distance: f32::INFINITY,
            tries: Tries::default(),
            tried: 0,
            parent,
            fails_here: Vec::new(),
        }
    }

    /// What the guide is asked about this state, as `task`'s.
    fn probe(&self, task: usize, endgame: bool, near: usize) -> Probe<'_> {
        Probe {
            task,
            graph: &self.graph,
            wrong: &self.check.mismatched_objects,
            endgame,
            near,
            measured_from: &self.check.measured_from,
        }
    }

    /// The objects the goal check found not matching here.
    fn wrong(&self) -> &[String] {
        &self.check.mismatched_objects
    }

    /// Whether trying `action` from here is worth a simulation: not known to fail or to lead
    /// back ([`SearchBudget::prune`]).
    fn worth_trying(&self, action: u32, guide: &dyn Guide, budget: &SearchBudget) -> bool {
        !budget.prune
            || !(self.fails_here.iter().any(|(a, _)| *a == action)
                || self
                    .actions
                    .last()
                    .is_some_and(|&last| guide.leads_back(last, action)))
    }

    /// How far from the goal: fewer mismatches first, then the guide's distance.
    fn rank(&self) -> (usize, f32) {
        (self.check.mismatches, self.distance)
    }
}

/// The order of ranks: closer first.
fn closer(a: (usize, f32), b: (usize, f32)) -> std::cmp::Ordering {
    a.0.cmp(&b.0).then(a.1.total_cmp(&b.1))
}

/// One task's search.
struct TaskSearch {
    /// Its start, as the root of a beam (the instance is the first root's; a restart clones
    /// the base again).
    root: Node,
    beam: Vec<Node>,
    seen: HashSet<u64>,
    simulated: usize,
    /// Whether it has started again ([`SearchBudget::restart`]).
    restarted: bool,
    /// The beam's depth in this search (since the restart, after one).
    depth: usize,
    /// The fewest mismatches of this search, and the levels since they last fell.
    fewest: usize,
    stalled: usize,
    /// Whether the beam stays this round to try its next actions ([`TaskSearch::widen`]).
    widened: bool,
    /// The plan that reached the goal, once one did.
    found: Option<Vec<u32>>,
    /// The closest state's rank and actions so far, executed when nothing reached the goal.
    closest: ((usize, f32), Vec<u32>),
    done: bool,
}

impl TaskSearch {
    /// Where every try from the beam failed or led back to a state seen: each of its states
    /// moves on to its next `branch` actions (the guide ranks more than it asks for), and the
    /// beam stays. False when none has more to try.
    fn widen(&mut self, branch: usize) -> bool {
        let mut more = false;
        for node in &mut self.beam {
            node.tried += branch;
            node.tries.on_wrong.clear();
            more |= node.tried < node.tries.actions.len();
        }
        self.widened = more;
        more
    }

    /// Starts again from the task's start (`base`), once: the beam and the memory of the
    /// states seen are dropped; the simulated actions and the closest state so far are kept.
    fn restart(&mut self, env: &mut dyn Environment, base: u64) -> Result<()> {
        for old in self.beam.drain(..) {
            env.destroy(old.instance)?;
        }
        let root = Node {
            instance: env.clone_instance(base)?,
            ..self.root.clone()
        };
        self.seen = HashSet::from([state_key(&root.graph)]);
        self.fewest = root.check.mismatches;
        self.beam = vec![root];
        self.restarted = true;
        self.depth = 0;
        self.stalled = 0;
        Ok(())
    }
}

/// A key for "the same state": facts, states and positions to the centimetre.
fn state_key(g: &pb::SceneGraph) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    g.state_bits.hash(&mut h);
    g.edge_from.hash(&mut h);
    g.edge_to.hash(&mut h);
    g.edge_relation.hash(&mut h);
    for p in &g.positions {
        ((p * 100.0).round() as i64).hash(&mut h);
    }
    h.finish()
}

/// Keeps in `level` the closest `budget.beam` of its states, at most `budget.same_wrong` of
/// them with the same objects wrong (when that is not 0), closest first; returns the others.
/// Keeping them from all children at once or from each chunk's survivors and the next chunk
/// keeps the same states: a state kept from all is kept from any part of them, since fewer
/// states are ahead of it there.
fn keep_closest(level: &mut Vec<Node>, budget: &SearchBudget) -> Vec<Node> {
    level.sort_by(|a, b| closer(a.rank(), b.rank()));
    if budget.same_wrong == 0 {
        return level.split_off(budget.beam.min(level.len()));
    }
    let mut per_wrong: std::collections::HashMap<Vec<String>, usize> = Default::default();
    let (mut kept, mut dropped) = (Vec::new(), Vec::new());
    for node in level.drain(..) {
        let same = per_wrong.entry(node.wrong().to_vec()).or_default();
        if kept.len() < budget.beam && *same < budget.same_wrong {
            *same += 1;
            kept.push(node);
        } else {
            dropped.push(node);
        }
    }
    *level = kept;
    dropped
}

/// Searches every task of `tasks` with `guide` under `budget` (see the module comment), plans
/// at most `max_steps` long, on `bases`, one instance per task; destroys the clones it makes
/// and never holds more than `most_live` instances at once, `bases` included (its share of
/// the server's limit). Each task's record has one plan, labelled `search`: the executed one.
pub fn search_wave(
    env: &mut dyn Environment,
    guide: &mut dyn Guide,
    bases: &[u64],
    tasks: &[TaskStart],
    budget: &SearchBudget,
    max_steps: usize,
    most_live: usize,
) -> Result<Vec<TaskPlans>> {
    anyhow::ensure!(
        bases.len() >= tasks.len(),
        "{} base instances for {} tasks",
        bases.len(),
        tasks.len()
    );
    anyhow::ensure!(
        budget.beam > 0 && budget.branch > 0 && budget.simulated > 0 && max_steps > 0,
        "the search's beam, branch, budget and step limit must be at least 1"
    );
    guide.begin_wave(&tasks.iter().map(|t| t.goal_graph).collect::<Vec<_>>())?;
    // The goal check at each start: what is wrong there, so that the root is ranked and
    // asked what to try (the endgame included) like every later state.
    let mut starts = Vec::with_capacity(tasks.len());
    for (k, task) in tasks.iter().enumerate() {
        env.restore(bases[k], task.start)?;
        starts.push(env.set_goal(bases[k], task.goal)?);
    }
    let mut roots = Vec::with_capacity(tasks.len());
    for ((k, task), check) in tasks.iter().enumerate().zip(starts) {
        let instance = env.clone_instance(bases[k])?;
        roots.push(Node::new(
            instance,
            task.start_graph.clone(),
            Vec::new(),
            check,
            0,
        ));
    }
    let probes: Vec<Probe> = roots
        .iter()
        .enumerate()
        .map(|(task, root)| {
            root.probe(
                task,
                budget.in_endgame(root.wrong()),
                budget.near_for(false),
            )
        })
        .collect();
    let distances = guide.distances(&probes)?;
    let tries = guide.tries(&probes, budget.branch)?;
    let mut searches: Vec<TaskSearch> = Vec::with_capacity(tasks.len());
    for ((mut root, distance), tries) in roots.into_iter().zip(distances).zip(tries) {
        root.distance = distance;
        root.tries = tries;
        searches.push(TaskSearch {
            seen: HashSet::from([state_key(&root.graph)]),
            closest: (root.rank(), Vec::new()),
            fewest: root.check.mismatches,
            root: root.clone(),
            beam: vec![root],
            simulated: 0,
            restarted: false,
            depth: 0,
            stalled: 0,
            widened: false,
            found: None,
            done: false,
        });
    }
    // Every task's beam moves one level per round; a task that restarted is shallower than
    // the others, so the rounds go on until each task is done.
    for round in 1.. {
        // Every beam state's next tries, within each task's budget.
        let mut tries: Vec<(usize, usize, u32)> = Vec::new();
        for (k, s) in searches.iter_mut().enumerate().filter(|(_, s)| !s.done) {
            let mut left = budget.simulated - s.simulated;
            for (n, node) in s.beam.iter().enumerate() {
                let worth = |&&a: &&u32| node.worth_trying(a, &*guide, budget);
                let mut mine: Vec<u32> = node
                    .tries
                    .actions
                    .iter()
                    .filter(worth)
                    .skip(node.tried)
                    .take(budget.branch)
                    .copied()
                    .collect();
                // The endgame's (asked of the level's closest state only) or the `near` ones.
                for &a in node.tries.on_wrong.iter().filter(worth) {
                    if !mine.contains(&a) {
                        mine.push(a);
                    }
                }
                for a in mine.into_iter().take(left) {
                    tries.push((k, n, a));
                    left -= 1;
                }
            }
        }
        if tries.is_empty() {
            break;
        }
        // The tries are cloned and stepped in chunks that fit `most_live`; after each chunk
        // a task keeps only the `beam` closest of its children so far. The closest `beam` of
        // all children are the closest `beam` of the survivors of each chunk (the sort is
        // stable), so the level's beam is the same whatever the chunks.
        let mut next: Vec<Vec<Node>> = (0..tasks.len()).map(|_| Vec::new()).collect();
        // This level's failed tries and repeated states, per task (for the debug log).
        let (mut failed, mut repeated) = (vec![0; tasks.len()], vec![0; tasks.len()]);
        // Per task, the tries that failed: (the beam state tried from, action, reason code).
        let mut failures: Vec<Vec<(usize, (u32, String))>> = vec![Vec::new(); tasks.len()];
        let mut tried = 0;
        while tried < tries.len() {
            let live = bases.len()
                + searches.iter().map(|s| s.beam.len()).sum::<usize>()
                + next.iter().map(Vec::len).sum::<usize>();
            let room = most_live.saturating_sub(live);
            anyhow::ensure!(
                room > 0,
                "the search holds {live} instances and may hold {most_live} (the server's \
                 --max-instances shared by its planners): plan fewer tasks at once (--wave, \
                 --lanes) or with a smaller --beam, or raise tal-server's --max-instances"
            );
            let chunk = &tries[tried..tries.len().min(tried + room)];
            tried += chunk.len();
            let mut steps = Vec::with_capacity(chunk.len());
            for &(k, n, a) in chunk {
                steps.push((env.clone_instance(searches[k].beam[n].instance)?, a));
            }
            let results = env.batch_step(&steps)?;
            let mut children: Vec<(usize, Node)> = Vec::new();
            for (&(k, n, a), ((instance, _), r)) in chunk.iter().zip(steps.iter().zip(results)) {
                let s = &mut searches[k];
                s.simulated += 1;
                let fresh = r.ok && s.found.is_none() && s.seen.insert(state_key(&r.observation));
                failed[k] += usize::from(!r.ok);
                repeated[k] += usize::from(r.ok && !fresh);
                // Every simulated try (`=trace`), to count the wasted ones by kind: failed
                // (and why), or led back to a state seen, and whether it repeated the last
                // action of the state it was tried from.
                tracing::trace!(
                    task = k,
                    depth = s.depth,
                    action = a,
                    last = s.beam[n].actions.last().copied(),
                    ok = r.ok,
                    failure = %r.failure,
                    led_back = r.ok && !fresh && s.found.is_none(),
                    "search try"
                );
                if !r.ok && budget.prune {
                    failures[k].push((n, (a, r.failure.clone())));
                }
                if r.ok && r.reached() && s.found.is_none() {
                    let mut plan = s.beam[n].actions.clone();
                    plan.push(a);
                    s.found = Some(plan);
                }
                if fresh && s.found.is_none() {
                    let mut actions = s.beam[n].actions.clone();
                    actions.push(a);
                    let check = r.goal.unwrap_or_default();
                    children.push((k, Node::new(*instance, r.observation, actions, check, n)));
                } else {
                    env.destroy(*instance)?;
                }
            }
            let views: Vec<Probe> = children
                .iter()
                .map(|(task, c)| c.probe(*task, false, 0))
                .collect();
            let distances = if views.is_empty() {
                Vec::new()
            } else {
                guide.distances(&views)?
            };
            for ((k, mut child), distance) in children.into_iter().zip(distances) {
                child.distance = distance;
                next[k].push(child);
            }
            for level in &mut next {
                for extra in keep_closest(level, budget) {
                    env.destroy(extra.instance)?;
                }
            }
        }
        for (k, (s, mut level)) in searches.iter_mut().zip(next).enumerate() {
            if s.done {
                continue;
            }
            for node in &mut level {
                let parent = &s.beam[node.parent];
                let failed_there = failures[k]
                    .iter()
                    .filter(|(from, _)| *from == node.parent)
                    .map(|(_, failure)| failure)
                    .chain(&parent.fails_here);
                node.fails_here = failed_there
                    .filter(|(a, why)| guide.fails_again(*a, why, &parent.graph, &node.graph))
                    .cloned()
                    .collect();
            }
            if level.is_empty()
                && s.found.is_none()
                && s.simulated < budget.simulated
                && s.widen(budget.branch)
            {
                tracing::debug!(
                    task = k,
                    depth = s.depth,
                    simulated = s.simulated,
                    "search widens"
                );
                continue;
            }
            for old in s.beam.drain(..) {
                env.destroy(old.instance)?;
            }
            s.depth += 1;
            if let Some(best) = level.first()
                && closer(best.rank(), s.closest.0).is_lt()
            {
                s.closest = (best.rank(), best.actions.clone());
            }
            match level.first() {
                Some(best) if best.check.mismatches < s.fewest => {
                    s.fewest = best.check.mismatches;
                    s.stalled = 0;
                }
                _ => s.stalled += 1,
            }
            // Where a search stalls (`RUST_LOG=tal_agent::harness::search=debug`): the best
            // state's mismatches level by level, and the tries that failed or led back.
            tracing::debug!(
                task = k,
                round,
                depth = s.depth,
                restarted = s.restarted,
                failed = failed[k],
                repeated = repeated[k],
                simulated = s.simulated,
                beam = level.len(),
                best_mismatches = level.first().map(|n| n.check.mismatches),
                best_distance = level.first().map(|n| n.distance),
                found = s.found.is_some(),
                "search level"
            );
            // And what the beam holds (`=trace`): each state's mismatches, wrong objects and
            // last action, and what is wrong in the closest one. A stalled beam shows as one
            // set of wrong objects over and over.
            tracing::trace!(
                task = k,
                depth = s.depth,
                beam = ?level
                    .iter()
                    .map(|n| (n.check.mismatches, n.wrong().join("+"), n.actions.last().copied()))
                    .collect::<Vec<_>>(),
                closest_wrong = ?level.first().map(|n| n.check.messages.join(" | ")),
                "search beam"
            );
            s.beam = level;
            let ended = s.beam.is_empty() || s.depth == max_steps;
            let stalled = budget.restart > 0
                && (s.stalled >= budget.restart
                    || (budget.restart_after > 0 && s.simulated >= budget.restart_after));
            s.done = s.found.is_some() || s.simulated >= budget.simulated;
            if !s.done && (ended || stalled) {
                if budget.restart > 0 && !s.restarted {
                    tracing::debug!(
                        task = k,
                        depth = s.depth,
                        simulated = s.simulated,
                        fewest = s.fewest,
                        "search restart"
                    );
                    s.restart(env, bases[k])?;
                } else {
                    s.done = ended;
                }
            }
        }
        if searches.iter().all(|s| s.done) {
            break;
        }
        // What the new beams try next, asked of the guide in one call. The beam is closest
        // first, so node 0 is the level's closest state.
        let asked = |s: &TaskSearch| !s.done && !s.widened;
        let views: Vec<Probe> = searches
            .iter()
            .enumerate()
            .filter(|(_, s)| asked(s))
            .flat_map(|(task, s)| {
                s.beam.iter().enumerate().map(move |(n, node)| {
                    node.probe(
                        task,
                        n == 0 && budget.in_endgame(node.wrong()),
                        budget.near_for(s.restarted),
                    )
                })
            })
            .collect();
        let mut tries = if views.is_empty() {
            Vec::new()
        } else {
            guide.tries(&views, budget.branch)?
        }
        .into_iter();
        for s in searches.iter_mut() {
            if asked(s) {
                for node in &mut s.beam {
                    node.tries = tries.next().expect("one Tries per state asked about");
                }
            }
            s.widened = false;
        }
    }
    let mut out = Vec::with_capacity(tasks.len());
    for (k, s) in searches.into_iter().enumerate() {
        for node in s.beam {
            env.destroy(node.instance)?;
        }
        let plan = s.found.clone().unwrap_or(s.closest.1.clone());
        let record = execute(env, bases[k], &plan)?;
        out.push(TaskPlans {
            outcome: record.outcome,
            plans: vec![record],
            simulated: s.simulated,
            stepped: s.simulated,
        });
    }
    Ok(out)
}

/// Executes `plan` from the task's start (the base instance, with its goal) in a fresh clone.
fn execute(env: &mut dyn Environment, base: u64, plan: &[u32]) -> Result<PlanRecord> {
    let instance = env.clone_instance(base)?;
    let mut record = PlanRecord {
        chooser: "search".into(),
        outcome: Outcome::Incorrect,
        actions: Vec::with_capacity(plan.len()),
        failure: None,
        failed_action: None,
    };
    for &a in plan {
        let r = env.step(instance, a)?;
        if !r.ok {
            record.outcome = Outcome::Error;
            record.failure = Some(r.failure);
            record.failed_action = Some(a);
            break;
        }
        record.actions.push(a);
        if r.reached() {
            record.outcome = Outcome::Success;
            break;
        }
    }
    env.destroy(instance)?;
    Ok(record)
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;
    use crate::harness::env::{
        ActionEntry, EnvError, GoalCheck, GoalSpec, Result as EnvResult, StepResult,
    };
    use tal_vocab::Failure;

    /// A world that is one number: action `a` adds `a + 1` to it, and the goal is reached at
    /// `goal`. Every instance's number is kept, so clones, restores and leaks can be checked,
    /// and it refuses more than `cap` instances at once, as a server does.
    struct NumberEnv {
        live: HashMap<u64, f32>,
        next: u64,
        goal: f32,
        steps: usize,
        cap: usize,
        most_held: usize,
        /// Actions below this fail, leaving the number as it was.
        failing: u32,
        /// How many steps failed.
        failed: usize,
    }

    impl NumberEnv {
        fn add(&mut self, x: f32) -> EnvResult<u64> {
            if self.live.len() >= self.cap {
                return Err(EnvError::Unsupported(format!("{} instances", self.cap)));
            }
            self.next += 1;
            self.live.insert(self.next, x);
            self.most_held = self.most_held.max(self.live.len());
            Ok(self.next)
        }

        /// The goal check of the number `x`: the goal, or one mismatch of the object `x`.
        fn check(&self, x: f32) -> GoalCheck {
            let reached = x == self.goal;
            GoalCheck {
                reached,
                mismatches: usize::from(!reached),
                mismatched_objects: if reached {
                    Vec::new()
                } else {
                    vec!["x".into()]
                },
                ..Default::default()
            }
        }
    }

    fn graph(x: f32) -> pb::SceneGraph {
        pb::SceneGraph {
            positions: vec![x, 0.0, 0.0],
            ..Default::default()
        }
    }

    impl Environment for NumberEnv {
        fn actions(&self) -> &[ActionEntry] {
            &[]
        }
        fn create(&mut self, _seed: u64) -> EnvResult<(u64, pb::SceneGraph)> {
            Ok((self.add(0.0)?, graph(0.0)))
        }
        fn step(&mut self, instance: u64, action: u32) -> EnvResult<StepResult> {
            Ok(self.batch_step(&[(instance, action)])?.remove(0))
        }
        fn batch_step(&mut self, steps: &[(u64, u32)]) -> EnvResult<Vec<StepResult>> {
            Ok(steps
                .iter()
                .map(|&(i, a)| {
                    self.steps += 1;
                    if a < self.failing {
                        self.failed += 1;
                        return StepResult {
                            ok: false,
                            failure: Failure::BLOCKED.into(),
                            observation: graph(self.live[&i]),
                            goal: Some(self.check(self.live[&i])),
                        };
                    }
                    let x = self.live[&i] + a as f32 + 1.0;
                    self.live.insert(i, x);
                    StepResult {
                        ok: true,
                        failure: String::new(),
                        observation: graph(x),
                        goal: Some(self.check(x)),
                    }
                })
                .collect())
        }
        fn clone_instance(&mut self, instance: u64) -> EnvResult<u64> {
            let x = self.live[&instance];
            self.add(x)
        }
        fn snapshot(&mut self, _instance: u64) -> EnvResult<Vec<u8>> {
            Ok(Vec::new())
        }
        fn restore(&mut self, instance: u64, _bytes: &[u8]) -> EnvResult<()> {
            self.live.insert(instance, 0.0);
            Ok(())
        }
        fn observe(&mut self, instance: u64) -> EnvResult<pb::SceneGraph> {
            Ok(graph(self.live[&instance]))
        }
        fn set_goal(&mut self, instance: u64, _goal: GoalSpec) -> EnvResult<GoalCheck> {
            Ok(self.check(self.live[&instance]))
        }
        fn destroy(&mut self, instance: u64) -> EnvResult<()> {
            self.live.remove(&instance);
            Ok(())
        }
        fn describe(&self) -> String {
            "a world that is one number".into()
        }
        fn scene_fingerprint(&self) -> String {
            "00000000".into()
        }
        fn max_instances(&self) -> usize {
            self.cap
        }
        fn connect_another(&self) -> EnvResult<Box<dyn Environment + Send>> {
            Err(EnvError::Unsupported("one connection only".into()))
        }
    }

    /// Tries actions 0, 1, 2, ...; the distance is how far the number is from `goal` (or, when
    /// `blind`, always the same, so the search learns nothing). On a state found wrong it has
    /// the one action that lands on the goal, for the endgame and for `near` tries.
    struct NumberGuide {
        goal: f32,
        blind: bool,
        /// How many states each call of `tries` asked about.
        tries_asked: Vec<usize>,
        /// How many states `distances` was asked about in all.
        distances_asked: usize,
        /// How many states each call of `tries` asked for the endgame's actions.
        endgame_asked: Vec<usize>,
        /// The `near` each call of `tries` asked for, from its first state.
        near_asked: Vec<usize>,
        /// How many actions it ranks for a state, when more than the search asks for.
        ranked: usize,
        /// Whether it says that a failed action fails again one step on, and that repeating
        /// the last action leads back (so that a pruning search leaves them out).
        knows_waste: bool,
    }

    impl Guide for NumberGuide {
        fn begin_wave(&mut self, _goals: &[&pb::SceneGraph]) -> Result<()> {
            Ok(())
        }
        fn distances(&mut self, states: &[Probe]) -> Result<Vec<f32>> {
            self.distances_asked += states.len();
            Ok(states
                .iter()
                .map(|p| {
                    if self.blind {
                        1.0
                    } else {
                        (self.goal - p.graph.positions[0]).abs()
                    }
                })
                .collect())
        }
        fn tries(&mut self, states: &[Probe], actions: usize) -> Result<Vec<Tries>> {
            self.tries_asked.push(states.len());
            self.endgame_asked
                .push(states.iter().filter(|p| p.endgame).count());
            self.near_asked.push(states[0].near);
            Ok(states
                .iter()
                .map(|p| Tries {
                    actions: (0..actions.max(self.ranked) as u32).collect(),
                    on_wrong: {
                        let jump = self.goal - p.graph.positions[0] - 1.0;
                        if !(p.endgame || p.near > 0) || jump < 0.0 {
                            Vec::new()
                        } else {
                            vec![jump as u32]
                        }
                    },
                })
                .collect())
        }
        fn leads_back(&self, last: u32, action: u32) -> bool {
            self.knows_waste && last == action
        }
        fn fails_again(
            &self,
            _action: u32,
            failure: &str,
            _before: &pb::SceneGraph,
            _after: &pb::SceneGraph,
        ) -> bool {
            self.knows_waste && failure == Failure::BLOCKED
        }
    }

    /// A budget with none of the extras (fixes, endgame, same-wrong, near, restart).
    fn plain(beam: usize, branch: usize, simulated: usize) -> SearchBudget {
        SearchBudget {
            beam,
            branch,
            simulated,
            fixes: 0,
            endgame: 0,
            same_wrong: 0,
            near: 0,
            restart: 0,
            restart_near: 0,
            restart_after: 0,
            prune: false,
            landing: false,
            relative: false,
        }
    }

    fn search(goal: f32, blind: bool, budget: SearchBudget) -> (TaskPlans, NumberEnv) {
        search_within(goal, blind, budget, 1 << 20)
    }

    /// The search's result, its world and its guide.
    type Searched = (Result<TaskPlans>, NumberEnv, NumberGuide);

    /// The search on a server that hosts at most `cap` instances.
    fn search_within(
        goal: f32,
        blind: bool,
        budget: SearchBudget,
        cap: usize,
    ) -> (TaskPlans, NumberEnv) {
        let (out, env, _) = try_search(goal, blind, budget, cap);
        (out.unwrap(), env)
    }

    fn try_search(goal: f32, blind: bool, budget: SearchBudget, cap: usize) -> Searched {
        try_search_failing(goal, blind, budget, cap, 0, 0)
    }

    /// The search where actions below `failing` fail, with a guide that ranks eight actions
    /// and knows the waste.
    fn try_search_knowing_waste(goal: f32, budget: SearchBudget, failing: u32) -> Searched {
        try_search_with(goal, false, budget, 1 << 20, failing, 8, true)
    }

    /// The search where actions below `failing` fail and the guide ranks `ranked` actions.
    fn try_search_failing(
        goal: f32,
        blind: bool,
        budget: SearchBudget,
        cap: usize,
        failing: u32,
        ranked: usize,
    ) -> Searched {
        try_search_with(goal, blind, budget, cap, failing, ranked, false)
    }

    fn try_search_with(
        goal: f32,
        blind: bool,
        budget: SearchBudget,
        cap: usize,
        failing: u32,
        ranked: usize,
        knows_waste: bool,
    ) -> Searched {
        let mut env = NumberEnv {
            live: HashMap::new(),
            next: 0,
            goal,
            steps: 0,
            cap,
            most_held: 0,
            failing,
            failed: 0,
        };
        let base = env.create(0).unwrap().0;
        let start = graph(0.0);
        let task = TaskStart {
            start: &[],
            goal: GoalSpec::Facts(&[]),
            start_graph: &start,
            goal_graph: &start,
        };
        let mut guide = NumberGuide {
            goal,
            blind,
            tries_asked: Vec::new(),
            distances_asked: 0,
            endgame_asked: Vec::new(),
            near_asked: Vec::new(),
            ranked,
            knows_waste,
        };
        let out = search_wave(&mut env, &mut guide, &[base], &[task], &budget, 60, cap);
        (out.map(|mut o| o.remove(0)), env, guide)
    }

    #[test]
    fn only_the_states_kept_in_a_beam_are_asked_what_to_try() {
        let budget = plain(2, 4, 100);
        let (plans, _, guide) = try_search(-1.0, false, budget, 1 << 20);
        assert_eq!(plans.unwrap().simulated, 100);
        // Every new state is judged; of each level's, the two closest are kept and asked.
        assert_eq!(guide.tries_asked[0], 1, "the root");
        assert!(guide.tries_asked.len() > 3, "{:?}", guide.tries_asked);
        assert!(
            guide.tries_asked[1..].iter().all(|&n| n == 2),
            "{:?}",
            guide.tries_asked
        );
        let asked: usize = guide.tries_asked.iter().sum();
        assert!(
            guide.distances_asked > asked,
            "{} judged, {asked} asked",
            guide.distances_asked
        );
    }

    #[test]
    fn a_guided_search_finds_the_goal_and_executes_the_plan_it_found() {
        let (plans, env) = search(23.0, false, SearchBudget::default());
        assert_eq!(plans.outcome, Outcome::Success);
        let plan = &plans.plans[0];
        assert_eq!(plan.chooser, "search");
        let reached: u32 = plan.actions.iter().map(|a| a + 1).sum();
        assert_eq!(reached, 23, "{:?}", plan.actions);
        assert!(
            plan.actions.len() <= 5,
            "greedy towards 23 in steps of up to 6"
        );
        assert_eq!(env.live.len(), 1, "every clone destroyed, the base kept");
    }

    #[test]
    fn a_search_never_simulates_more_than_its_budget() {
        for budget in [1, 7, 50, 300] {
            let limits = SearchBudget {
                endgame: 1,
                ..plain(4, 3, budget)
            };
            // Unreachable goal, no guidance: the search spends all it may.
            let (plans, env) = search(-1.0, true, limits);
            assert_eq!(plans.outcome, Outcome::Incorrect);
            assert!(plans.simulated <= budget, "{} > {budget}", plans.simulated);
            let executed = plans.plans[0].actions.len();
            assert_eq!(env.steps, plans.simulated + executed, "budget {budget}");
            assert_eq!(env.live.len(), 1, "every clone destroyed");
        }
    }

    #[test]
    fn the_endgame_tries_every_action_on_what_is_wrong_from_the_closest_state_only() {
        let limits = |endgame| SearchBudget {
            endgame,
            ..plain(2, 2, 40)
        };
        // Steps of 1 or 2 cannot reach 500 in 40 tries.
        let (plans, _) = search(500.0, false, limits(0));
        assert_eq!(plans.outcome, Outcome::Incorrect);
        // The start's goal check finds `x` wrong, so the root is in the endgame too: its two
        // tries and the guide's jump.
        let (plans, env) = search(500.0, false, limits(1));
        assert_eq!(plans.outcome, Outcome::Success);
        assert_eq!(plans.plans[0].actions, vec![499]);
        assert_eq!(plans.simulated, 3);
        assert_eq!(env.live.len(), 1, "every clone destroyed");
        // Where the jump never lands, every level asks it of its closest state alone.
        let (plans, _, guide) = try_search(-1.0, false, limits(1), 1 << 20);
        assert_eq!(plans.unwrap().outcome, Outcome::Incorrect);
        assert!(guide.endgame_asked.len() > 3, "{:?}", guide.endgame_asked);
        assert!(
            guide.endgame_asked.iter().all(|&n| n == 1),
            "the root, then each level's closest: {:?}",
            guide.endgame_asked
        );
        assert!(guide.tries_asked[1..].iter().all(|&n| n == 2));
    }

    #[test]
    fn a_beam_keeps_at_most_same_wrong_states_with_the_same_objects_wrong_whatever_the_chunks() {
        // (instance, mismatches, wrong objects, distance)
        let states = [
            (1, 1, "a", 5.0),
            (2, 1, "a", 3.0),
            (3, 1, "a", 4.0),
            (4, 2, "a b", 1.0),
            (5, 3, "c", 2.0),
            (6, 3, "c", 1.0),
        ];
        let nodes = |which: &[usize]| -> Vec<Node> {
            which
                .iter()
                .map(|&i| {
                    let (instance, mismatches, wrong, distance) = states[i];
                    let check = GoalCheck {
                        mismatches,
                        mismatched_objects: wrong.split(' ').map(String::from).collect(),
                        ..GoalCheck::default()
                    };
                    Node {
                        distance,
                        ..Node::new(instance, graph(0.0), Vec::new(), check, 0)
                    }
                })
                .collect()
        };
        let instances = |level: &[Node]| level.iter().map(|n| n.instance).collect::<Vec<_>>();
        let budget = |same_wrong| SearchBudget {
            beam: 4,
            same_wrong,
            ..SearchBudget::default()
        };
        // The instances kept and dropped from all six states.
        let keep_of_all = |same_wrong| {
            let mut level = nodes(&[0, 1, 2, 3, 4, 5]);
            let dropped = keep_closest(&mut level, &budget(same_wrong));
            (instances(&level), instances(&dropped))
        };
        let (kept, dropped) = keep_of_all(0);
        assert_eq!(kept, [2, 3, 1, 4], "no limit: the closest four");
        assert_eq!(dropped, [6, 5]);
        let (kept, dropped) = keep_of_all(2);
        assert_eq!(kept, [2, 3, 4, 6], "two with `a` wrong, then the others");
        assert_eq!(dropped, [1, 5]);
        // Kept from the first chunk's survivors and the second chunk: the same.
        let mut first = nodes(&[2, 4, 0]);
        keep_closest(&mut first, &budget(2));
        first.extend(nodes(&[5, 1, 3]));
        keep_closest(&mut first, &budget(2));
        assert_eq!(instances(&first), [2, 3, 4, 6]);
    }

    #[test]
    fn a_search_within_few_instances_steps_in_chunks_and_finds_the_same_plan() {
        let budget = SearchBudget {
            endgame: 1,
            ..plain(4, 5, 300)
        };
        let (free, _) = search(61.0, false, budget);
        assert_eq!(free.outcome, Outcome::Success);
        // 1 base, 4 beam states, 4 children kept: 3 more for the tries in flight.
        let (tight, env) = search_within(61.0, false, budget, 12);
        assert!(env.most_held <= 12, "held {}", env.most_held);
        assert_eq!(tight.plans[0].actions, free.plans[0].actions);
        assert_eq!(tight.simulated, free.simulated);
        assert_eq!(env.live.len(), 1, "every clone destroyed");
        // The base and the root leave no room for a try: refused, saying what to change.
        let (refused, _, _) = try_search(61.0, false, budget, 2);
        let message = refused.unwrap_err().to_string();
        assert!(message.contains("--max-instances"), "{message}");
    }

    #[test]
    fn a_stalled_search_starts_again_once_with_the_other_near_and_within_its_budget() {
        let budget = |restart| SearchBudget {
            restart,
            restart_near: 1,
            ..plain(2, 2, 60)
        };
        // Steps of 1 or 2 cannot reach 500, and without `near` nothing jumps there.
        let (plans, _, guide) = try_search(500.0, false, budget(0), 1 << 20);
        assert_eq!(plans.unwrap().outcome, Outcome::Incorrect);
        assert!(guide.near_asked.iter().all(|&n| n == 0));
        // Three levels without fewer mismatches: the root again, asked with `near` 1, jumps.
        let (plans, env, guide) = try_search(500.0, false, budget(3), 1 << 20);
        let plans = plans.unwrap();
        assert_eq!(plans.outcome, Outcome::Success);
        assert_eq!(plans.plans[0].actions, vec![499]);
        assert_eq!(guide.near_asked, [0, 0, 0, 1], "{:?}", guide.tries_asked);
        assert_eq!(
            guide.tries_asked,
            [1, 2, 2, 1],
            "the root, two levels, the root"
        );
        // Three levels (the root's two tries, then two states' two and two), then the root's
        // two and its jump.
        assert_eq!(plans.simulated, 2 + 4 + 4 + 3);
        assert_eq!(env.live.len(), 1, "every clone destroyed");
        // Where the other search stalls too, there is no second restart, and the budget holds.
        let (plans, env, guide) = try_search(-1.0, false, budget(3), 1 << 20);
        let plans = plans.unwrap();
        assert_eq!(plans.outcome, Outcome::Incorrect);
        assert_eq!(plans.simulated, 60);
        let roots = guide.tries_asked.iter().filter(|&&n| n == 1).count();
        assert_eq!(roots, 2, "{:?}", guide.tries_asked);
        assert_eq!(env.live.len(), 1, "every clone destroyed");
        // With a share of the budget, the first search ends at the level that spends its 4
        // simulated actions, however many idle levels `restart` would wait for.
        let share = |restart| SearchBudget {
            restart_after: 4,
            ..budget(restart)
        };
        let (plans, env, guide) = try_search(500.0, false, share(100), 1 << 20);
        let plans = plans.unwrap();
        assert_eq!(plans.outcome, Outcome::Success);
        assert_eq!(plans.plans[0].actions, vec![499]);
        assert_eq!(guide.near_asked, [0, 0, 1], "{:?}", guide.tries_asked);
        assert_eq!(plans.simulated, 2 + 4 + 3);
        assert_eq!(env.live.len(), 1, "every clone destroyed");
        // The share is of a restart: without one it changes nothing.
        let (plans, _, _) = try_search(500.0, false, share(0), 1 << 20);
        assert_eq!(plans.unwrap().outcome, Outcome::Incorrect);
    }

    #[test]
    fn a_beam_whose_every_try_fails_tries_its_next_actions_instead_of_ending() {
        // Actions 0 to 3 fail everywhere; the search tries two a level.
        let budget = plain(2, 2, 400);
        let (plans, _, guide) = try_search_failing(23.0, false, budget, 1 << 20, 4, 2);
        let plans = plans.unwrap();
        assert_eq!(
            plans.outcome,
            Outcome::Incorrect,
            "nothing beyond the two it tried"
        );
        assert_eq!(plans.simulated, 2);
        assert!(plans.plans[0].actions.is_empty());
        assert_eq!(guide.tries_asked, [1], "the root, once");
        // Where the guide ranks eight, each dead level moves on to the next two, then 4 and 5
        // go on: each state is asked what to try once, whatever its beam tried.
        let (plans, env, guide) = try_search_failing(23.0, false, budget, 1 << 20, 4, 8);
        let plans = plans.unwrap();
        assert_eq!(plans.outcome, Outcome::Success);
        let plan = &plans.plans[0].actions;
        assert!(plan.iter().all(|&a| a >= 4), "{plan:?}");
        assert_eq!(plan.iter().map(|a| a + 1).sum::<u32>(), 23, "{plan:?}");
        assert!(plans.simulated <= 400);
        assert_eq!(guide.tries_asked[0], 1);
        assert!(
            guide.tries_asked[1..].iter().all(|&n| n == 2),
            "{:?}",
            guide.tries_asked
        );
        assert_eq!(env.live.len(), 1, "every clone destroyed");
    }

    #[test]
    fn a_pruning_search_leaves_out_what_its_guide_knows_wasted_and_finds_the_goal_sooner() {
        // Actions 0 and 1 fail everywhere; the guide ranks eight, says that those two fail,
        // and that a repeat leads back.
        let pruned = SearchBudget {
            prune: true,
            ..plain(2, 4, 2000)
        };
        let (with, _, _) = try_search_knowing_waste(40.0, pruned, 2);
        let (without, _, _) = try_search_knowing_waste(40.0, plain(2, 4, 2000), 2);
        let (with, without) = (with.unwrap(), without.unwrap());
        assert_eq!(with.outcome, Outcome::Success);
        assert_eq!(without.outcome, Outcome::Success);
        let plan = &with.plans[0].actions;
        assert_eq!(plan.iter().map(|a| a + 1).sum::<u32>(), 40, "{plan:?}");
        assert!(
            plan.windows(2).all(|w| w[0] != w[1]),
            "no step repeats the one before: {plan:?}"
        );
        // Only the root tries the two failing actions: below it they are known to fail.
        let (_, env, _) = try_search_knowing_waste(40.0, pruned, 2);
        assert_eq!(env.failed, 2);
        assert_eq!(env.live.len(), 1, "every clone destroyed");
        let (_, env, _) = try_search_knowing_waste(40.0, plain(2, 4, 2000), 2);
        assert!(env.failed > 2, "{} failed without pruning", env.failed);
        assert!(
            with.simulated < without.simulated,
            "{} simulated with pruning, {} without",
            with.simulated,
            without.simulated
        );
        // A guide that knows nothing of waste leaves the pruning search as it was.
        let (unknowing, _, _) = try_search_failing(40.0, false, pruned, 1 << 20, 2, 8);
        assert_eq!(unknowing.unwrap(), without);
    }
}
