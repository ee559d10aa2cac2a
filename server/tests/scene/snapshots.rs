//! Restored and cloned instances continue bit-identically; bad bytes are refused with a
//! reason and leave the target as it was.

use super::*;
use tal_server::scene::SnapshotError;

const PLAN: [&str; 8] = [
    "pickNplaceAonB(cube_red, box)",
    "pushTo(box, stick)",
    "changeState(fridge, open)",
    "moveTo(tray)",
    "pick(tray)",
    "drop(tray)",
    "pushTo(apple, couch)",
    "pickNplaceAonB(book, chair)",
];

#[test]
fn restore_and_clone_continue_bit_identically() {
    let mut original = Scene::new(5);
    ok(&mut original, &PLAN[..2]);
    let bytes = original.snapshot();
    let mut cloned = original.clone();
    let mut restored = Scene::new(99);
    restored.restore(&bytes).unwrap();
    assert_eq!(restored.snapshot(), bytes);
    for text in &PLAN[2..] {
        let a = act(&mut original, text);
        assert_eq!(act(&mut cloned, text), a, "{text}");
        assert_eq!(act(&mut restored, text), a, "{text}");
        let now = original.snapshot();
        assert_eq!(cloned.snapshot(), now, "clone diverged after {text}");
        assert_eq!(restored.snapshot(), now, "restore diverged after {text}");
    }
}

#[test]
fn corrupt_truncated_and_foreign_bytes_are_refused_and_change_nothing() {
    let source = Scene::new(1);
    let good = source.snapshot();
    let mut target = Scene::new(2);
    ok(&mut target, &["pickNplaceAonB(book, table2)"]);
    let before = target.snapshot();

    let mut flipped = good.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x55;
    let mut foreign_version = good.clone();
    foreign_version[8] = 9;
    let mut foreign_house = good.clone();
    foreign_house[10] ^= 1;
    type Case = (&'static str, Vec<u8>, fn(&SnapshotError) -> bool);
    let cases: Vec<Case> = vec![
        ("empty", vec![], |e| {
            matches!(e, SnapshotError::Truncated { .. })
        }),
        ("truncated header", good[..12].to_vec(), |e| {
            matches!(e, SnapshotError::Truncated { .. })
        }),
        ("truncated payload", good[..good.len() / 2].to_vec(), |e| {
            matches!(e, SnapshotError::Length { .. })
        }),
        ("a flipped byte", flipped, |e| {
            matches!(e, SnapshotError::Checksum)
        }),
        (
            "not a snapshot",
            b"PNG\x89 certainly not a tal snapshot at all".to_vec(),
            |e| matches!(e, SnapshotError::NotASnapshot),
        ),
        ("another version", foreign_version, |e| {
            matches!(e, SnapshotError::Version { found: 9 })
        }),
        ("another house", foreign_house, |e| {
            matches!(e, SnapshotError::ForeignScene { .. })
        }),
    ];
    for (what, bytes, expected) in cases {
        let err = target.restore(&bytes).expect_err(what);
        assert!(expected(&err), "{what}: got {err:?}");
        assert!(!err.to_string().is_empty());
        assert_eq!(target.snapshot(), before, "{what} changed the target");
    }
    target.restore(&good).unwrap();
    assert_eq!(target.snapshot(), good);
}

#[test]
fn a_forged_payload_with_a_valid_checksum_is_malformed_not_a_panic() {
    let good = Scene::new(1).snapshot();
    let header = 26;
    let mut forged = good[..header].to_vec();
    let payload = vec![0xFFu8; 64];
    forged[14..22].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    forged[22..26].copy_from_slice(&crc32fast_hash(&payload).to_le_bytes());
    forged.extend_from_slice(&payload);
    let err = Scene::from_snapshot(&forged).err().expect("refused");
    assert!(matches!(err, SnapshotError::Malformed(_)), "{err:?}");
}

/// CRC-32 (IEEE), so the test can forge a consistent header without the crate.
fn crc32fast_hash(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}
