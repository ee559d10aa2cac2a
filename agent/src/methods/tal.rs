//! TAL's planner (paper §III-C, Algorithm 2): for a new task, the AFE's feature of (current
//! state, goal) is read as a combination of known action features (CAG over the bank F_A), and
//! the top-i actions of that reading are a candidate set. Each task runs one plan per candidate
//! set of MCAS side by side, plus BC's all-actions plan:
//! - a candidate set of size i with early stop N*: execute the candidate with the highest APN
//!   score (the sum of its four part probabilities) that has not been executed since the set was
//!   made; once more than N* selections were made from it (Algorithm 2's `select_num > N*`), or
//!   every candidate has been executed, make the set again from the current state;
//! - all actions: the APN's own choice, part by part (`bc.rs`).
//!
//! The ablations that need no retraining (paper Tables III and V) are options of this method.
//!
//! - `tal/bank.rs`: the action-feature bank F_A, saved beside the AFE.
//! - `tal/cag.rs`: candidate action generation, PCA by SVD and the pseudo-inverse index.

use std::collections::HashSet;

use anyhow::{Context, Result};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use tal_proto::v1 as pb;

use super::bc::{ALL_ACTIONS, ApnPolicy, rows, task_index};
use super::{LoadContext, Method, MethodEntry, MethodOptions, PlanView, SharedStates, Variant};
use crate::models::afe::{Afe, AfeModel};
use crate::models::apn::Apn;
use crate::models::checkpoint;
use crate::models::featurize::{GraphBatch, NodeStats};
use crate::models::parts::{log_product_score, score};
use crate::models::train_config::Retrained;
use bank::Bank;
use cag::{BankReading, Cag};

pub mod bank;
pub mod cag;

/// TAL in the registry.
pub const ENTRY: MethodEntry = MethodEntry {
    name: "tal",
    about: "candidate sets (MCAS) from the AFE's features, ordered by the APN, plus the all-actions plan",
    variant,
    load,
};

/// The paper's MCAS: seven (size, early stop) pairs.
pub const PAPER_MCAS: [(usize, usize); 7] = [
    (5, 2),
    (10, 5),
    (15, 5),
    (20, 5),
    (20, 10),
    (30, 5),
    (30, 10),
];

/// How candidates are ranked by the APN's four part probabilities.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum CandidateScore {
    /// Their sum (the paper's).
    #[default]
    Sum,
    /// Their product (beyond the paper: an action is as likely as its least likely part).
    Product,
}

/// The paper's seven ablations (Tables III and V): five need no retraining, two plan with
/// networks of their own ([`Retrained`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ablations {
    /// Candidates in index order instead of by APN score.
    pub no_apn: bool,
    /// Each candidate set alone; the best set is reported.
    pub no_mcas: bool,
    /// A set is made again only when all of it was executed.
    pub no_early_stop: bool,
    /// The index without PCA.
    pub no_pca: bool,
    /// No all-actions plan beside the candidate sets.
    pub no_all: bool,
    /// The two that need networks of their own (`train --cls-only`, `--mlp`).
    #[serde(default)]
    pub retrained: Retrained,
}

fn variant(options: &MethodOptions) -> Result<Variant> {
    anyhow::ensure!(
        options.search == crate::harness::search::SearchBudget::default(),
        "--beam, --branch, --budget, --fixes and --endgame are TAL+'s (--method tal-plus), not TAL's"
    );
    anyhow::ensure!(
        options.initial_return.is_none(),
        "--initial-return is Meta-DT's (--method metadt), not TAL's"
    );
    let a = &options.ablations;
    let mut name = "tal".to_string();
    for (on, tag) in [
        (a.no_apn, "no-apn"),
        (a.no_mcas, "no-mcas"),
        (a.no_early_stop, "no-early-stop"),
        (a.no_pca, "no-pca"),
        (a.no_all, "no-all"),
    ] {
        if on {
            name.push('-');
            name.push_str(tag);
        }
    }
    if let Some(tag) = a.retrained.tag() {
        name.push('-');
        name.push_str(&tag);
    }
    if options.score == CandidateScore::Product {
        name.push_str("-product");
    }
    if options.bank == BankReading::Means {
        name.push_str("-bank-means");
    }
    Ok(Variant {
        name,
        best_single_plan: a.no_mcas,
    })
}

fn load(cx: &LoadContext) -> Result<Box<dyn Method>> {
    Ok(Box::new(load_tal(cx)?))
}

/// TAL with the models of `cx` (TAL+ guides its search with the same).
pub fn load_tal(cx: &LoadContext) -> Result<Tal> {
    let retrained = cx.options.ablations.retrained;
    let dir = cx
        .run
        .require_retrained_models(cx.dataset, cx.seed, retrained)?;
    let (afe, afe_meta) = checkpoint::load::<AfeModel>(&dir, &Device::flex())
        .with_context(|| format!("the models of seed {}", cx.seed))?;
    // The AFE-only ablation keeps the main APN (its switch does not touch the APN).
    let apn_dir = if checkpoint::exists::<Apn>(&dir) {
        dir.clone()
    } else {
        cx.run.require_models(cx.dataset, cx.seed)?
    };
    let cag = Cag::new(
        &Bank::load(&dir)?,
        cx.options.bank,
        !cx.options.ablations.no_pca,
    )?;
    Ok(Tal::new(
        (afe.afe, afe_meta.inputs),
        ApnPolicy::load_from(&apn_dir, cx.seed)?,
        cag,
        choosers(cx.options),
        (!cx.options.ablations.no_apn).then_some(cx.options.score),
    ))
}

/// How one plan chooses its actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Chooser {
    /// A candidate set of `size` actions, made again after more than `early_stop` selections.
    Candidates {
        /// i, the set's size.
        size: usize,
        /// N*: the set is made again once more selections than this were made from it
        /// (`usize::MAX`: only when exhausted).
        early_stop: usize,
    },
    /// The APN part by part over every executable action.
    AllActions,
}

impl Chooser {
    /// The candidate set's size (0 for the all-actions plan).
    pub fn size(&self) -> usize {
        match self {
            Chooser::Candidates { size, .. } => *size,
            Chooser::AllActions => 0,
        }
    }

    /// `i/N*` or `all`, as the results name it.
    pub fn label(&self) -> String {
        match self {
            Chooser::Candidates {
                size,
                early_stop: usize::MAX,
            } => format!("{size}/-"),
            Chooser::Candidates { size, early_stop } => format!("{size}/{early_stop}"),
            Chooser::AllActions => ALL_ACTIONS.to_string(),
        }
    }
}

/// The plans of one task under these options: MCAS's sets, then the all-actions plan.
pub fn choosers(options: &MethodOptions) -> Vec<Chooser> {
    let a = &options.ablations;
    let early = |n: usize| if a.no_early_stop { usize::MAX } else { n };
    let mcas = options.mcas.as_deref().unwrap_or(&PAPER_MCAS);
    let mut choosers: Vec<Chooser> = mcas
        .iter()
        .map(|&(size, n)| Chooser::Candidates {
            size,
            early_stop: early(n),
        })
        .collect();
    if !a.no_all && !a.no_mcas {
        choosers.push(Chooser::AllActions);
    }
    choosers
}

/// TAL with one seed's networks.
pub struct Tal {
    afe: Afe,
    afe_inputs: NodeStats,
    apn: ApnPolicy,
    cag: Cag,
    choosers: Vec<Chooser>,
    /// How candidates are ordered by the APN (`None`: in CAG's order, an ablation).
    score: Option<CandidateScore>,
    /// The AFE's encodings of the wave's goals, one row per task.
    goals: Option<Tensor<2>>,
    /// Each plan of the wave, by its index.
    plans: Vec<PlanState>,
}

/// What a candidate-set plan remembers between rounds.
struct PlanState {
    chooser: Chooser,
    candidates: Vec<u32>,
    executed: HashSet<u32>,
    /// Selections made from the current set.
    since_made: usize,
}

impl PlanState {
    fn new(chooser: Chooser) -> PlanState {
        PlanState {
            chooser,
            candidates: Vec::new(),
            executed: HashSet::new(),
            since_made: 0,
        }
    }

    fn needs_candidates(&self) -> bool {
        match self.chooser {
            Chooser::AllActions => false,
            Chooser::Candidates { early_stop, .. } => {
                self.candidates.is_empty()
                    || self.since_made > early_stop
                    || self.candidates.iter().all(|a| self.executed.contains(a))
            }
        }
    }
}

impl Tal {
    /// TAL of these networks and bank, with one plan per chooser, candidates ranked by `score`
    /// (`None`: in CAG's order).
    pub fn new(
        afe: (Afe, NodeStats),
        apn: ApnPolicy,
        cag: Cag,
        choosers: Vec<Chooser>,
        score: Option<CandidateScore>,
    ) -> Tal {
        Tal {
            afe: afe.0,
            afe_inputs: afe.1,
            apn,
            cag,
            choosers,
            score,
            goals: None,
            plans: Vec::new(),
        }
    }

    /// The candidate generator.
    pub fn cag(&self) -> &Cag {
        &self.cag
    }

    /// The APN as a policy.
    pub fn apn(&self) -> &ApnPolicy {
        &self.apn
    }

    /// The AFE's task features F_T of these plans (row after row, [`Afe::features`]'s width
    /// per plan), after [`Method::begin_wave`]. Plans that share a task and a state are
    /// computed once ([`SharedStates`]).
    pub fn task_features(&self, plans: &[PlanView]) -> Vec<f32> {
        let device = self.afe.devices()[0].clone();
        let goals = self.goals.clone().expect("begin_wave before next_actions");
        let shared = SharedStates::of(plans);
        let plans = &shared.distinct;
        let from = GraphBatch::tensors(plans.iter().map(|p| p.current), &self.afe_inputs, &device);
        let tasks = task_index(plans.iter().map(|p| p.task), &device);
        shared.expand(&rows(
            self.afe
                .features(self.afe.encode(&from), goals.select(0, tasks)),
        ))
    }
}

impl Method for Tal {
    fn plan_labels(&self) -> Vec<String> {
        self.choosers.iter().map(Chooser::label).collect()
    }

    fn bank_version(&self) -> Option<u32> {
        Some(bank::BANK_VERSION)
    }

    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()> {
        self.apn.begin_wave(goals);
        let device = self.afe.devices()[0].clone();
        self.goals = Some(self.afe.encode(&GraphBatch::tensors(
            goals.iter().copied(),
            &self.afe_inputs,
            &device,
        )));
        self.plans = goals
            .iter()
            .flat_map(|_| self.choosers.iter().map(|&c| PlanState::new(c)))
            .collect();
        Ok(())
    }

    fn next_actions(&mut self, plans: &[PlanView]) -> Result<Vec<Option<u32>>> {
        let scores = self.apn.scores(plans);
        let renew: Vec<PlanView> = plans
            .iter()
            .filter(|p| self.plans[p.plan].needs_candidates())
            .copied()
            .collect();
        if !renew.is_empty() {
            let features = self.task_features(&renew);
            let largest = renew
                .iter()
                .map(|p| self.plans[p.plan].chooser.size())
                .max()
                .unwrap_or(0);
            for (ranked, p) in self
                .cag
                .candidates_many(&features, largest)
                .into_iter()
                .zip(&renew)
            {
                let plan = &mut self.plans[p.plan];
                plan.candidates = ranked.into_iter().take(plan.chooser.size()).collect();
                plan.executed.clear();
                plan.since_made = 0;
            }
        }
        let mut actions = Vec::with_capacity(plans.len());
        for (k, view) in plans.iter().enumerate() {
            let row = ApnPolicy::row(&scores, k);
            let plan = &self.plans[view.plan];
            let action = match plan.chooser {
                Chooser::AllActions => self.apn.part_by_part(row, view.failed_here),
                Chooser::Candidates { .. } => {
                    let mut open =
                        plan.candidates.iter().copied().filter(|a| {
                            !plan.executed.contains(a) && !view.failed_here.contains(a)
                        });
                    let rank = |a: u32| match self.score {
                        Some(CandidateScore::Product) => {
                            log_product_score(row, self.apn.parts_of(a))
                        }
                        _ => score(row, self.apn.parts_of(a)),
                    };
                    match self.score {
                        Some(_) => {
                            open.max_by(|&x, &y| rank(x).total_cmp(&rank(y)).then(y.cmp(&x)))
                        }
                        None => open.next(),
                    }
                }
            };
            if let Some(a) = action {
                let plan = &mut self.plans[view.plan];
                plan.executed.insert(a);
                plan.since_made += 1;
            }
            actions.push(action);
        }
        Ok(actions)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_is_made_again_after_early_stop_selections_or_when_exhausted() {
        let mut p = PlanState::new(Chooser::Candidates {
            size: 3,
            early_stop: 2,
        });
        assert!(p.needs_candidates(), "no set yet");
        p.candidates = vec![4, 5, 6];
        assert!(!p.needs_candidates());
        p.executed.insert(4);
        p.since_made = 1;
        assert!(!p.needs_candidates());
        p.since_made = 2;
        assert!(
            !p.needs_candidates(),
            "N* selections made: Algorithm 2 makes one more"
        );
        p.since_made = 3;
        assert!(p.needs_candidates(), "more than N* selections made");
        let mut q = PlanState::new(Chooser::Candidates {
            size: 2,
            early_stop: usize::MAX,
        });
        q.candidates = vec![1, 2];
        q.executed.extend([1]);
        q.since_made = 50;
        assert!(
            !q.needs_candidates(),
            "without early stop only an exhausted set is made again"
        );
        q.executed.insert(2);
        assert!(q.needs_candidates());
        assert!(!PlanState::new(Chooser::AllActions).needs_candidates());
        assert_eq!(
            Chooser::Candidates {
                size: 20,
                early_stop: 10
            }
            .label(),
            "20/10"
        );
    }

    #[test]
    fn the_options_name_the_variant_and_shape_the_plans() {
        let options = |ablations| MethodOptions {
            ablations,
            ..MethodOptions::default()
        };
        let paper = options(Ablations::default());
        assert_eq!(
            variant(&paper).unwrap(),
            Variant {
                name: "tal".into(),
                best_single_plan: false
            }
        );
        let labels: Vec<String> = choosers(&paper).iter().map(Chooser::label).collect();
        assert_eq!(
            labels,
            [
                "5/2", "10/5", "15/5", "20/5", "20/10", "30/5", "30/10", "all"
            ]
        );
        let no_mcas = options(Ablations {
            no_mcas: true,
            no_pca: true,
            ..Ablations::default()
        });
        assert_eq!(
            variant(&no_mcas).unwrap(),
            Variant {
                name: "tal-no-mcas-no-pca".into(),
                best_single_plan: true
            }
        );
        assert_eq!(
            choosers(&no_mcas).len(),
            7,
            "no all-actions plan without MCAS"
        );
        let mine = MethodOptions {
            ablations: Ablations {
                no_early_stop: true,
                ..Ablations::default()
            },
            mcas: Some(vec![(3, 1)]),
            score: CandidateScore::Product,
            ..MethodOptions::default()
        };
        assert_eq!(variant(&mine).unwrap().name, "tal-no-early-stop-product");
        let paper_bank = MethodOptions {
            bank: BankReading::Means,
            ..MethodOptions::default()
        };
        assert_eq!(variant(&paper_bank).unwrap().name, "tal-bank-means");
        let labels: Vec<String> = choosers(&mine).iter().map(Chooser::label).collect();
        assert_eq!(labels, ["3/-", "all"]);
    }
}
