//! Meta-DT (paper §IV-B-3), the offline meta-RL baseline, zero-shot: each plan's next action is
//! read off the decision transformer's four distributions for (goal; the plan's last steps,
//! each with its return to go and the context its world model infers from the transitions
//! before it), part by part as BC and PT choose. The networks are trained by
//! `tal-agent train --model metadt` (`models/metadt.rs`).
//!
//! The method keeps each plan's history: every state it was asked about (encoded once by each
//! of the two encoders), the action chosen there and the reward that action earned. The reward
//! is Eq. 16's, as in training: progress when the state reached is closer to the goal (L1 over
//! the change-scaled features) than every state before it on the plan; a plan that reached its
//! goal has ended, so completion is never seen. The return to go starts at the training split's
//! highest (or at `eval --initial-return`) and falls by each reward.

use std::collections::{HashMap, VecDeque};

use anyhow::Result;
use burn::prelude::*;
use tal_proto::v1 as pb;
use tal_vocab::ActionSpace;

use super::bc::{ALL_ACTIONS, part_by_part, rows};
use super::{
    LoadContext, Method, MethodEntry, MethodOptions, PlanView, Variant, load_network,
    takes_no_options,
};
use crate::harness::samples::{COMPLETION_REWARD, PROGRESS_REWARD};
use crate::models::featurize::{GraphBatch, NodeStats, change_scaled, l1_distance};
use crate::models::metadt::{MetaDt, PlanStep, STEPS_BEFORE};
use crate::models::parts::{PARTS_LEN, block_softmax, executable_parts, one_hot};

/// Meta-DT in the registry.
pub const ENTRY: MethodEntry = MethodEntry {
    name: "metadt",
    about: "Meta-DT (offline meta-RL, zero-shot): a decision transformer fed the context its world model infers",
    variant,
    load,
};

fn variant(options: &MethodOptions) -> Result<Variant> {
    let mut variant = takes_no_options(
        "metadt",
        &MethodOptions {
            initial_return: None,
            ..options.clone()
        },
    )?;
    if let Some(r) = options.initial_return {
        variant.name = format!("metadt-return-{r}");
    }
    Ok(variant)
}

fn load(cx: &LoadContext) -> Result<Box<dyn Method>> {
    let (model, meta) = load_network::<MetaDt>(cx)?;
    let mut policy = MetaDtPolicy::new(model, meta.inputs);
    if let Some(r) = cx.options.initial_return {
        policy.initial_return = r as f32;
    }
    Ok(Box::new(policy))
}

/// A step a plan has taken.
struct Taken {
    /// The state, encoded by the transformer's encoder and by the context model's, [1, width].
    state: Tensor<2>,
    context_state: Tensor<2>,
    action: Vec<f32>,
    /// The reward of the action (known once the next state is seen).
    reward: f32,
    /// The return to go in that state.
    to_go: f32,
}

/// A plan's memory.
#[derive(Default)]
struct PlanMemory {
    /// Its last steps, oldest first, at most [`STEPS_BEFORE`].
    steps: VecDeque<Taken>,
    /// The smallest distance to the goal so far (Eq. 16's progress is coming below it).
    closest: Option<f32>,
    /// The return to go in the current state.
    to_go: f32,
}

/// The Meta-DT method: one plan per task, with its history.
pub struct MetaDtPolicy {
    model: MetaDt,
    inputs: NodeStats,
    device: Device,
    space: ActionSpace,
    executable: Vec<(u32, [usize; 4])>,
    /// The wave's goals encoded by both encoders, and their change-scaled features.
    goals: Option<(Tensor<2>, Tensor<2>, Vec<Vec<f32>>)>,
    memory: HashMap<usize, PlanMemory>,
    /// R̂ at a plan's first step, in Eq. 16's rewards.
    initial_return: f32,
}

impl MetaDtPolicy {
    /// The method with this network, whose inputs are standardised with `inputs`; R̂ starts at
    /// the network's [`MetaDt::target_return`].
    pub fn new(model: MetaDt, inputs: NodeStats) -> MetaDtPolicy {
        let space = ActionSpace::new();
        MetaDtPolicy {
            initial_return: model.target_return() * COMPLETION_REWARD,
            device: model.devices()[0].clone(),
            executable: executable_parts(&space),
            model,
            inputs,
            space,
            goals: None,
            memory: HashMap::new(),
        }
    }

    /// Brings each plan's memory to its current state: the reward of its last action, and the
    /// return to go now.
    fn observe(&mut self, plans: &[PlanView], goal_features: &[Vec<f32>]) {
        for p in plans {
            let distance = l1_distance(
                &change_scaled(p.current, &self.inputs),
                &goal_features[p.task],
            );
            let memory = self.memory.entry(p.plan).or_default();
            match (memory.closest, memory.steps.back_mut()) {
                (Some(closest), Some(last)) => {
                    last.reward = if distance < closest {
                        PROGRESS_REWARD
                    } else {
                        0.0
                    };
                    memory.to_go = last.to_go - last.reward;
                    memory.closest = Some(closest.min(distance));
                }
                _ => {
                    memory.closest = Some(distance);
                    memory.to_go = self.initial_return;
                }
            }
        }
    }
}

impl Method for MetaDtPolicy {
    fn plan_labels(&self) -> Vec<String> {
        vec![ALL_ACTIONS.to_string()]
    }

    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()> {
        let g = GraphBatch::tensors(goals.iter().copied(), &self.inputs, &self.device);
        self.goals = Some((
            self.model.encode(&g),
            self.model.context.encode(&g),
            goals
                .iter()
                .map(|g| change_scaled(g, &self.inputs))
                .collect(),
        ));
        self.memory.clear();
        Ok(())
    }

    fn next_actions(&mut self, plans: &[PlanView]) -> Result<Vec<Option<u32>>> {
        let (goals, context_goals, goal_features) = self
            .goals
            .clone()
            .ok_or_else(|| anyhow::anyhow!("Meta-DT: begin_wave before next_actions"))?;
        self.observe(plans, &goal_features);
        let g = GraphBatch::tensors(plans.iter().map(|p| p.current), &self.inputs, &self.device);
        let (current, context_current) = (self.model.encode(&g), self.model.context.encode(&g));
        // Every plan's past states, then the current ones, in one tensor per encoder.
        let none = PlanMemory::default();
        let memories: Vec<&PlanMemory> = plans
            .iter()
            .map(|p| self.memory.get(&p.plan).unwrap_or(&none))
            .collect();
        let past: Vec<&Taken> = memories.iter().flat_map(|m| &m.steps).collect();
        let cat = |parts: Vec<Tensor<2>>, now: Tensor<2>| {
            Tensor::cat(parts.into_iter().chain([now]).collect(), 0)
        };
        let states = cat(
            past.iter().map(|t| t.state.clone()).collect(),
            current.clone(),
        );
        let context_states = cat(
            past.iter().map(|t| t.context_state.clone()).collect(),
            context_current.clone(),
        );
        let mut row = 0;
        let plan_rows: Vec<Vec<PlanStep>> = memories
            .iter()
            .enumerate()
            .map(|(k, m)| {
                let mut steps: Vec<PlanStep> = m
                    .steps
                    .iter()
                    .map(|t| {
                        row += 1;
                        PlanStep {
                            state_row: row - 1,
                            context_row: row - 1,
                            action: &t.action,
                            reward: t.reward,
                            to_go: t.to_go,
                        }
                    })
                    .collect();
                steps.push(PlanStep {
                    state_row: past.len() + k,
                    context_row: past.len() + k,
                    action: &[],
                    reward: 0.0,
                    to_go: m.to_go,
                });
                steps
            })
            .collect();
        let index: Vec<i64> = plans.iter().map(|p| p.task as i64).collect();
        let index =
            Tensor::<1, Int>::from_data(TensorData::new(index, [plans.len()]), &self.device);
        let logits = self.model.plan_logits(
            states,
            goals.select(0, index.clone()),
            context_states,
            context_goals.select(0, index),
            &plan_rows,
        );
        let p = rows(block_softmax(logits));
        let mut chosen = Vec::with_capacity(plans.len());
        for (k, plan) in plans.iter().enumerate() {
            let action = part_by_part(
                &self.executable,
                &p[k * PARTS_LEN..(k + 1) * PARTS_LEN],
                plan.failed_here,
            );
            if let Some(a) = action {
                let memory = self.memory.entry(plan.plan).or_default();
                memory.steps.push_back(Taken {
                    state: current.clone().narrow(0, k, 1),
                    context_state: context_current.clone().narrow(0, k, 1),
                    action: one_hot(&self.space, a),
                    reward: 0.0,
                    to_go: memory.to_go,
                });
                if memory.steps.len() > STEPS_BEFORE {
                    memory.steps.pop_front();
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
    use crate::models::metadt::ContextModel;
    use std::collections::HashSet;

    #[test]
    fn each_plan_keeps_its_steps_rewards_and_return_to_go() {
        let device = Device::flex();
        device.seed(41);
        let config = small();
        let model = MetaDt::new(&config, ContextModel::new(&config, &device), 1.05, &device);
        let mut policy = MetaDtPolicy::new(model, NodeStats::identity());
        let (start, goal) = (house(0), house(1));
        policy.begin_wave(&[&goal]).unwrap();
        let none = HashSet::new();
        let view = |current| PlanView {
            plan: 0,
            task: 0,
            current,
            failed_here: &none,
        };
        // Two steps from the start, then the goal state itself: progress only on that step.
        let chosen = policy.next_actions(&[view(&start)]).unwrap();
        assert!(chosen[0].is_some());
        assert!((policy.memory[&0].to_go - 105.0).abs() < 1e-3);
        policy.next_actions(&[view(&start)]).unwrap();
        policy.next_actions(&[view(&goal)]).unwrap();
        let m = &policy.memory[&0];
        let rewards: Vec<f32> = m.steps.iter().map(|t| t.reward).collect();
        assert_eq!(rewards, vec![0.0, PROGRESS_REWARD, 0.0]);
        assert!((m.to_go - (105.0 - PROGRESS_REWARD)).abs() < 1e-3);
        for _ in 0..STEPS_BEFORE + 2 {
            policy.next_actions(&[view(&goal)]).unwrap();
        }
        assert_eq!(policy.memory[&0].steps.len(), STEPS_BEFORE);
        policy.begin_wave(&[&goal]).unwrap();
        assert!(policy.memory.is_empty());
    }

    #[test]
    fn the_initial_return_is_its_own_variant_and_only_meta_dts() {
        let plain = variant(&MethodOptions::default()).unwrap();
        assert_eq!(plain.name, "metadt");
        let r100 = MethodOptions {
            initial_return: Some(100),
            ..MethodOptions::default()
        };
        assert_eq!(variant(&r100).unwrap().name, "metadt-return-100");
        let tal = (super::super::find("tal").unwrap().variant)(&r100).unwrap_err();
        assert!(tal.to_string().contains("--initial-return"), "{tal}");
        let bc = (super::super::find("bc").unwrap().variant)(&r100).unwrap_err();
        assert!(bc.to_string().contains("--initial-return"), "{bc}");
        let mut with_tal_option = r100;
        with_tal_option.ablations.no_apn = true;
        assert!(variant(&with_tal_option).is_err());
    }
}
