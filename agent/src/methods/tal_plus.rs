//! TAL+ (beyond the paper, issue 19): TAL's networks guiding a search in the server's clones
//! (`harness/search.rs`) instead of eight fixed plans. From each state it tries TAL's
//! candidates: CAG's top [`POOL`] for AFE(s, s_g) together with the APN's own part-by-part
//! choice, ranked by the APN's score (the sum of the four part probabilities, as TAL ranks).
//! A state's distance to the goal is the norm of its task feature ||AFE(s, s_g)||: the AFE's
//! features add up along a path (cos 0.996 on validation), so the feature of what is left to
//! do shrinks as the plan gets there. With `fixes` (`eval --fixes N`), N of a state's tries
//! are the APN's best actions on the objects the server's goal check found wrong there: a
//! search one fact short of the goal otherwise keeps trying what the networks rank first,
//! which is often not an action on that fact's object. With an endgame (`eval --endgame K`,
//! K = 1 by default), a level's closest state with at most K objects wrong also tries every
//! executable action on them, the APN's best first (`harness/search.rs`). With `near`
//! (`eval --near N`, N = 2 by default), every beam state also tries N actions that take its wrong objects next to
//! the target standing nearest where the goal has them: the networks name an object's action
//! better than the target a position goal needs. With pruning (`eval --prune`, on by default)
//! a state leaves out its own last action and the pushes blocked from its parent while
//! nothing moved near their path: both are known to be wasted simulations. With `landing`
//! (`eval --landing true`, off by default), the `near` tries rank an object's pushes by where
//! each leaves it rather than by where its target stands. With `relative` (`eval --relative
//! true`, off by default), they aim at an object's place as the goal check measures it, from
//! its reference object (which the server names with each place mismatch) where that is not
//! wrong itself, rather than at its place in the goal state: where the reference has moved for
//! good, the two differ.

use std::collections::HashSet;

use anyhow::{Result, bail};
use tal_proto::v1 as pb;
use tal_server::scene::PUSH_ARRIVED;
use tal_vocab::{Action, ActionKind, Failure, Param, ROBOT_NAME};

use super::bc::ApnPolicy;
use super::tal::{self, Tal};
use super::{LoadContext, Method, MethodEntry, MethodOptions, PlanView, Variant};
use crate::harness::search::{Guide, Probe, SearchBudget, Tries};
use crate::models::parts::score;

/// TAL+ in the registry.
pub const ENTRY: MethodEntry = MethodEntry {
    name: "tal-plus",
    about: "TAL's networks guiding a beam search in clones (beyond the paper)",
    variant,
    load,
};

/// CAG candidates pooled per state before the APN ranks them (TAL's largest set).
pub const POOL: usize = 30;

fn variant(options: &MethodOptions) -> Result<Variant> {
    if options.ablations != tal::Ablations::default()
        || options.mcas.is_some()
        || options.score != tal::CandidateScore::Sum
        || options.initial_return.is_some()
    {
        bail!(
            "--method tal-plus takes --beam, --branch, --budget, --fixes, --endgame, --same-wrong, --near, --restart, --restart-near, --restart-after, --prune, --landing, --relative and --bank, not TAL's ablations, --mcas or --score, nor Meta-DT's --initial-return"
        );
    }
    let (b, default) = (options.search, SearchBudget::default());
    let mut name = "tal-plus".to_string();
    if (b.beam, b.branch, b.simulated) != (default.beam, default.branch, default.simulated) {
        name.push_str(&format!("-{}x{}-{}", b.beam, b.branch, b.simulated));
    }
    if b.fixes != default.fixes {
        name.push_str(&format!("-fixes{}", b.fixes));
    }
    if b.endgame != default.endgame {
        name.push_str(&format!("-endgame{}", b.endgame));
    }
    if b.same_wrong != default.same_wrong {
        name.push_str(&format!("-samewrong{}", b.same_wrong));
    }
    if b.near != default.near {
        name.push_str(&format!("-near{}", b.near));
    }
    if (b.restart, b.restart_near) != (default.restart, default.restart_near) {
        name.push_str(&format!("-restart{}-near{}", b.restart, b.restart_near));
    }
    if b.restart_after != default.restart_after {
        name.push_str(&format!("-after{}", b.restart_after));
    }
    push_switch(&mut name, "prune", b.prune, default.prune);
    push_switch(&mut name, "landing", b.landing, default.landing);
    push_switch(&mut name, "relative", b.relative, default.relative);
    if options.bank == tal::cag::BankReading::Means {
        name.push_str("-bank-means");
    }
    Ok(Variant {
        name,
        best_single_plan: false,
    })
}

/// Names an on/off switch in the variant only where it departs from the default: `-x` when
/// turned on, `-nox` when turned off, so that each departure gets its own results file.
fn push_switch(name: &mut String, switch: &str, value: bool, default: bool) {
    if value != default {
        name.push_str(if value { "-" } else { "-no" });
        name.push_str(switch);
    }
}

fn load(cx: &LoadContext) -> Result<Box<dyn Method>> {
    Ok(Box::new(TalPlus {
        tal: tal::load_tal(cx)?,
        budget: cx.options.search,
        goals: Vec::new(),
    }))
}

/// TAL's networks as a search guide.
pub struct TalPlus {
    tal: Tal,
    budget: SearchBudget,
    /// The wave's goal states, in task order (for `near`: where each object should be).
    goals: Vec<pb::SceneGraph>,
}

impl Method for TalPlus {
    fn plan_labels(&self) -> Vec<String> {
        vec!["search".into()]
    }

    fn begin_wave(&mut self, _goals: &[&pb::SceneGraph]) -> Result<()> {
        bail!("TAL+ searches: the harness plans it through its guide")
    }

    fn next_actions(&mut self, _plans: &[PlanView]) -> Result<Vec<Option<u32>>> {
        bail!("TAL+ searches: the harness plans it through its guide")
    }

    fn search(&mut self) -> Option<(&mut dyn Guide, SearchBudget)> {
        let budget = self.budget;
        Some((self, budget))
    }

    fn bank_version(&self) -> Option<u32> {
        self.tal.bank_version()
    }
}

impl Guide for TalPlus {
    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()> {
        self.goals = goals.iter().map(|&g| g.clone()).collect();
        Method::begin_wave(&mut self.tal, goals)
    }

    /// The norm of each state's task feature ||AFE(s, s_g)||.
    fn distances(&mut self, states: &[Probe]) -> Result<Vec<f32>> {
        let none = HashSet::new();
        let features = self.tal.task_features(&views(states, &none));
        let dim = features.len() / states.len().max(1);
        Ok(features
            .chunks(dim.max(1))
            .map(|f| f.iter().map(|x| x * x).sum::<f32>().sqrt())
            .collect())
    }

    fn tries(&mut self, states: &[Probe], actions: usize) -> Result<Vec<Tries>> {
        let none = HashSet::new();
        let views = views(states, &none);
        let features = self.tal.task_features(&views);
        let scores = self.tal.apn().scores(&views);
        let pools = self.tal.cag().candidates_many(&features, POOL);
        let apn = self.tal.apn();
        let fixes = self.budget.fixes;
        Ok(pools
            .into_iter()
            .enumerate()
            .map(|(k, mut pool)| {
                let row = ApnPolicy::row(&scores, k);
                if let Some(own) = apn.part_by_part(row, &none)
                    && !pool.contains(&own)
                {
                    pool.push(own);
                }
                let rank = |a: u32| score(row, apn.parts_of(a));
                pool.sort_by(|&x, &y| rank(y).total_cmp(&rank(x)).then(x.cmp(&y)));
                let wrong = states[k].wrong;
                let fixes = if wrong.is_empty() { 0 } else { fixes };
                let ranked = rank_tries(&pool, actions, fixes, |head| {
                    apn.best_where(row, fixes, head, |a| acts_on(a, wrong))
                });
                let first = actions.min(ranked.len());
                let on_wrong = if states[k].endgame {
                    apn.best_where(row, usize::MAX, &[], |a| acts_on(a, wrong))
                } else if states[k].near > 0 {
                    let goal = &self.goals[states[k].task];
                    let nearest: Vec<Vec<u32>> = wrong
                        .iter()
                        .map(|name| {
                            let reference = self
                                .budget
                                .relative
                                .then(|| reference_of(states[k].measured_from, wrong, name))
                                .flatten();
                            let aim = Aim {
                                landing: self.budget.landing,
                                reference,
                            };
                            nearest_targets(apn, states[k].graph, goal, name, aim)
                        })
                        .collect();
                    take_in_turn(&nearest, states[k].near, &ranked[..first])
                } else {
                    Vec::new()
                };
                Tries {
                    actions: ranked,
                    on_wrong,
                }
            })
            .collect())
    }

    /// Doing an action again right after it changes nothing or fails (a push arrived, a move
    /// made, a pick or a switch done), so it leads back to the state it starts from.
    fn leads_back(&self, last: u32, action: u32) -> bool {
        last == action
    }

    /// A blocked `pushTo` fails again when nothing it depends on changed: no object changed
    /// a state and none that moved stood, before or after, within [`PATH_CLEARANCE`] of the
    /// path from the pushed object to its target (the push slides the object straight
    /// towards the target's centre, and the robot has no collider).
    fn fails_again(
        &self,
        action: u32,
        failure: &str,
        before: &pb::SceneGraph,
        after: &pb::SceneGraph,
    ) -> bool {
        let Some(push) = self.tal.apn().action(action) else {
            return false;
        };
        let Param::Object(target) = push.second else {
            return false;
        };
        failure == Failure::BLOCKED
            && push.kind == ActionKind::PushTo
            && nothing_changed_near(
                before,
                after,
                (push.object.index(), target.index()),
                PATH_CLEARANCE,
            )
    }
}

/// How far from a blocked push's path an object's move must stay for the push to be known
/// blocked still: half the longest object's footprint (the couch, 2 m) and a margin.
pub const PATH_CLEARANCE: f32 = 1.5;

/// Whether between `before` and `after` no object (the robot aside) changed a state and
/// every object that moved more than 2 cm stood, before and after, farther than `clearance`
/// across the floor from the segment between nodes `from` and `to` as `before` has them.
fn nothing_changed_near(
    before: &pb::SceneGraph,
    after: &pb::SceneGraph,
    (from, to): (usize, usize),
    clearance: f32,
) -> bool {
    let objects = tal_vocab::fact::ROBOT_NODE;
    let (Some(a), Some(b)) = (floor_xy(before, from), floor_xy(before, to)) else {
        return false;
    };
    if before.state_bits.get(..objects) != after.state_bits.get(..objects) {
        return false;
    }
    (0..objects).all(
        |node| match (floor_xy(before, node), floor_xy(after, node)) {
            (Some(p), Some(q)) => {
                let moved = (p[0] - q[0]).hypot(p[1] - q[1]) > 0.02;
                !moved
                    || (distance_to_segment(p, a, b) > clearance
                        && distance_to_segment(q, a, b) > clearance)
            }
            _ => false,
        },
    )
}

/// The distance across the floor from `p` to the segment from `a` to `b`.
fn distance_to_segment(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let length2 = dx * dx + dy * dy;
    let t = if length2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

/// The states as the plans TAL's networks take, one per state.
fn views<'a>(states: &[Probe<'a>], none: &'a HashSet<u32>) -> Vec<PlanView<'a>> {
    states
        .iter()
        .enumerate()
        .map(|(plan, p)| PlanView {
            plan,
            task: p.task,
            current: p.graph,
            failed_here: none,
        })
        .collect()
}

/// A state's tries, best first: the first `actions − fixes` of the ranked `pool`, then what
/// `fixing` offers beside those (at most `fixes`), then the rest of the pool (the first
/// `actions` are the level's tries; the others wait for a beam whose every try fails), each
/// action once.
fn rank_tries(
    pool: &[u32],
    actions: usize,
    fixes: usize,
    fixing: impl FnOnce(&[u32]) -> Vec<u32>,
) -> Vec<u32> {
    let fixes = fixes.min(actions);
    let mut ranked: Vec<u32> = pool.iter().take(actions - fixes).copied().collect();
    if fixes > 0 {
        let offered = fixing(&ranked);
        ranked.extend(offered.into_iter().take(fixes));
    }
    for &a in pool {
        if !ranked.contains(&a) {
            ranked.push(a);
        }
    }
    ranked
}

/// The executable actions that take `name` (an object, or the robot) somewhere next to a
/// target, `pushTo` and `pickNplaceAonB` for an object and `moveTo` for the robot, by how near
/// their target stands in `state` to where `goal` has `name` (across the floor; ties: the
/// lower id). A push or a placing ends next to its target, so where the networks rank the
/// object's actions but not the target it needs, the goal place names it. With `landing`, a
/// push is ranked by where it leaves the object ([`push_landing`]) instead: beside its
/// target on the side it came from, up to a metre from the target's centre for the larger
/// furniture.
fn nearest_targets(
    apn: &ApnPolicy,
    state: &pb::SceneGraph,
    goal: &pb::SceneGraph,
    name: &str,
    aim: Aim,
) -> Vec<u32> {
    let Some(node) = tal_vocab::fact::node_from_name(name) else {
        return Vec::new();
    };
    let Some(place) = wanted_place(state, goal, node, aim.reference) else {
        return Vec::new();
    };
    let landing = aim.landing;
    let robot = node == tal_vocab::fact::ROBOT_NODE;
    let mut scored: Vec<(f32, u32)> = apn
        .executable_where(|a| {
            if robot {
                a.kind == ActionKind::MoveTo
            } else {
                a.object.index() == node
                    && matches!(a.kind, ActionKind::PushTo | ActionKind::PickNPlaceAonB)
            }
        })
        .into_iter()
        .filter_map(|(id, a)| {
            let target = if robot {
                a.object.index()
            } else {
                match a.second {
                    Param::Object(t) => t.index(),
                    _ => return None,
                }
            };
            let t = if landing && a.kind == ActionKind::PushTo {
                push_landing(state, node, target)?
            } else {
                floor_xy(state, target)?
            };
            Some(((t[0] - place[0]).hypot(t[1] - place[1]), id))
        })
        .collect();
    scored.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    scored.into_iter().map(|(_, id)| id).collect()
}

/// Where a `pushTo` of node `object` towards node `target` leaves the object in `state`,
/// across the floor: the scene slides it straight at the target's centre until their
/// footprints (axis-aligned boxes) are within [`PUSH_ARRIVED`] of each other, so it stops on
/// the side of the target it came from. `None` where the graph lacks a pose or a size.
fn push_landing(state: &pb::SceneGraph, object: usize, target: usize) -> Option<[f32; 2]> {
    let (p, t) = (floor_xy(state, object)?, floor_xy(state, target)?);
    let (own, theirs) = (footprint(state, object)?, footprint(state, target)?);
    let reach = [own[0] + theirs[0], own[1] + theirs[1]];
    let along = |s: f32| [p[0] + s * (t[0] - p[0]), p[1] + s * (t[1] - p[1])];
    // The gap between the footprints with the object's centre at `along(s)`; it only shrinks
    // as s grows, so the first s at which it is small enough is found by halving.
    let gap = |s: f32| {
        let c = along(s);
        let dx = ((c[0] - t[0]).abs() - reach[0]).max(0.0);
        let dy = ((c[1] - t[1]).abs() - reach[1]).max(0.0);
        dx.hypot(dy)
    };
    if gap(0.0) <= PUSH_ARRIVED {
        return Some(p);
    }
    let (mut far, mut near) = (0.0f32, 1.0f32);
    for _ in 0..24 {
        let mid = 0.5 * (far + near);
        if gap(mid) <= PUSH_ARRIVED {
            near = mid;
        } else {
            far = mid;
        }
    }
    Some(along(near))
}

/// How [`nearest_targets`] measures a try against the place an object should reach.
#[derive(Clone, Copy, Debug, Default)]
struct Aim {
    /// Rank a push by where it leaves the object ([`push_landing`]), not by its target.
    landing: bool,
    /// The node the object's place is measured from, if it is aimed at as the goal check
    /// measures it ([`wanted_place`]).
    reference: Option<usize>,
}

/// The node that `measured_from` names as `object`'s reference, if any and if it is settled:
/// not among the `wrong` objects. A reference that is wrong itself has still to move, and the
/// object is then aimed at its place in the goal, where it will be measured from the reference
/// once that is where it should be; measured from where the reference stands now, the object
/// would follow it there and have to move again (on validation that lost more tasks than it
/// gained: README, *TAL+*).
fn reference_of(
    measured_from: &[(String, String)],
    wrong: &[String],
    object: &str,
) -> Option<usize> {
    let (_, reference) = measured_from.iter().find(|(o, _)| o == object)?;
    if wrong.contains(reference) {
        return None;
    }
    tal_vocab::fact::node_from_name(reference)
}

/// Where node should stand across the floor: its place in `goal`, or, measured from
/// `reference` as the goal check measures it, the reference's place in `state` plus the
/// goal's offset of node from it (where the reference has not moved, the same place).
fn wanted_place(
    state: &pb::SceneGraph,
    goal: &pb::SceneGraph,
    node: usize,
    reference: Option<usize>,
) -> Option<[f32; 2]> {
    let place = floor_xy(goal, node)?;
    let Some(r) = reference else {
        return Some(place);
    };
    let (was, is) = (floor_xy(goal, r)?, floor_xy(state, r)?);
    Some([is[0] + place[0] - was[0], is[1] + place[1] - was[1]])
}

/// Where node stands across the floor (its centre's x and y), if the graph has it.
fn floor_xy(g: &pb::SceneGraph, node: usize) -> Option<[f32; 2]> {
    Some([*g.positions.get(3 * node)?, *g.positions.get(3 * node + 1)?])
}

/// Half the x and y extents, in the world frame, of node's collision box: its axis-aligned
/// footprint, as the scene measures a push's arrival.
fn footprint(state: &pb::SceneGraph, node: usize) -> Option<[f32; 2]> {
    let size = state.sizes.get(3 * node..3 * node + 3)?;
    let q = state.orientations.get(4 * node..4 * node + 4)?;
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    // The first two rows of the rotation matrix of the unit quaternion (x, y, z, w).
    let rows = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
    ];
    Some(rows.map(|row| (0..3).map(|j| row[j].abs() * size[j] / 2.0).sum()))
}

/// Up to `n` actions from `lists`, the first of each list in turn, then the second of each,
/// and so on, none of them in `taken` and none twice.
fn take_in_turn(lists: &[Vec<u32>], n: usize, taken: &[u32]) -> Vec<u32> {
    let mut chosen: Vec<u32> = Vec::new();
    let longest = lists.iter().map(Vec::len).max().unwrap_or(0);
    for rank in 0..longest {
        for list in lists {
            if chosen.len() >= n {
                return chosen;
            }
            if let Some(&a) = list.get(rank)
                && !taken.contains(&a)
                && !chosen.contains(&a)
            {
                chosen.push(a);
            }
        }
    }
    chosen
}

/// Whether an action is on one of the `wrong` objects: one whose first parameter it is (what
/// moves or changes, or, for `moveTo`, where the robot goes first, since `pick` needs the object
/// within reach), or, for the robot, one that takes the robot somewhere (`moveTo`, climbing).
fn acts_on(action: &Action, wrong: &[String]) -> bool {
    wrong.iter().any(|name| {
        if name == ROBOT_NAME {
            matches!(
                action.kind,
                ActionKind::MoveTo | ActionKind::ClimbUp | ActionKind::ClimbDown
            )
        } else {
            action.object.name() == name
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_variant_is_named_by_the_budget_and_the_fixes_it_departs_from_the_default_by() {
        let name = |search: SearchBudget| {
            let options = MethodOptions {
                search,
                ..MethodOptions::default()
            };
            variant(&options).unwrap().name
        };
        let default = SearchBudget::default();
        assert_eq!(name(default), "tal-plus");
        let fixes = SearchBudget {
            fixes: default.fixes + 2,
            ..default
        };
        assert_eq!(name(fixes), format!("tal-plus-fixes{}", default.fixes + 2));
        let smaller = SearchBudget {
            simulated: 150,
            ..fixes
        };
        assert_eq!(
            name(smaller),
            format!("tal-plus-8x6-150-fixes{}", default.fixes + 2)
        );
        let endgame = SearchBudget {
            endgame: default.endgame + 2,
            ..default
        };
        assert_eq!(
            name(endgame),
            format!("tal-plus-endgame{}", default.endgame + 2)
        );
        let no_endgame = SearchBudget {
            endgame: 0,
            ..default
        };
        assert_eq!(
            name(no_endgame),
            "tal-plus-endgame0",
            "as TAL+ searched before"
        );
        let no_near = SearchBudget { near: 0, ..default };
        assert_eq!(name(no_near), "tal-plus-near0");
        let restart = SearchBudget {
            restart: default.restart + 5,
            restart_near: 3,
            ..default
        };
        assert_eq!(
            name(restart),
            format!("tal-plus-restart{}-near3", default.restart + 5)
        );
        let share = SearchBudget {
            restart_after: 1000,
            ..default
        };
        assert_eq!(name(share), "tal-plus-after1000");
        // A switch is named by its departure from the default, on or off.
        let switched = [
            (
                SearchBudget {
                    prune: !default.prune,
                    ..default
                },
                default.prune,
                "prune",
            ),
            (
                SearchBudget {
                    landing: !default.landing,
                    ..default
                },
                default.landing,
                "landing",
            ),
            (
                SearchBudget {
                    relative: !default.relative,
                    ..default
                },
                default.relative,
                "relative",
            ),
        ];
        for (budget, on_by_default, switch) in switched {
            let departure = if on_by_default { "no" } else { "" };
            assert_eq!(name(budget), format!("tal-plus-{departure}{switch}"));
        }
    }

    #[test]
    fn a_blocked_push_is_known_blocked_while_nothing_changes_near_its_path() {
        let nodes = tal_vocab::fact::ROBOT_NODE + 1;
        let node = |name: &str| tal_vocab::fact::node_from_name(name).unwrap();
        // Every node far away at (50, 50), the book at (0, 0) and the table at (4, 0).
        let graph = |placed: &[(&str, [f32; 2])]| {
            let mut positions = vec![50.0; 3 * nodes];
            for (name, [x, y]) in [("book", [0.0, 0.0]), ("table", [4.0, 0.0])]
                .iter()
                .chain(placed)
            {
                positions[3 * node(name)] = *x;
                positions[3 * node(name) + 1] = *y;
            }
            pb::SceneGraph {
                positions,
                state_bits: vec![0; nodes],
                ..Default::default()
            }
        };
        let path = (node("book"), node("table"));
        let before = graph(&[("chair", [2.0, 0.5])]);
        let unchanged =
            |after: &pb::SceneGraph| nothing_changed_near(&before, after, path, PATH_CLEARANCE);
        assert!(unchanged(&before));
        assert!(
            unchanged(&graph(&[("chair", [2.0, 0.5]), ("robot", [1.0, 0.0])])),
            "the robot has no collider"
        );
        assert!(
            unchanged(&graph(&[("chair", [2.0, 0.5]), ("apple", [20.0, 20.0])])),
            "far from the path"
        );
        assert!(
            !unchanged(&graph(&[("chair", [2.0, 5.0])])),
            "what stood by the path moved away"
        );
        assert!(
            !unchanged(&graph(&[("chair", [2.0, 0.5]), ("apple", [5.0, 0.5])])),
            "moved to beside the target"
        );
        assert!(
            !unchanged(&graph(&[("chair", [2.0, 0.5]), ("book", [0.0, -1.0])])),
            "the pushed object moved"
        );
        let mut switched = before.clone();
        switched.state_bits[node("light")] = 1;
        assert!(!unchanged(&switched), "a state changed");
        assert!((distance_to_segment([2.0, 3.0], [0.0, 0.0], [4.0, 0.0]) - 3.0).abs() < 1e-6);
        assert!((distance_to_segment([7.0, 4.0], [0.0, 0.0], [4.0, 0.0]) - 5.0).abs() < 1e-6);
    }

    #[test]
    fn fixes_take_the_last_tries_and_the_pool_fills_the_rest() {
        let pool = vec![10, 11, 12, 13, 14];
        // Without fixes: the pool as it is ranked, as TAL+ tried before fixes.
        assert_eq!(
            rank_tries(&pool, 3, 0, |_| unreachable!()),
            [10, 11, 12, 13, 14]
        );
        // Two fixes: the pool's first one, then the fixes beside it, then the rest.
        assert_eq!(
            rank_tries(&pool, 3, 2, |head| {
                assert_eq!(head, [10]);
                vec![40, 41, 42]
            }),
            [10, 40, 41, 11, 12, 13, 14]
        );
        // Fewer fixes than asked for: the pool fills in, never an action twice.
        assert_eq!(rank_tries(&pool, 4, 2, |_| vec![12]), [10, 11, 12, 13, 14]);
        // More fixes than tries: all of them fixes.
        assert_eq!(
            rank_tries(&pool, 2, 5, |_| vec![7, 8, 9]),
            [7, 8, 10, 11, 12, 13, 14]
        );
    }

    #[test]
    fn an_action_acts_on_a_wrong_object_it_moves_or_on_the_robot_by_going_somewhere() {
        let act = |text: &str| Action::parse(text).unwrap();
        let wrong = ["apple".to_string()];
        assert!(acts_on(&act("pushTo(apple, table)"), &wrong));
        assert!(acts_on(&act("pick(apple)"), &wrong));
        assert!(
            !acts_on(&act("pushTo(book, apple)"), &wrong),
            "apple is not what moves"
        );
        assert!(
            acts_on(&act("moveTo(apple)"), &wrong),
            "going to it first: pick needs it within reach"
        );
        let robot = [ROBOT_NAME.to_string()];
        assert!(acts_on(&act("moveTo(orange)"), &robot));
        assert!(acts_on(&act("climbUp(stool)"), &robot));
        assert!(!acts_on(&act("pushTo(apple, table)"), &robot));
    }

    #[test]
    fn the_nearest_targets_are_those_standing_nearest_where_the_goal_has_the_object() {
        let policy = ApnPolicy::untrained();
        let space = tal_vocab::ActionSpace::new();
        let node = |name: &str| tal_vocab::fact::node_from_name(name).unwrap();
        let nodes = tal_vocab::fact::ROBOT_NODE + 1;
        // Everything far away at (50, 50), but for the few placed below.
        let graph = |placed: &[(&str, [f32; 2])]| {
            let mut positions = vec![50.0; 3 * nodes];
            for (name, [x, y]) in placed {
                positions[3 * node(name)] = *x;
                positions[3 * node(name) + 1] = *y;
            }
            pb::SceneGraph {
                positions,
                ..Default::default()
            }
        };
        let goal = graph(&[("book", [2.0, 0.0]), ("robot", [-3.0, 0.0])]);
        let state = graph(&[("table", [2.2, 0.1]), ("chair", [-3.1, 0.0])]);
        let text = |id: u32| space.get(id).unwrap().to_string();
        let book = nearest_targets(&policy, &state, &goal, "book", Aim::default());
        assert!(book.len() > 10, "{} actions", book.len());
        assert!(
            book.iter().all(|&a| {
                let a = space.get(a).unwrap();
                a.object.name() == "book"
                    && matches!(a.kind, ActionKind::PushTo | ActionKind::PickNPlaceAonB)
            }),
            "only what takes the book next to a target"
        );
        let first: Vec<String> = book.iter().take(2).map(|&a| text(a)).collect();
        assert!(
            first.iter().all(|t| t.ends_with("(book, table)")),
            "the table stands by the book's goal place: {first:?}"
        );
        let robot = nearest_targets(&policy, &state, &goal, "robot", Aim::default());
        assert_eq!(text(robot[0]), "moveTo(chair)");
        assert!(
            nearest_targets(&policy, &state, &goal, "no-such-thing", Aim::default()).is_empty()
        );
    }

    /// A graph with every node far away at (50, 50), a 0.2 m cube facing the axes, but for the
    /// few placed: (name, centre, size across x and y, turned a quarter about z).
    fn posed(placed: &[(&str, [f32; 2], [f32; 2], bool)]) -> pb::SceneGraph {
        let nodes = tal_vocab::fact::ROBOT_NODE + 1;
        let mut positions = vec![50.0; 3 * nodes];
        let mut sizes = vec![0.2; 3 * nodes];
        let mut orientations = [0.0, 0.0, 0.0, 1.0].repeat(nodes);
        for &(name, [x, y], [sx, sy], turned) in placed {
            let n = tal_vocab::fact::node_from_name(name).unwrap();
            positions[3 * n..3 * n + 2].copy_from_slice(&[x, y]);
            sizes[3 * n..3 * n + 2].copy_from_slice(&[sx, sy]);
            if turned {
                let half = std::f32::consts::FRAC_1_SQRT_2;
                orientations[4 * n..4 * n + 4].copy_from_slice(&[0.0, 0.0, half, half]);
            }
        }
        pb::SceneGraph {
            positions,
            sizes,
            orientations,
            ..Default::default()
        }
    }

    #[test]
    fn a_push_lands_beside_its_target_on_the_side_it_comes_from() {
        let node = |name: &str| tal_vocab::fact::node_from_name(name).unwrap();
        let (book, table) = (node("book"), node("table"));
        // The book's footprint reaches 0.1 m from its centre, the table's 0.5 m along x (1 m
        // along y): it stops 0.6 m short of the table's centre, less the arrival margin.
        let state = posed(&[
            ("book", [0.0, 0.0], [0.2, 0.2], false),
            ("table", [3.0, 0.0], [1.0, 2.0], false),
        ]);
        let [x, y] = push_landing(&state, book, table).unwrap();
        let stop = 3.0 - 0.6 - PUSH_ARRIVED;
        assert!((x - stop).abs() < 1e-3 && y.abs() < 1e-3, "({x}, {y})");
        // From the other side it stops on the other side.
        let state = posed(&[
            ("book", [6.0, 0.0], [0.2, 0.2], false),
            ("table", [3.0, 0.0], [1.0, 2.0], false),
        ]);
        let [x, _] = push_landing(&state, book, table).unwrap();
        assert!((x - (3.0 + 0.6 + PUSH_ARRIVED)).abs() < 1e-3, "{x}");
        // Turned a quarter, the table is 2 m across x.
        let state = posed(&[
            ("book", [0.0, 0.0], [0.2, 0.2], false),
            ("table", [3.0, 0.0], [1.0, 2.0], true),
        ]);
        let [x, _] = push_landing(&state, book, table).unwrap();
        assert!((x - (3.0 - 1.1 - PUSH_ARRIVED)).abs() < 1e-3, "{x}");
        // Already beside it, the book stays.
        let state = posed(&[
            ("book", [2.42, 0.0], [0.2, 0.2], false),
            ("table", [3.0, 0.0], [1.0, 2.0], false),
        ]);
        assert_eq!(push_landing(&state, book, table), Some([2.42, 0.0]));
        assert_eq!(push_landing(&pb::SceneGraph::default(), book, table), None);
    }

    #[test]
    fn in_the_house_a_push_lands_about_where_push_landing_says() {
        let space = tal_vocab::ActionSpace::new();
        let house = tal_server::scene::Scene::new(0);
        let start = tal_server::service::convert::graph_to_proto(&house.observe());
        let mut by_landing = Vec::new();
        let mut by_target = Vec::new();
        let pushes: Vec<Action> = space
            .executable()
            .iter()
            .map(|&id| space.get(id).unwrap())
            .filter(|a| a.kind == ActionKind::PushTo)
            .collect();
        for push in pushes.iter().step_by(3) {
            let Param::Object(target) = push.second else {
                continue;
            };
            let (o, t) = (push.object.index(), target.index());
            let mut scene = house.clone();
            if scene.step(push).result.is_err() {
                continue;
            }
            let after = tal_server::service::convert::graph_to_proto(&scene.observe());
            let at = |g: &pb::SceneGraph, n: usize| [g.positions[3 * n], g.positions[3 * n + 1]];
            let (landed, centre) = (at(&after, o), at(&start, t));
            let predicted = push_landing(&start, o, t).unwrap();
            by_landing.push((landed[0] - predicted[0]).hypot(landed[1] - predicted[1]));
            by_target.push((landed[0] - centre[0]).hypot(landed[1] - centre[1]));
        }
        let median = |v: &mut Vec<f32>| {
            v.sort_by(f32::total_cmp);
            v[v.len() / 2]
        };
        let n = by_landing.len();
        let (l, t) = (median(&mut by_landing), median(&mut by_target));
        // Measured (2026-12-24): 165 pushes, medians 0.023 against 0.360 m, 90th percentiles
        // 0.20 against 0.74 m (a push that turns or carries the object lands farther off).
        eprintln!(
            "{n} pushes: median error {l:.3} m by landing, {t:.3} m by the target's centre; p90 {:.3} / {:.3}",
            by_landing[n * 9 / 10],
            by_target[n * 9 / 10]
        );
        assert!(n > 100, "{n} pushes succeeded");
        assert!(
            l < 0.1 && l < t / 3.0,
            "median error {l} m, by the target {t} m"
        );
    }

    #[test]
    fn with_landing_the_nearest_push_is_the_one_that_leaves_the_object_by_its_goal_place() {
        // The book should be at (2, 0). The table's centre stands there, but a push from the
        // book's side stops 0.95 m short of it; the chair stands 0.6 m beyond, and a push to it
        // stops by the goal place.
        let goal = posed(&[("book", [2.0, 0.0], [0.2, 0.2], false)]);
        let state = posed(&[
            ("book", [0.0, 0.0], [0.2, 0.2], false),
            ("table", [2.05, 0.0], [1.6, 1.0], false),
            ("chair", [2.6, 0.0], [0.8, 0.8], false),
        ]);
        let first_push = |landing| {
            let aim = Aim {
                landing,
                reference: None,
            };
            first_push_of_the_book(&state, &goal, aim)
        };
        assert_eq!(first_push(false), "pushTo(book, table)");
        assert_eq!(first_push(true), "pushTo(book, chair)");
    }

    /// The first push of the book that [`nearest_targets`] ranks.
    fn first_push_of_the_book(state: &pb::SceneGraph, goal: &pb::SceneGraph, aim: Aim) -> String {
        let space = tal_vocab::ActionSpace::new();
        nearest_targets(&ApnPolicy::untrained(), state, goal, "book", aim)
            .into_iter()
            .map(|a| space.get(a).unwrap())
            .find(|a| a.kind == ActionKind::PushTo)
            .unwrap()
            .to_string()
    }

    #[test]
    fn measured_from_its_reference_the_wanted_place_moves_with_the_reference() {
        let node = |name: &str| tal_vocab::fact::node_from_name(name).unwrap();
        // In the goal the book is 0.5 m beyond the chair, at (2.5, 0); the chair has since gone
        // to (-3, 0), so the goal check wants the book at (-2.5, 0), by the couch.
        let goal = posed(&[
            ("book", [2.5, 0.0], [0.2, 0.2], false),
            ("chair", [2.0, 0.0], [0.8, 0.8], false),
        ]);
        let state = posed(&[
            ("book", [0.0, 0.0], [0.2, 0.2], false),
            ("chair", [-3.0, 0.0], [0.8, 0.8], false),
            ("table", [2.6, 0.0], [1.6, 1.0], false),
            ("couch", [-2.4, 0.0], [1.6, 0.8], false),
        ]);
        let measured_from = [("book".to_string(), "chair".to_string())];
        assert_eq!(
            reference_of(&measured_from, &[], "book"),
            Some(node("chair"))
        );
        assert_eq!(reference_of(&measured_from, &[], "cup"), None);
        let chair_wrong_too = ["book".to_string(), "chair".to_string()];
        assert_eq!(
            reference_of(&measured_from, &chair_wrong_too, "book"),
            None,
            "a reference that has still to move is not aimed from"
        );
        assert_eq!(
            wanted_place(&state, &goal, node("book"), Some(node("chair"))),
            Some([-2.5, 0.0])
        );
        assert_eq!(
            wanted_place(&state, &goal, node("book"), None),
            Some([2.5, 0.0])
        );
        let first_push = |reference| {
            let aim = Aim {
                landing: false,
                reference,
            };
            first_push_of_the_book(&state, &goal, aim)
        };
        assert_eq!(first_push(None), "pushTo(book, table)");
        assert_eq!(first_push(Some(node("chair"))), "pushTo(book, couch)");
    }

    #[test]
    fn tries_are_taken_in_turn_from_each_list_leaving_out_what_is_taken() {
        let lists = [vec![1, 2, 3], vec![4, 5], vec![1, 6]];
        assert_eq!(take_in_turn(&lists, 4, &[]), [1, 4, 2, 5]);
        assert_eq!(
            take_in_turn(&lists, 4, &[4]),
            [1, 2, 5, 6],
            "4 is tried already"
        );
        assert_eq!(take_in_turn(&lists, 10, &[]), [1, 4, 2, 5, 6, 3]);
        assert!(take_in_turn(&[], 3, &[]).is_empty());
    }

    #[test]
    fn best_where_ranks_the_wanted_actions_by_the_apn_and_leaves_out_the_excluded() {
        let policy = ApnPolicy::untrained();
        let space = tal_vocab::ActionSpace::new();
        let id = |text: &str| space.id_of(&Action::parse(text).unwrap());
        // A row that favours pushTo, then apple as the first object, then table as the second.
        let mut row = vec![0.0f32; crate::models::parts::PARTS_LEN];
        for (b, &class) in policy
            .parts_of(id("pushTo(apple, table)"))
            .iter()
            .enumerate()
        {
            row[crate::models::parts::PART_OFFSETS[b] + class] = 1.0;
        }
        let wrong = ["apple".to_string()];
        let best = policy.best_where(&row, 3, &[], |a| acts_on(a, &wrong));
        assert_eq!(best[0], id("pushTo(apple, table)"));
        assert!(
            best.iter()
                .all(|&a| acts_on(&space.get(a).unwrap(), &wrong))
        );
        let without = policy.best_where(&row, 3, &[best[0]], |a| acts_on(a, &wrong));
        assert_eq!(
            without,
            best[1..]
                .iter()
                .copied()
                .chain([without[2]])
                .collect::<Vec<_>>()
        );
        assert!(!without.contains(&best[0]));
    }
}
