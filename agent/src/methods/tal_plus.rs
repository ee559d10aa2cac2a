//! TAL+ (beyond the paper, issue 19): TAL's networks guiding a search in the server's clones
//! (`harness/search.rs`) instead of eight fixed plans. From each state it tries TAL's
//! candidates: CAG's top [`POOL`] for AFE(s, s_g) together with the APN's own part-by-part
//! choice, ranked by the APN's score (the sum of the four part probabilities, as TAL ranks).
//! A state's distance to the goal is the norm of its task feature ||AFE(s, s_g)||: the AFE's
//! features add up along a path (cos 0.996 on validation), so the feature of what is left to
//! do shrinks as the plan gets there.

use std::collections::HashSet;

use anyhow::{Result, bail};
use tal_proto::v1 as pb;

use super::bc::ApnPolicy;
use super::tal::{self, Tal};
use super::{LoadContext, Method, MethodEntry, MethodOptions, PlanView, Variant};
use crate::harness::search::{Assessment, Guide, SearchBudget};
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
            "--method tal-plus takes --beam, --branch, --budget and --bank, not TAL's ablations, --mcas or --score, nor Meta-DT's --initial-return"
        );
    }
    let b = options.search;
    let mut name = "tal-plus".to_string();
    if b != SearchBudget::default() {
        name.push_str(&format!("-{}x{}-{}", b.beam, b.branch, b.simulated));
    }
    if options.bank == tal::cag::BankReading::Means {
        name.push_str("-bank-means");
    }
    Ok(Variant {
        name,
        best_single_plan: false,
    })
}

fn load(cx: &LoadContext) -> Result<Box<dyn Method>> {
    Ok(Box::new(TalPlus {
        tal: tal::load_tal(cx)?,
        budget: cx.options.search,
    }))
}

/// TAL's networks as a search guide.
pub struct TalPlus {
    tal: Tal,
    budget: SearchBudget,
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
        Method::begin_wave(&mut self.tal, goals)
    }

    fn assess(
        &mut self,
        states: &[(usize, &pb::SceneGraph)],
        actions: usize,
    ) -> Result<Vec<Assessment>> {
        let none = HashSet::new();
        let views: Vec<PlanView> = states
            .iter()
            .enumerate()
            .map(|(plan, &(task, current))| PlanView {
                plan,
                task,
                current,
                failed_here: &none,
            })
            .collect();
        let (features, scores) = self.tal.features_and_scores(&views);
        let dim = features.len() / states.len().max(1);
        let pools = self.tal.cag().candidates_many(&features, POOL);
        let apn = self.tal.apn();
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
                pool.truncate(actions);
                let f = &features[k * dim..(k + 1) * dim];
                Assessment {
                    distance: f.iter().map(|x| x * x).sum::<f32>().sqrt(),
                    actions: pool,
                }
            })
            .collect())
    }
}
