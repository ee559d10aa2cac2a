//! Actions as the models see them: four parts (action name, object 1, object 2, state), each a
//! one-hot block of the classifier's and the APN's outputs. The object-2 and state blocks have
//! a last "none" class for actions without that part (`pick` has no second object, `pushTo`
//! no state), so every action is exactly four ones and every block is a distribution.

use burn::prelude::*;
use burn::tensor::activation::{log_softmax, softmax};
use tal_vocab::catalog::OBJECTS;
use tal_vocab::{ActionKind, ActionSpace, Param, TargetState};

/// Sizes of the four blocks: 11 names, 35 objects, 35 objects + none, 4 states + none.
pub const PART_SIZES: [usize; 4] = [
    ActionKind::ALL.len(),
    OBJECTS.len(),
    OBJECTS.len() + 1,
    TargetState::ALL.len() + 1,
];
/// All four blocks together.
pub const PARTS_LEN: usize = PART_SIZES[0] + PART_SIZES[1] + PART_SIZES[2] + PART_SIZES[3];

/// An action's class within each block (the last class of a block is "none").
pub fn parts(space: &ActionSpace, action_id: u32) -> [usize; 4] {
    let a = space.get(action_id).expect("an id of the action space");
    let kind = ActionKind::ALL
        .iter()
        .position(|&k| k == a.kind)
        .expect("every kind is listed");
    let (no_object, no_state) = (PART_SIZES[2] - 1, PART_SIZES[3] - 1);
    let (second, state) = match a.second {
        Param::None => (no_object, no_state),
        Param::Object(t) => (t.index(), no_state),
        Param::State(s) => (no_object, s as usize),
    };
    [kind, a.object.index(), second, state]
}

/// Every executable action of `space` with its four parts, by ascending id.
pub fn executable_parts(space: &ActionSpace) -> Vec<(u32, [usize; 4])> {
    space
        .executable()
        .iter()
        .map(|&a| (a, parts(space, a)))
        .collect()
}

/// The concatenated one-hots of an action, [`PARTS_LEN`] numbers.
pub fn one_hot(space: &ActionSpace, action_id: u32) -> Vec<f32> {
    let mut v = vec![0.0; PARTS_LEN];
    let mut offset = 0;
    for (size, part) in PART_SIZES.iter().zip(parts(space, action_id)) {
        v[offset + part] = 1.0;
        offset += size;
    }
    v
}

/// Where each block starts in a row.
pub const PART_OFFSETS: [usize; 4] = [
    0,
    PART_SIZES[0],
    PART_SIZES[0] + PART_SIZES[1],
    PART_SIZES[0] + PART_SIZES[1] + PART_SIZES[2],
];

/// `f` applied to each block of `logits` [batch, PARTS_LEN] on its own.
fn per_block(logits: Tensor<2>, f: impl Fn(Tensor<2>) -> Tensor<2>) -> Tensor<2> {
    let blocks = PART_OFFSETS
        .iter()
        .zip(PART_SIZES)
        .map(|(&start, size)| f(logits.clone().narrow(1, start, size)))
        .collect();
    Tensor::cat(blocks, 1)
}

/// Each block's softmax: four distributions side by side.
pub fn block_softmax(logits: Tensor<2>) -> Tensor<2> {
    per_block(logits, |b| softmax(b, 1))
}

/// Each block's log-softmax.
pub fn block_log_softmax(logits: Tensor<2>) -> Tensor<2> {
    per_block(logits, |b| log_softmax(b, 1))
}

/// Whether `row` (one sample's [`PARTS_LEN`] scores) puts its highest score of every block on
/// the class of `action` (as given by [`parts`]).
pub fn right_in_every_block(row: &[f32], action: [usize; 4]) -> bool {
    right_per_block(row, action).iter().all(|&r| r)
}

/// The log of the product of `action`'s four probabilities in `row` (each floored at the
/// smallest positive f32, so that a zero does not make every such action tie).
pub fn log_product_score(row: &[f32], action: [usize; 4]) -> f32 {
    PART_OFFSETS
        .iter()
        .zip(action)
        .map(|(&offset, class)| row[offset + class].max(f32::MIN_POSITIVE).ln())
        .sum()
}

/// The summed score of `action`'s four classes in `row`: an action's APN score (all four
/// parts, the state's or its "none" included).
pub fn score(row: &[f32], action: [usize; 4]) -> f32 {
    PART_OFFSETS
        .iter()
        .zip(action)
        .map(|(&offset, class)| row[offset + class])
        .sum()
}

/// Per block, whether the row's highest score is the action's class.
pub fn right_per_block(row: &[f32], action: [usize; 4]) -> [bool; 4] {
    std::array::from_fn(|b| {
        let block = &row[PART_OFFSETS[b]..PART_OFFSETS[b] + PART_SIZES[b]];
        (0..PART_SIZES[b]).max_by(|&i, &j| block[i].total_cmp(&block[j])) == Some(action[b])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tal_vocab::Action;

    #[test]
    fn every_action_is_four_ones_with_none_for_a_missing_part() {
        let space = ActionSpace::new();
        let place = space.id_of(&Action::parse("pickNplaceAonB(book, table2)").unwrap());
        assert_eq!(parts(&space, place), [1, 8, 6, 4]);
        let open = space.id_of(&Action::parse("changeState(fridge, open)").unwrap());
        assert_eq!(parts(&space, open), [8, 3, 35, 0]);
        let pick = space.id_of(&Action::parse("pick(milk)").unwrap());
        assert_eq!(parts(&space, pick), [4, 26, 35, 4]);
        assert_eq!(PARTS_LEN, 11 + 35 + 36 + 5);
        for &id in space.executable() {
            assert_eq!(one_hot(&space, id).iter().sum::<f32>(), 4.0, "{id}");
        }
    }

    #[test]
    fn each_block_is_its_own_distribution() {
        let logits: Vec<f32> = (0..2 * PARTS_LEN)
            .map(|i| ((i * 7919) % 13) as f32 / 3.0)
            .collect();
        let logits =
            Tensor::<2>::from_data(TensorData::new(logits, [2, PARTS_LEN]), &Device::flex());
        let p = block_softmax(logits.clone())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let lp = block_log_softmax(logits)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for row in 0..2 {
            for (b, &size) in PART_SIZES.iter().enumerate() {
                let start = row * PARTS_LEN + PART_OFFSETS[b];
                let sum: f32 = p[start..start + size].iter().sum();
                assert!((sum - 1.0).abs() < 1e-5, "row {row} block {b}: {sum}");
                assert!((lp[start].exp() - p[start]).abs() < 1e-6);
            }
        }
        let mut row = vec![0.0; PARTS_LEN];
        let action = [2, 5, 35, 4];
        for b in 0..4 {
            row[PART_OFFSETS[b] + action[b]] = 1.0;
        }
        row[PART_OFFSETS[1] + 9] = 2.0;
        assert_eq!(right_per_block(&row, action), [true, false, true, true]);
        assert!(!right_in_every_block(&row, action));
        assert_eq!(score(&row, action), 4.0);
    }
}
