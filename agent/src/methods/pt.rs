//! The Plan Transformer (paper §IV-B-4), the imitation baseline with a memory: each plan's next
//! action is read off the transformer's four distributions for (goal; the plan's last states
//! and actions, its current state last), part by part as BC chooses. The network is trained by
//! `tal-agent train --model pt` (`models/pt.rs`).
//!
//! The method keeps each plan's history itself: every state it was asked about (encoded once)
//! and the action it chose there. With `--skip-failed`, an action that failed stays in the
//! history before the retry from the same state, as what the plan did.

use std::collections::{HashMap, VecDeque};

use anyhow::Result;
use burn::prelude::*;
use tal_proto::v1 as pb;
use tal_vocab::ActionSpace;

use super::bc::{ALL_ACTIONS, part_by_part, rows, task_index};
use super::{
    LoadContext, Method, MethodEntry, MethodOptions, PlanView, Variant, load_network,
    takes_no_options,
};
use crate::models::featurize::{GraphBatch, GraphTensors, NodeStats};
use crate::models::parts::{PARTS_LEN, block_softmax, executable_parts};
use crate::models::pt::{CONTEXT, PlanTransformer, action_slots};

/// PT in the registry.
pub const ENTRY: MethodEntry = MethodEntry {
    name: "pt",
    about: "the Plan Transformer (imitation with the plan's last steps): its choice, part by part",
    variant,
    load,
};

fn variant(options: &MethodOptions) -> Result<Variant> {
    takes_no_options("pt", options)
}

fn load(cx: &LoadContext) -> Result<Box<dyn Method>> {
    let (model, meta) = load_network::<PlanTransformer>(cx)?;
    Ok(Box::new(Pt::new(model, meta.inputs)))
}

/// The PT method: one plan per task, with its history.
pub struct Pt {
    model: PlanTransformer,
    inputs: NodeStats,
    device: Device,
    space: ActionSpace,
    executable: Vec<(u32, [usize; 4])>,
    /// The encodings of the wave's goals, one row per task.
    goals: Option<Tensor<2>>,
    /// Per plan of the wave, its last states (encoded, [1, width] each) and the actions chosen
    /// in them, oldest first; at most [`CONTEXT`] − 1.
    history: HashMap<usize, VecDeque<(Tensor<2>, u32)>>,
}

impl Pt {
    /// The method with this network, whose inputs are standardised with `inputs`.
    pub fn new(model: PlanTransformer, inputs: NodeStats) -> Pt {
        let space = ActionSpace::new();
        Pt {
            device: model.devices()[0].clone(),
            executable: executable_parts(&space),
            model,
            inputs,
            space,
            goals: None,
            history: HashMap::new(),
        }
    }

    fn batch(&self, graphs: Vec<&pb::SceneGraph>) -> GraphTensors {
        GraphBatch::tensors(graphs, &self.inputs, &self.device)
    }

    /// The four distributions of each plan's next action, [`PARTS_LEN`] numbers per plan, with
    /// `current` the plans' current states encoded.
    fn probabilities(&self, plans: &[PlanView], current: &Tensor<2>) -> Result<Vec<f32>> {
        let goals = self
            .goals
            .clone()
            .ok_or_else(|| anyhow::anyhow!("PT: begin_wave before next_actions"))?;
        let width = current.dims()[1];
        let none = VecDeque::new();
        let past: Vec<&VecDeque<(Tensor<2>, u32)>> = plans
            .iter()
            .map(|p| self.history.get(&p.plan).unwrap_or(&none))
            .collect();
        let mut slots = Vec::with_capacity(plans.len() * CONTEXT);
        for (k, steps) in past.iter().enumerate() {
            let now = current.clone().narrow(0, k, 1);
            slots.extend(steps.iter().map(|s| s.0.clone()));
            // The slots after the current state are never attended to.
            slots.extend(std::iter::repeat_n(now, CONTEXT - steps.len()));
        }
        let states = Tensor::cat(slots, 0).reshape([plans.len(), CONTEXT, width]);
        let actions: Vec<Vec<u32>> = past
            .iter()
            .map(|steps| steps.iter().map(|s| s.1).collect())
            .collect();
        let actions: Vec<&[u32]> = actions.iter().map(Vec::as_slice).collect();
        let lengths: Vec<usize> = past.iter().map(|steps| steps.len() + 1).collect();
        let goals = goals.select(0, task_index(plans.iter().map(|p| p.task), &self.device));
        let logits = self.model.logits(
            goals,
            states,
            action_slots(&self.space, &actions, &self.device),
            &lengths,
        );
        Ok(rows(block_softmax(logits)))
    }
}

impl Method for Pt {
    fn plan_labels(&self) -> Vec<String> {
        vec![ALL_ACTIONS.to_string()]
    }

    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()> {
        self.goals = Some(self.model.encode(&self.batch(goals.to_vec())));
        self.history.clear();
        Ok(())
    }

    fn next_actions(&mut self, plans: &[PlanView]) -> Result<Vec<Option<u32>>> {
        let current = self
            .model
            .encode(&self.batch(plans.iter().map(|p| p.current).collect()));
        let p = self.probabilities(plans, &current)?;
        let mut chosen = Vec::with_capacity(plans.len());
        for (k, plan) in plans.iter().enumerate() {
            let row = &p[k * PARTS_LEN..(k + 1) * PARTS_LEN];
            let action = part_by_part(&self.executable, row, plan.failed_here);
            if let Some(a) = action {
                let steps = self.history.entry(plan.plan).or_default();
                steps.push_back((current.clone().narrow(0, k, 1), a));
                if steps.len() >= CONTEXT {
                    steps.pop_front();
                }
            }
            chosen.push(action);
        }
        Ok(chosen)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::encoder::test_support::{house, small};
    use std::collections::HashSet;

    #[test]
    fn each_plan_keeps_its_own_last_steps_and_a_new_wave_forgets_them() {
        let device = Device::flex();
        device.seed(21);
        let mut pt = Pt::new(
            PlanTransformer::new(&small(), &device),
            NodeStats::identity(),
        );
        let (a, b) = (house(0), house(1));
        pt.begin_wave(&[&a, &b]).unwrap();
        let none = HashSet::new();
        let view = |plan, current| PlanView {
            plan,
            task: plan,
            current,
            failed_here: &none,
        };
        for round in 1..=CONTEXT + 2 {
            let chosen = pt.next_actions(&[view(0, &a), view(1, &b)]).unwrap();
            assert!(chosen.iter().all(Option::is_some));
            assert_eq!(pt.history[&0].len(), round.min(CONTEXT - 1));
            assert_eq!(pt.history[&0].back().unwrap().1, chosen[0].unwrap());
            assert_eq!(pt.history[&1].back().unwrap().1, chosen[1].unwrap());
        }
        // Plan 1 alone now: plan 0's history is left as it was.
        pt.next_actions(&[view(1, &b)]).unwrap();
        assert_eq!(pt.history[&0].len(), CONTEXT - 1);
        pt.begin_wave(&[&b]).unwrap();
        assert!(pt.history.is_empty());
    }
}
