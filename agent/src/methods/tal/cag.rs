//! Candidate action generation (CAG, paper §III-C): which known actions a task needs, read off
//! the task feature F_T = AFE(s_c, s_g) as a combination of the action features F_A.
//!
//! PCA by SVD of F_A (uncentred, so that a task feature that is a sum of action features keeps
//! that sum) keeps the top `components` right singular vectors V; the index is
//! I = (F_T V)(F_A V)^+, one weight per known action, and the top-i actions by weight are a
//! candidate set. `V (F_A V)^+` is computed once, so an index is one product with F_T. Without
//! PCA (ablation) the index is F_T F_A^+.

use anyhow::{Result, anyhow};
use faer::Mat;

use super::bank::Bank;

/// The paper's number of principal components.
pub const PAPER_COMPONENTS: usize = 500;

/// A candidate generator over one bank.
pub struct Cag {
    actions: Vec<u32>,
    /// dim × actions: F_T times this is the index.
    map: Mat<f64>,
}

impl Cag {
    /// PCA to `components` (at most the rank F_A has), or none when `components` is `None`.
    pub fn new(bank: &Bank, components: Option<usize>) -> Result<Cag> {
        let (n, d) = (bank.actions.len(), bank.dim);
        anyhow::ensure!(n > 0 && d > 0, "the action-feature bank is empty");
        let f_a = Mat::<f64>::from_fn(n, d, |i, j| bank.features[i * d + j] as f64);
        let map = match components {
            None => f_a
                .thin_svd()
                .map_err(|e| anyhow!("SVD of F_A: {e:?}"))?
                .pseudoinverse(),
            Some(k) => {
                let svd = f_a.thin_svd().map_err(|e| anyhow!("SVD of F_A: {e:?}"))?;
                let k = k.min(n).min(d).max(1);
                let v = svd.V().subcols(0, k).to_owned();
                let projected = &f_a * &v;
                let pinv = projected
                    .thin_svd()
                    .map_err(|e| anyhow!("SVD of F_A V: {e:?}"))?
                    .pseudoinverse();
                &v * &pinv
            }
        };
        Ok(Cag {
            actions: bank.actions.clone(),
            map,
        })
    }

    /// The index: one weight per known action (in the bank's order) for the task feature `f_t`.
    pub fn index(&self, f_t: &[f32]) -> Vec<f64> {
        let d = self.map.nrows();
        let row = Mat::<f64>::from_fn(1, d, |_, j| f_t[j] as f64);
        let out = &row * &self.map;
        (0..self.actions.len()).map(|k| out[(0, k)]).collect()
    }

    /// The `size` known actions with the highest weights, highest first (ties: lower id first).
    pub fn candidates(&self, f_t: &[f32], size: usize) -> Vec<u32> {
        self.top(&self.index(f_t), size)
    }

    /// [`Cag::candidates`] for many task features at once (`features` row-major, one per row):
    /// one matrix product for all of them.
    pub fn candidates_many(&self, features: &[f32], size: usize) -> Vec<Vec<u32>> {
        let d = self.map.nrows();
        if d == 0 || features.is_empty() {
            return Vec::new();
        }
        let rows = features.len() / d;
        let f_t = Mat::<f64>::from_fn(rows, d, |i, j| features[i * d + j] as f64);
        let out = &f_t * &self.map;
        (0..rows)
            .map(|i| {
                self.top(
                    &(0..self.actions.len())
                        .map(|k| out[(i, k)])
                        .collect::<Vec<f64>>(),
                    size,
                )
            })
            .collect()
    }

    fn top(&self, weights: &[f64], size: usize) -> Vec<u32> {
        let mut order: Vec<usize> = (0..self.actions.len()).collect();
        order.sort_by(|&a, &b| {
            weights[b]
                .total_cmp(&weights[a])
                .then(self.actions[a].cmp(&self.actions[b]))
        });
        order
            .into_iter()
            .take(size)
            .map(|k| self.actions[k])
            .collect()
    }

    /// Known actions.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether no action is known.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::methods::tal::bank::BANK_VERSION;

    /// `n` random-ish action features of `dim` numbers for actions 10, 11, ...
    fn bank(n: usize, dim: usize) -> Bank {
        let mut rng = tal_vocab::rng::SceneRng::new(7);
        Bank {
            format_version: BANK_VERSION,
            actions: (10..10 + n as u32).collect(),
            dim,
            features: (0..n * dim).map(|_| rng.uniform().max(0.0)).collect(),
            edges: vec![1; n],
        }
    }

    #[test]
    fn a_task_that_sums_two_known_actions_puts_those_two_on_top() {
        let b = bank(40, 256);
        let f_t: Vec<f32> = b.row(3).iter().zip(b.row(27)).map(|(x, y)| x + y).collect();
        for components in [Some(PAPER_COMPONENTS), Some(40), None] {
            let cag = Cag::new(&b, components).unwrap();
            let top = cag.candidates(&f_t, 2);
            assert!(
                top.contains(&13) && top.contains(&37),
                "{components:?}: {top:?}"
            );
            let w = cag.index(&f_t);
            assert!(
                (w[3] - 1.0).abs() < 1e-6 && (w[27] - 1.0).abs() < 1e-6,
                "{components:?}: {} {}",
                w[3],
                w[27]
            );
            assert!(
                w.iter()
                    .enumerate()
                    .filter(|&(k, _)| k != 3 && k != 27)
                    .all(|(_, x)| x.abs() < 1e-6)
            );
        }
    }

    #[test]
    fn a_weighted_mixture_ranks_its_parts_by_weight_and_sets_nest() {
        let b = bank(30, 128);
        let f_t: Vec<f32> = (0..128)
            .map(|j| 0.5 * b.row(4)[j] + 2.0 * b.row(9)[j] + 1.0 * b.row(20)[j])
            .collect();
        let cag = Cag::new(&b, Some(30)).unwrap();
        assert_eq!(cag.candidates(&f_t, 3), vec![19, 30, 14]);
        let ten = cag.candidates(&f_t, 10);
        assert_eq!(
            &ten[..3],
            &[19, 30, 14],
            "a larger set starts with the smaller one"
        );
        let other: Vec<f32> = b.row(7).to_vec();
        let many = cag.candidates_many(&[f_t.clone(), other.clone()].concat(), 10);
        assert_eq!(
            many,
            vec![ten, cag.candidates(&other, 10)],
            "many at once, the same as one at a time"
        );
        assert_eq!(cag.len(), 30);
    }
}
