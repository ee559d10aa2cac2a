//! Snapshots: a whole instance (Rapier structures, symbolic state, RNG, counters) as
//! versioned, sealed bytes. Restoring decodes into a new scene and only then replaces the
//! target, so corrupt, truncated, foreign or forged bytes leave the target exactly as it was.
//!
//! Layout: `TALSNAP\0` | format version (u16 LE) | scene fingerprint (u32 LE) | payload length
//! (u64 LE) | seal (32 bytes) | payload (bincode of serde).
//!
//! Why a seal and not a stricter decoder: a snapshot's payload is Rapier's own structures
//! (islands, broad phase, contact graph, solver parameters), whose invariants no decoder of
//! ours can check completely; a payload with a valid checksum and one changed index made
//! Rapier panic, index out of bounds, or spin for good. So the server accepts only bytes it
//! (or a server holding the same key) wrote: the seal is HMAC-SHA256 under the server's
//! [`SnapshotKey`] over the header and the payload, checked in constant time before a byte of
//! the payload is decoded. The decoder still bounds its allocations, checks the handles
//! against the catalog and sets the house's physics parameters, as defence in depth.

use std::sync::LazyLock;

use hmac::{Hmac, Mac};
use rapier3d::prelude::PhysicsWorld;
use serde::{Deserialize, Serialize};
use sha2::Sha256;

use super::catalog::{OBJECTS, ObjectId};
use super::world::{ObjectBodies, Scene, SymbolicState, set_house_parameters};

/// The first eight bytes of every snapshot.
pub const MAGIC: &[u8; 8] = b"TALSNAP\0";
/// Bumped whenever the layout changes (2: sealed instead of checksummed).
pub const FORMAT_VERSION: u16 = 2;
const SEAL_LEN: usize = 32;
const SEALED_HEADER_LEN: usize = 8 + 2 + 4 + 8;
const HEADER_LEN: usize = SEALED_HEADER_LEN + SEAL_LEN;
/// Decoding never allocates more than this.
const DECODE_LIMIT: usize = 64 << 20;
/// The shortest secret a key may be made from.
pub const MIN_KEY_BYTES: usize = 32;

/// A fingerprint of the house: the catalog, the physics parameters, the version of the rules
/// that read facts off the world ([`FACT_RULES_VERSION`]) and the settled world of seed 0 as
/// observed (so a change of shapes, solver or Rapier version that moves anything changes it
/// too). Snapshots and knowledge graphs of another house are refused.
pub static SCENE_FINGERPRINT: LazyLock<u32> = LazyLock::new(|| {
    let mut physics = PhysicsWorld::new();
    set_house_parameters(&mut physics);
    let house = format!(
        "{OBJECTS:?}|{:?}|{:?}|{FACT_RULES_VERSION}|{:?}",
        physics.gravity,
        physics.integration_parameters,
        Scene::new(0).observe()
    );
    crc32fast::hash(house.as_bytes())
});

/// The version of the rules that turn the world into facts. A change of them (which objects a
/// state says rest on which) need not show in seed 0's graph, but it changes the graphs of
/// knowledge graphs explored before, so it is part of the fingerprint. 2: supports from exact
/// contacts (2026-12-17; 1: a probe under the bounding box).
pub const FACT_RULES_VERSION: u32 = 2;

/// The secret that seals a server's snapshots. Servers that share a key accept each other's
/// snapshots (and the knowledge graphs written through them); nothing else is accepted.
#[derive(Clone)]
pub struct SnapshotKey {
    mac: Hmac<Sha256>,
}

impl std::fmt::Debug for SnapshotKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SnapshotKey(..)")
    }
}

impl SnapshotKey {
    /// A key from a secret of at least [`MIN_KEY_BYTES`] bytes.
    pub fn new(secret: &[u8]) -> Result<SnapshotKey, String> {
        if secret.len() < MIN_KEY_BYTES {
            return Err(format!(
                "a snapshot key needs at least {MIN_KEY_BYTES} bytes of secret, this one has {} (make one with `openssl rand -hex 32`)",
                secret.len()
            ));
        }
        Ok(SnapshotKey {
            mac: Hmac::new_from_slice(secret).expect("HMAC takes keys of any length"),
        })
    }

    /// A fresh random key: its snapshots restore only where this key is.
    pub fn random() -> SnapshotKey {
        SnapshotKey::new(&random_secret()).expect("32 bytes")
    }

    /// The key in a file: its text, without surrounding whitespace, is the secret.
    pub fn read(path: &std::path::Path) -> Result<SnapshotKey, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("snapshot key file {}: {e}", path.display()))?;
        SnapshotKey::new(text.trim().as_bytes())
            .map_err(|e| format!("snapshot key file {}: {e}", path.display()))
    }

    /// The MAC state over the header and the payload, for sealing or (in constant time) checking.
    fn mac(&self, header: &[u8], payload: &[u8]) -> Hmac<Sha256> {
        let mut mac = self.mac.clone();
        mac.update(header);
        mac.update(payload);
        mac
    }

    fn seal(&self, header: &[u8], payload: &[u8]) -> [u8; SEAL_LEN] {
        self.mac(header, payload).finalize().into_bytes().into()
    }

    fn verify(&self, header: &[u8], payload: &[u8], seal: &[u8]) -> bool {
        self.mac(header, payload).verify_slice(seal).is_ok()
    }
}

/// 32 bytes from the operating system's generator, as 64 hex digits (what key files hold).
pub fn random_secret() -> Vec<u8> {
    let mut raw = [0u8; 32];
    getrandom::fill(&mut raw).expect("the operating system's random generator works");
    raw.iter()
        .map(|b| format!("{b:02x}"))
        .collect::<String>()
        .into_bytes()
}

/// Why bytes could not be restored.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SnapshotError {
    /// Fewer bytes than a header.
    #[error("snapshot is truncated: {got} bytes, a header alone is {HEADER_LEN}")]
    Truncated {
        /// Bytes given.
        got: usize,
    },
    /// Not a tal snapshot.
    #[error("not a tal snapshot: the bytes do not start with TALSNAP")]
    NotASnapshot,
    /// Written by another format version.
    #[error(
        "snapshot format version {found} is not supported (this build reads version {FORMAT_VERSION}, sealed snapshots)"
    )]
    Version {
        /// The version found.
        found: u16,
    },
    /// Taken from a house built differently.
    #[error(
        "snapshot is of a different house (fingerprint {found:08x}, this build's is {expected:08x})"
    )]
    ForeignScene {
        /// The fingerprint found.
        found: u32,
        /// This build's.
        expected: u32,
    },
    /// The payload length does not match the header.
    #[error(
        "snapshot payload is {got} bytes but the header says {expected}: it was truncated or padded"
    )]
    Length {
        /// Bytes present.
        got: usize,
        /// Bytes announced.
        expected: u64,
    },
    /// The seal does not match: changed bytes, or another key.
    #[error(
        "snapshot seal does not match: the bytes were changed, or sealed by a server with another snapshot key (servers that share snapshots need the same --snapshot-key-file)"
    )]
    Seal,
    /// The payload did not decode into a consistent scene.
    #[error("snapshot payload is malformed: {0}")]
    Malformed(String),
}

#[derive(Serialize)]
struct PayloadRef<'a> {
    physics: &'a PhysicsWorld,
    bodies: &'a [ObjectBodies],
    state: &'a SymbolicState,
}

#[derive(Deserialize)]
struct Payload {
    physics: PhysicsWorld,
    bodies: Vec<ObjectBodies>,
    state: SymbolicState,
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard()
        .with_fixed_int_encoding()
        .with_limit::<DECODE_LIMIT>()
}

impl Scene {
    /// The whole instance as bytes sealed with `key`.
    pub fn snapshot(&self, key: &SnapshotKey) -> Vec<u8> {
        let payload = PayloadRef {
            physics: &self.physics,
            bodies: &self.bodies,
            state: &self.state,
        };
        let body = bincode::serde::encode_to_vec(&payload, config())
            .expect("scene state always serializes");
        let mut out = Vec::with_capacity(HEADER_LEN + body.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&SCENE_FINGERPRINT.to_le_bytes());
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        let seal = key.seal(&out, &body);
        out.extend_from_slice(&seal);
        out.extend_from_slice(&body);
        out
    }

    /// Whether two scenes hold the same world: the same bytes but for the action and tick
    /// counters. A failed action must leave the world the same in this sense.
    pub fn same_world(&self, other: &Scene) -> bool {
        let bytes = |scene: &Scene| {
            let state = SymbolicState {
                actions: 0,
                ticks: 0,
                ..scene.state.clone()
            };
            let payload = PayloadRef {
                physics: &scene.physics,
                bodies: &scene.bodies,
                state: &state,
            };
            bincode::serde::encode_to_vec(&payload, config())
                .expect("scene state always serializes")
        };
        bytes(self) == bytes(other)
    }

    /// Decodes a snapshot sealed with `key` into a new scene.
    pub fn from_snapshot(bytes: &[u8], key: &SnapshotKey) -> Result<Scene, SnapshotError> {
        if bytes.len() < HEADER_LEN {
            return Err(if bytes.len() >= 7 && !bytes.starts_with(&MAGIC[..7]) {
                SnapshotError::NotASnapshot
            } else {
                SnapshotError::Truncated { got: bytes.len() }
            });
        }
        if &bytes[..8] != MAGIC {
            return Err(SnapshotError::NotASnapshot);
        }
        let version = u16::from_le_bytes([bytes[8], bytes[9]]);
        if version != FORMAT_VERSION {
            return Err(SnapshotError::Version { found: version });
        }
        let fingerprint = u32::from_le_bytes(bytes[10..14].try_into().expect("4 bytes"));
        if fingerprint != *SCENE_FINGERPRINT {
            return Err(SnapshotError::ForeignScene {
                found: fingerprint,
                expected: *SCENE_FINGERPRINT,
            });
        }
        let expected = u64::from_le_bytes(bytes[14..22].try_into().expect("8 bytes"));
        let body = &bytes[HEADER_LEN..];
        if body.len() as u64 != expected {
            return Err(SnapshotError::Length {
                got: body.len(),
                expected,
            });
        }
        if !key.verify(
            &bytes[..SEALED_HEADER_LEN],
            body,
            &bytes[SEALED_HEADER_LEN..HEADER_LEN],
        ) {
            return Err(SnapshotError::Seal);
        }
        let (payload, used): (Payload, usize) =
            bincode::serde::decode_from_slice(body, config())
                .map_err(|e| SnapshotError::Malformed(e.to_string()))?;
        if used != body.len() {
            return Err(SnapshotError::Malformed(format!(
                "{} trailing bytes",
                body.len() - used
            )));
        }
        validate(&payload)?;
        let mut physics = payload.physics;
        // Scratch parts are skipped by serde; fresh ones are equivalent (env-server-anchors §4.1).
        physics.physics_pipeline = Default::default();
        set_house_parameters(&mut physics);
        Ok(Scene {
            physics,
            bodies: payload.bodies,
            state: payload.state,
            settled: true,
        })
    }

    /// Replaces this instance with the snapshot; on error this instance is unchanged.
    pub fn restore(&mut self, bytes: &[u8], key: &SnapshotKey) -> Result<(), SnapshotError> {
        *self = Scene::from_snapshot(bytes, key)?;
        Ok(())
    }
}

/// Checks what the seal does not: that every handle and object id points at something, so
/// no later access can panic.
fn validate(p: &Payload) -> Result<(), SnapshotError> {
    let bad = |what: String| Err(SnapshotError::Malformed(what));
    if p.bodies.len() != OBJECTS.len() {
        return bad(format!(
            "{} objects, expected {}",
            p.bodies.len(),
            OBJECTS.len()
        ));
    }
    for (i, b) in p.bodies.iter().enumerate() {
        for h in [b.main, b.door].into_iter().flatten() {
            if !p.physics.bodies.contains(h) {
                return bad(format!(
                    "object {} refers to a missing body",
                    OBJECTS[i].name
                ));
            }
        }
    }
    if let Some(i) = p.state.held.map(ObjectId::index)
        && (i >= OBJECTS.len() || p.bodies[i].main.is_none())
    {
        return bad(format!("held object {i} does not exist"));
    }
    let finite = p
        .physics
        .bodies
        .iter()
        .all(|(_, b)| b.position().is_finite())
        && p.state.robot.position.iter().all(|v| v.is_finite());
    if !finite {
        return bad("a pose is not finite".to_string());
    }
    Ok(())
}
