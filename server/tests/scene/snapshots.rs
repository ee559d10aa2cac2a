//! Restored and cloned instances continue bit-identically; bad, foreign and forged bytes are
//! refused with a reason and leave the target as it was.

use super::*;
use hmac::{Hmac, Mac};
use tal_server::scene::SnapshotError;
use tal_server::scene::snapshot::SnapshotKey;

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
    let bytes = original.snapshot(&key());
    let mut cloned = original.clone();
    let mut restored = Scene::new(99);
    restored.restore(&bytes, &key()).unwrap();
    assert_eq!(restored.snapshot(&key()), bytes);
    for text in &PLAN[2..] {
        let a = act(&mut original, text);
        assert_eq!(act(&mut cloned, text), a, "{text}");
        assert_eq!(act(&mut restored, text), a, "{text}");
        let now = original.snapshot(&key());
        assert_eq!(cloned.snapshot(&key()), now, "clone diverged after {text}");
        assert_eq!(
            restored.snapshot(&key()),
            now,
            "restore diverged after {text}"
        );
    }
}

#[test]
fn corrupt_truncated_and_foreign_bytes_are_refused_and_change_nothing() {
    let source = Scene::new(1);
    let good = source.snapshot(&key());
    let mut target = Scene::new(2);
    ok(&mut target, &["pickNplaceAonB(book, table2)"]);
    let before = target.snapshot(&key());

    let mut flipped = good.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x55;
    let mut foreign_version = good.clone();
    foreign_version[8] = 9;
    let other_key = source.snapshot(&SnapshotKey::new(&[7u8; 32]).unwrap());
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
            matches!(e, SnapshotError::Seal)
        }),
        ("sealed with another key", other_key, |e| {
            matches!(e, SnapshotError::Seal)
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
        let err = target.restore(&bytes, &key()).expect_err(what);
        assert!(expected(&err), "{what}: got {err:?}");
        assert!(!err.to_string().is_empty());
        assert_eq!(target.snapshot(&key()), before, "{what} changed the target");
    }
    target.restore(&good, &key()).unwrap();
    assert_eq!(target.snapshot(&key()), good);
}

/// The header of `good` with a new payload, its length fixed and sealed with `secret`: what
/// someone who knows the layout (it is public) but maybe not the key can make.
fn forge(good: &[u8], payload: &[u8], secret: &[u8]) -> Vec<u8> {
    let (sealed_header, header) = (22, 54);
    let mut forged = good[..header].to_vec();
    forged[14..22].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    let mut mac = Hmac::<sha2::Sha256>::new_from_slice(secret).unwrap();
    mac.update(&forged[..sealed_header]);
    mac.update(payload);
    forged[sealed_header..header].copy_from_slice(&mac.finalize().into_bytes());
    forged.extend_from_slice(payload);
    forged
}

#[test]
fn a_changed_body_with_a_consistent_header_is_refused_unread() {
    // The attack the old checksum let through: a valid body with a few changed bytes and every
    // header field recomputed. Without the key the seal cannot be made.
    let good = Scene::new(1).snapshot(&key());
    let mut body = good[54..].to_vec();
    for i in (0..body.len()).step_by(997) {
        body[i] ^= 0xA5;
    }
    let err = Scene::from_snapshot(
        &forge(&good, &body, b"a guess at the key, 32 bytes long"),
        &key(),
    )
    .err()
    .expect("refused");
    assert_eq!(err, SnapshotError::Seal);
}

#[test]
fn a_sealed_but_garbled_payload_is_malformed_not_a_panic() {
    // Defence in depth: even bytes sealed with the right key are decoded with bounds.
    let good = Scene::new(1).snapshot(&key());
    for payload in [
        vec![0xFFu8; 64],
        vec![0u8; 3],
        good[54..good.len() - 9].to_vec(),
    ] {
        let err = Scene::from_snapshot(&forge(&good, &payload, TEST_SECRET), &key())
            .err()
            .expect("refused");
        assert!(matches!(err, SnapshotError::Malformed(_)), "{err:?}");
    }
}

#[test]
fn keys_need_enough_secret_and_read_from_files() {
    assert!(
        SnapshotKey::new(b"short")
            .unwrap_err()
            .contains("at least 32 bytes")
    );
    let dir = std::env::temp_dir().join(format!("tal-key-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("snapshot.key");
    std::fs::write(&file, [TEST_SECRET, b"\n"].concat()).unwrap();
    let from_file = SnapshotKey::read(&file).unwrap();
    let scene = Scene::new(2);
    // The file's trailing newline is not part of the secret: both keys seal alike.
    assert_eq!(scene.snapshot(&from_file), scene.snapshot(&key()));
    let missing = SnapshotKey::read(&dir.join("absent.key")).unwrap_err();
    assert!(missing.contains("absent.key"), "{missing}");
    std::fs::remove_dir_all(&dir).unwrap();
}
