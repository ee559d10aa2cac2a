//! Candidate action generation (CAG, paper §III-C): which known actions a task needs, read off
//! the task feature F_T = AFE(s_c, s_g) as a combination of the action features F_A.
//!
//! PCA by SVD of F_A (uncentred, so that a task feature that is a sum of action features keeps
//! that sum) keeps the top `components` right singular vectors V; the index is
//! I = (F_T V)(F_A V)^+, one weight per row of F_A, and the top-i actions by weight are a
//! candidate set. `(F_A V)^+` is computed once, so an index is two products with F_T. Without
//! PCA (ablation) the index is F_T F_A^+.
//!
//! **Which rows F_A has** ([`BankReading`]). The paper's F_A holds one feature per action, the
//! mean over the training edges that executed it. Ours, by default, holds every distinct
//! training edge as its own row, and an action's weight is the largest of its edges' weights.
//! An action's feature depends on where it starts (a move's Close edges, a push's distance),
//! and a mean sits between its edges, near none; with every edge a task feature finds the one
//! it is made of. On Dataset-I's validation split (seed 0, the same AFE) this lifted CAG
//! recall@10 from 77.4 to 89.5 %. The edges' bank has rank at most 1024 (the linear
//! up-sampling's middle layer), and [`EDGE_COMPONENTS`] keeps nearly all of it: recall@10 was
//! 81.4, 86.7, 89.5, 89.6, 89.1 % at 500, 800, 1000, 1200, 1500 components (chosen there, on
//! validation; the README has the scan).

use anyhow::{Result, anyhow};
use faer::Mat;

use super::bank::Bank;

/// The paper's number of principal components, for its bank of one mean feature per action.
pub const PAPER_COMPONENTS: usize = 500;

/// Principal components for the bank of every training edge.
pub const EDGE_COMPONENTS: usize = 1000;

/// How CAG reads the action-feature bank (`eval --bank`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum BankReading {
    /// Every distinct training edge its own row, PCA to 1000 components; an action's weight is
    /// the largest of its edges' (beyond the paper).
    #[default]
    Edges,
    /// The paper's: one row per action, the mean of its edges, PCA to 500 components.
    Means,
}

/// Singular values below this fraction of the largest count as zero: through the Gram matrix
/// (below) a singular value is known to about √ε of the largest, so smaller ones are rounding.
const RELATIVE_TOLERANCE: f64 = 1e-7;

/// A candidate generator over one bank.
pub struct Cag {
    /// The known actions, ascending.
    actions: Vec<u32>,
    /// For each row of F_A, its action's position in `actions`.
    row_action: Vec<usize>,
    /// V, dim × components.
    project: Mat<f64>,
    /// (F_A V)^+ = S⁻¹ Uᵀ, components × rows.
    solve: Mat<f64>,
}

impl Cag {
    /// CAG reading `bank` as `reading` says, with that reading's PCA, or none when `pca` is
    /// false (the ablation).
    pub fn new(bank: &Bank, reading: BankReading, pca: bool) -> Result<Cag> {
        match reading {
            BankReading::Edges => Cag::with_components(bank, pca.then_some(EDGE_COMPONENTS)),
            BankReading::Means => {
                Cag::with_components(&bank.means(), pca.then_some(PAPER_COMPONENTS))
            }
        }
    }

    /// CAG over the rows of `bank` as they are, with PCA to `components` (at most the rank F_A
    /// has), or none when `components` is `None` (then the index is F_T F_A^+).
    pub fn with_components(bank: &Bank, components: Option<usize>) -> Result<Cag> {
        Ok(Cag::with_each_count(bank, &[components])?.remove(0))
    }

    /// [`Cag::with_components`] for each of `counts` over one bank: the eigendecomposition of
    /// F_A's Gram matrix, the costly part, is computed once for all of them.
    pub fn with_each_count(bank: &Bank, counts: &[Option<usize>]) -> Result<Vec<Cag>> {
        let (n, d) = (bank.actions.len(), bank.dim);
        anyhow::ensure!(n > 0 && d > 0, "the action-feature bank is empty");
        let f_a = Mat::<f64>::from_fn(n, d, |i, j| bank.features[i * d + j] as f64);
        let gram = GramEigen::of(&f_a)?;
        let mut actions = bank.actions.clone();
        actions.sort_unstable();
        actions.dedup();
        let row_action: Vec<usize> = bank
            .actions
            .iter()
            .map(|a| {
                actions
                    .binary_search(a)
                    .expect("every row's action is listed")
            })
            .collect();
        counts
            .iter()
            .map(|count| {
                let (project, solve) = gram.truncated(&f_a, count.unwrap_or(n.min(d)).max(1))?;
                Ok(Cag {
                    actions: actions.clone(),
                    row_action: row_action.clone(),
                    project,
                    solve,
                })
            })
            .collect()
    }

    /// The index for task features (`features` row-major, `rows` of them): per task, one weight
    /// per known action (in `actions` order), the largest of its rows' weights.
    fn weights(&self, features: &[f32], rows: usize) -> Vec<Vec<f64>> {
        let d = features.len() / rows.max(1);
        let f_t = Mat::<f64>::from_fn(rows, d, |i, j| features[i * d + j] as f64);
        let out = &(&f_t * &self.project) * &self.solve;
        (0..rows)
            .map(|i| {
                let mut best = vec![f64::NEG_INFINITY; self.actions.len()];
                for (r, &k) in self.row_action.iter().enumerate() {
                    best[k] = best[k].max(out[(i, r)]);
                }
                best
            })
            .collect()
    }

    /// The feature length this generator reads.
    fn dim(&self) -> usize {
        self.project.nrows()
    }

    /// The index: one weight per known action (ascending ids) for the task feature `f_t`.
    pub fn index(&self, f_t: &[f32]) -> Vec<f64> {
        self.weights(f_t, 1).remove(0)
    }

    /// The `size` known actions with the highest weights, highest first (ties: lower id first).
    pub fn candidates(&self, f_t: &[f32], size: usize) -> Vec<u32> {
        self.top(&self.index(f_t), size)
    }

    /// [`Cag::candidates`] for many task features at once (`features` row-major, one per row):
    /// two matrix products for all of them.
    pub fn candidates_many(&self, features: &[f32], size: usize) -> Vec<Vec<u32>> {
        let d = self.dim();
        if d == 0 || features.is_empty() {
            return Vec::new();
        }
        self.weights(features, features.len() / d)
            .iter()
            .map(|w| self.top(w, size))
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

/// The eigendecomposition of F_A's smaller Gram matrix (F_A F_Aᵀ, or F_Aᵀ F_A), whose
/// eigenvalues are F_A's squared singular values: for the bank of every edge (2630 × 4096 on
/// Dataset-I) that is seconds, where the SVD took most of a minute.
struct GramEigen {
    /// Whether the Gram matrix is F_A F_Aᵀ (the eigenvectors are U) or F_Aᵀ F_A (they are V).
    rows_side: bool,
    /// The eigenvectors, one per column, eigenvalues ascending.
    vectors: Mat<f64>,
    /// The singular values (the eigenvalues' roots, negatives from rounding as 0), ascending.
    singular: Vec<f64>,
}

impl GramEigen {
    fn of(f_a: &Mat<f64>) -> Result<GramEigen> {
        let rows_side = f_a.nrows() <= f_a.ncols();
        let gram = if rows_side {
            f_a * f_a.transpose()
        } else {
            f_a.transpose() * f_a
        };
        let eig = gram
            .self_adjoint_eigen(faer::Side::Lower)
            .map_err(|e| anyhow!("the eigenvectors of F_A's Gram matrix: {e:?}"))?;
        let values = eig.S().column_vector();
        Ok(GramEigen {
            rows_side,
            vectors: eig.U().to_owned(),
            singular: (0..values.nrows())
                .map(|c| values[c].max(0.0).sqrt())
                .collect(),
        })
    }

    /// F_A's top `k` singular directions (fewer where F_A has fewer above the tolerance), as V
    /// (d × k) and S⁻¹ Uᵀ (k × n): V (F_A V)^+ = V S⁻¹ Uᵀ is F_A's pseudo-inverse truncated to
    /// them.
    fn truncated(&self, f_a: &Mat<f64>, k: usize) -> Result<(Mat<f64>, Mat<f64>)> {
        let d = f_a.ncols();
        // Eigenvalues ascend: the largest singular values are the last columns.
        let largest = self.singular.last().copied().unwrap_or(0.0);
        let kept: Vec<(usize, f64)> = (0..self.singular.len())
            .rev()
            .map(|c| (c, self.singular[c]))
            .take_while(|&(_, s)| s > RELATIVE_TOLERANCE * largest && s > 0.0)
            .take(k)
            .collect();
        anyhow::ensure!(!kept.is_empty(), "the action-feature bank is all zeros");
        let vectors = &self.vectors;
        let kept_vectors = Mat::<f64>::from_fn(vectors.nrows(), kept.len(), |i, j| {
            vectors[(i, kept[j].0)] / kept[j].1
        });
        if self.rows_side {
            // The eigenvectors are U; V = F_Aᵀ U S⁻¹, and S⁻¹ Uᵀ is the scaled vectors' transpose.
            let v = f_a.transpose() * &kept_vectors;
            Ok((v, kept_vectors.transpose().to_owned()))
        } else {
            // The eigenvectors are V; S⁻¹ Uᵀ = S⁻² Vᵀ F_Aᵀ.
            let v = Mat::<f64>::from_fn(d, kept.len(), |i, j| kept_vectors[(i, j)] * kept[j].1);
            let solve = Mat::<f64>::from_fn(kept.len(), d, |i, j| kept_vectors[(j, i)] / kept[i].1)
                * f_a.transpose();
            Ok((v, solve))
        }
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
        }
    }

    #[test]
    fn a_task_that_sums_two_known_actions_puts_those_two_on_top() {
        let b = bank(40, 256);
        let f_t: Vec<f32> = b.row(3).iter().zip(b.row(27)).map(|(x, y)| x + y).collect();
        for components in [Some(PAPER_COMPONENTS), Some(40), None] {
            let cag = Cag::with_components(&b, components).unwrap();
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
        let cag = Cag::with_components(&b, Some(30)).unwrap();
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

    /// The rows of `b` relabelled so that each action has `per` edges side by side.
    fn edges_of(mut b: Bank, per: usize) -> Bank {
        b.actions = (0..b.actions.len())
            .map(|k| 10 + (k / per) as u32)
            .collect();
        b
    }

    #[test]
    fn the_paper_bank_is_each_actions_mean_edge() {
        let b = edges_of(bank(6, 8), 3);
        let m = b.means();
        assert_eq!(m.actions, vec![10, 11]);
        for (row, first) in [(0, 0), (1, 3)] {
            for j in 0..8 {
                let mean = (b.row(first)[j] + b.row(first + 1)[j] + b.row(first + 2)[j]) / 3.0;
                assert!((m.row(row)[j] - mean).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn with_every_edge_an_action_weighs_as_its_best_edge() {
        // 20 actions of 3 edges each; the task is one edge of action 14 plus one of action 22.
        let b = edges_of(bank(60, 256), 3);
        let f_t: Vec<f32> = b
            .row(13)
            .iter()
            .zip(b.row(37))
            .map(|(x, y)| x + y)
            .collect();
        let cag = Cag::new(&b, BankReading::Edges, true).unwrap();
        assert_eq!(cag.len(), 20, "one weight per action, not per edge");
        let w = cag.index(&f_t);
        assert!(
            (w[4] - 1.0).abs() < 1e-6 && (w[12] - 1.0).abs() < 1e-6,
            "{w:?}"
        );
        let mut top = cag.candidates(&f_t, 2);
        top.sort_unstable();
        assert_eq!(top, vec![14, 22]);
        // The paper's reading is the same generator over the means.
        let means = Cag::new(&b, BankReading::Means, true).unwrap();
        let direct = Cag::with_components(&b.means(), Some(PAPER_COMPONENTS)).unwrap();
        assert_eq!(means.index(&f_t), direct.index(&f_t));
        assert_eq!(means.len(), 20);
    }

    #[test]
    fn the_gram_route_gives_the_svds_pseudo_inverse_either_way_round() {
        for (n, d) in [(30, 50), (50, 30)] {
            let b = bank(n, d);
            let f_a = Mat::<f64>::from_fn(n, d, |i, j| b.features[i * d + j] as f64);
            let pinv = f_a.thin_svd().unwrap().pseudoinverse();
            let gram = GramEigen::of(&f_a).unwrap();
            let (v, solve) = gram.truncated(&f_a, n.min(d)).unwrap();
            let ours = &v * &solve;
            for i in 0..d {
                for j in 0..n {
                    assert!(
                        (ours[(i, j)] - pinv[(i, j)]).abs() < 1e-6,
                        "{n} x {d} at ({i}, {j}): {} against {}",
                        ours[(i, j)],
                        pinv[(i, j)]
                    );
                }
            }
            // Truncated: V keeps the leading directions only.
            let (v, solve) = gram.truncated(&f_a, 5).unwrap();
            assert_eq!((v.ncols(), solve.nrows()), (5, 5));
        }
    }

    #[test]
    fn each_count_from_one_decomposition_is_the_generator_built_alone() {
        let b = bank(40, 24);
        let counts = [Some(3), Some(10), None];
        let together = Cag::with_each_count(&b, &counts).unwrap();
        let f_t: Vec<f32> = (0..24).map(|j| (j as f32 * 0.37).sin()).collect();
        for (count, cag) in counts.iter().zip(&together) {
            let alone = Cag::with_components(&b, *count).unwrap();
            assert_eq!(cag.index(&f_t), alone.index(&f_t), "{count:?}");
            assert_eq!(cag.project.ncols(), alone.project.ncols());
        }
        assert_eq!(together[0].project.ncols(), 3);
        assert_ne!(together[0].index(&f_t), together[2].index(&f_t));
    }
}
