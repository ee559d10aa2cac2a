//! Snapshots: a whole instance (Rapier structures, symbolic state, RNG, counters) as
//! versioned, checksummed bytes. Restoring decodes into a new scene and only then replaces the
//! target, so corrupt, truncated or foreign bytes leave the target exactly as it was.
//!
//! Layout: `TALSNAP\0` | format version (u16 LE) | scene fingerprint (u32 LE, a CRC of the
//! catalog) | payload length (u64 LE) | payload CRC-32 (u32 LE) | payload (bincode of serde).

use std::sync::LazyLock;

use rapier3d::prelude::PhysicsWorld;
use serde::{Deserialize, Serialize};

use super::catalog::{OBJECTS, ObjectId};
use super::world::{ObjectBodies, Scene, SymbolicState};

/// The first eight bytes of every snapshot.
pub const MAGIC: &[u8; 8] = b"TALSNAP\0";
/// Bumped whenever the payload layout changes.
pub const FORMAT_VERSION: u16 = 1;
const HEADER_LEN: usize = 8 + 2 + 4 + 8 + 4;
/// Decoding never allocates more than this.
const DECODE_LIMIT: usize = 64 << 20;

/// A fingerprint of the catalog: snapshots of a differently built house are refused.
pub static SCENE_FINGERPRINT: LazyLock<u32> =
    LazyLock::new(|| crc32fast::hash(format!("{OBJECTS:?}").as_bytes()));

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
        "snapshot format version {found} is not supported (this build reads version {FORMAT_VERSION})"
    )]
    Version {
        /// The version found.
        found: u16,
    },
    /// Taken from a house built from a different catalog.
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
    /// The payload checksum does not match.
    #[error("snapshot checksum mismatch: the bytes are corrupt")]
    Checksum,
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
    /// The whole instance as bytes.
    pub fn snapshot(&self) -> Vec<u8> {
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
        out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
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

    /// Decodes a snapshot into a new scene.
    pub fn from_snapshot(bytes: &[u8]) -> Result<Scene, SnapshotError> {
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
        let crc = u32::from_le_bytes(bytes[22..26].try_into().expect("4 bytes"));
        let body = &bytes[HEADER_LEN..];
        if body.len() as u64 != expected {
            return Err(SnapshotError::Length {
                got: body.len(),
                expected,
            });
        }
        if crc32fast::hash(body) != crc {
            return Err(SnapshotError::Checksum);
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
        Ok(Scene {
            physics,
            bodies: payload.bodies,
            state: payload.state,
            settled: true,
        })
    }

    /// Replaces this instance with the snapshot; on error this instance is unchanged.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), SnapshotError> {
        *self = Scene::from_snapshot(bytes)?;
        Ok(())
    }
}

/// Checks what the checksum cannot: that every handle and object id points at something, so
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
