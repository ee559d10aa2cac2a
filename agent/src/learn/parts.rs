//! Actions as the models see them: four parts (action name, object 1, object 2, state), each a
//! one-hot block of the classifier's and the APN's outputs. A part the action does not have
//! (the second object of `pick`, the state of `pushTo`) is an all-zero block.

use tal_server::scene::catalog::OBJECTS;
use tal_server::scene::{ActionKind, ActionSpace, Param, TargetState};

/// Sizes of the four blocks: 11 names, 35 objects, 35 objects, 4 states.
pub const PART_SIZES: [usize; 4] = [ActionKind::ALL.len(), OBJECTS.len(), OBJECTS.len(), TargetState::ALL.len()];
/// All four blocks together.
pub const PARTS_LEN: usize = PART_SIZES[0] + PART_SIZES[1] + PART_SIZES[2] + PART_SIZES[3];

/// An action's index within each block (`None` where it has no such part).
pub fn parts(space: &ActionSpace, action_id: u32) -> [Option<usize>; 4] {
    let a = space.get(action_id).expect("an id of the action space");
    let kind = ActionKind::ALL.iter().position(|&k| k == a.kind).expect("every kind is listed");
    let (second, state) = match a.second {
        Param::None => (None, None),
        Param::Object(t) => (Some(t.index()), None),
        Param::State(s) => (None, Some(s as usize)),
    };
    [Some(kind), Some(a.object.index()), second, state]
}

/// The concatenated one-hots of an action, [`PARTS_LEN`] numbers.
pub fn one_hot(space: &ActionSpace, action_id: u32) -> Vec<f32> {
    let mut v = vec![0.0; PARTS_LEN];
    let mut offset = 0;
    for (size, part) in PART_SIZES.iter().zip(parts(space, action_id)) {
        if let Some(i) = part {
            v[offset + i] = 1.0;
        }
        offset += size;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use tal_server::scene::Action;

    #[test]
    fn every_action_has_a_name_and_an_object_and_at_most_one_second_part() {
        let space = ActionSpace::new();
        let place = space.id_of(&Action::parse("pickNplaceAonB(book, table2)").unwrap());
        assert_eq!(parts(&space, place), [Some(1), Some(8), Some(6), None]);
        let open = space.id_of(&Action::parse("changeState(fridge, open)").unwrap());
        assert_eq!(parts(&space, open), [Some(8), Some(3), None, Some(0)]);
        for &id in space.executable() {
            let v = one_hot(&space, id);
            let ones = v.iter().filter(|&&x| x == 1.0).count();
            assert!(ones == 2 || ones == 3, "{id}");
        }
    }
}
