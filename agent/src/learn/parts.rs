//! Actions as the models see them: four parts (action name, object 1, object 2, state), each a
//! one-hot block of the classifier's and the APN's outputs. The object-2 and state blocks have
//! a last "none" class for actions without that part (`pick` has no second object, `pushTo`
//! no state), so every action is exactly four ones and every block is a distribution.

use tal_server::scene::catalog::OBJECTS;
use tal_server::scene::{ActionKind, ActionSpace, Param, TargetState};

/// Sizes of the four blocks: 11 names, 35 objects, 35 objects + none, 4 states + none.
pub const PART_SIZES: [usize; 4] = [ActionKind::ALL.len(), OBJECTS.len(), OBJECTS.len() + 1, TargetState::ALL.len() + 1];
/// All four blocks together.
pub const PARTS_LEN: usize = PART_SIZES[0] + PART_SIZES[1] + PART_SIZES[2] + PART_SIZES[3];

/// An action's class within each block (the last class of a block is "none").
pub fn parts(space: &ActionSpace, action_id: u32) -> [usize; 4] {
    let a = space.get(action_id).expect("an id of the action space");
    let kind = ActionKind::ALL.iter().position(|&k| k == a.kind).expect("every kind is listed");
    let (no_object, no_state) = (PART_SIZES[2] - 1, PART_SIZES[3] - 1);
    let (second, state) = match a.second {
        Param::None => (no_object, no_state),
        Param::Object(t) => (t.index(), no_state),
        Param::State(s) => (no_object, s as usize),
    };
    [kind, a.object.index(), second, state]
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

/// Whether `row` (one sample's [`PARTS_LEN`] scores) puts its highest score of every block on
/// the class of `action` (as given by [`parts`]).
pub fn right_in_every_block(row: &[f32], action: [usize; 4]) -> bool {
    let mut offset = 0;
    PART_SIZES.iter().zip(action).all(|(&size, want)| {
        let block = &row[offset..offset + size];
        offset += size;
        (0..size).max_by(|&i, &j| block[i].total_cmp(&block[j])) == Some(want)
    })
}

/// The summed score of `action`'s four classes in `row`: an action's APN score.
pub fn score(row: &[f32], action: [usize; 4]) -> f32 {
    let mut offset = 0;
    PART_SIZES
        .iter()
        .zip(action)
        .map(|(&size, class)| {
            let v = row[offset + class];
            offset += size;
            v
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tal_server::scene::Action;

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
}
