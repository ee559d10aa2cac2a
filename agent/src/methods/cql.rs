//! CQL, conservative Q-learning (paper §IV-B-1), the offline-RL baseline: each plan takes the
//! executable action with the highest summed value of its four parts, Q_name + Q_object +
//! Q_second + Q_state, for (current state, goal). The Q-network is trained by `tal-agent train
//! --model cql` (`models/cql.rs`).

use anyhow::Result;
use tal_proto::v1 as pb;

use super::bc::{ALL_ACTIONS, ApnPolicy, Outputs};
use super::{
    LoadContext, Method, MethodEntry, MethodOptions, PlanView, Variant, load_network,
    takes_no_options,
};
use crate::models::cql::QNetwork;

/// CQL in the registry.
pub const ENTRY: MethodEntry = MethodEntry {
    name: "cql",
    about: "conservative Q-learning (offline RL): the action with the highest summed value",
    variant,
    load,
};

fn variant(options: &MethodOptions) -> Result<Variant> {
    takes_no_options("cql", options)
}

fn load(cx: &LoadContext) -> Result<Box<dyn Method>> {
    let (q, meta) = load_network::<QNetwork>(cx)?;
    Ok(Box::new(Cql {
        policy: ApnPolicy::reading(q.into_network(), meta.inputs, Outputs::Values),
    }))
}

/// The CQL method: one plan per task, the greedy action of the learned values.
pub struct Cql {
    policy: ApnPolicy,
}

impl Method for Cql {
    fn plan_labels(&self) -> Vec<String> {
        vec![ALL_ACTIONS.to_string()]
    }

    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()> {
        self.policy.begin_wave(goals);
        Ok(())
    }

    fn next_actions(&mut self, plans: &[PlanView]) -> Result<Vec<Option<u32>>> {
        let values = self.policy.scores(plans);
        Ok(plans
            .iter()
            .enumerate()
            .map(|(k, p)| {
                self.policy
                    .highest_sum(ApnPolicy::row(&values, k), p.failed_here)
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::parts::{PART_OFFSETS, PARTS_LEN, parts};
    use std::collections::HashSet;
    use tal_vocab::{Action, ActionSpace};

    #[test]
    fn cql_acts_on_the_highest_summed_value_not_part_by_part() {
        let policy = ApnPolicy::untrained();
        let space = ActionSpace::new();
        let want = |text: &str| space.id_of(&Action::parse(text).unwrap());
        // The name block prefers pushTo, but pick(milk)'s parts sum higher: 3 + 3 + 3 + 4 = 13,
        // against 4 + 3 + 1 + 4 = 12 for the best pushTo, pushTo(milk, orange).
        let mut row = vec![0.0f32; PARTS_LEN];
        let push = parts(&space, want("pushTo(tape, orange)"));
        let pick = parts(&space, want("pick(milk)"));
        for b in 0..4 {
            row[PART_OFFSETS[b] + push[b]] += 1.0;
            row[PART_OFFSETS[b] + pick[b]] += 3.0;
        }
        row[PART_OFFSETS[0] + push[0]] = 4.0;
        let none = HashSet::new();
        assert_eq!(policy.highest_sum(&row, &none), Some(want("pick(milk)")));
        assert_eq!(
            policy
                .part_by_part(&row, &none)
                .map(|a| parts(&space, a)[0]),
            Some(push[0]),
            "BC's rule would take the name first"
        );
        let failed = HashSet::from([want("pick(milk)")]);
        assert_ne!(policy.highest_sum(&row, &failed), Some(want("pick(milk)")));
        let everything: HashSet<u32> = space.executable().iter().copied().collect();
        assert_eq!(policy.highest_sum(&row, &everything), None);
    }

    #[test]
    fn cql_takes_no_options() {
        assert_eq!(variant(&MethodOptions::default()).unwrap().name, "cql");
        let mut options = MethodOptions::default();
        options.ablations.no_pca = true;
        assert!(
            variant(&options)
                .unwrap_err()
                .to_string()
                .contains("--method cql")
        );
    }
}
