//! tal-server: the house of TAL as a library.
//!
//! [`scene`] is the physics-simulated indoor scene (Rapier3d): reset with a seed, step with
//! symbolic [`scene::Action`]s, observe a [`scene::SceneGraph`], snapshot, restore and clone.
//! [`service`] hosts many scenes behind the `tal.v1` gRPC contract; the `tal-server` binary
//! runs it.
//!
//! ```
//! use tal_server::scene::{Action, Scene};
//! let mut scene = Scene::new(0);
//! let outcome = scene.step(&Action::parse("pickNplaceAonB(book, table2)").unwrap());
//! assert!(outcome.result.is_ok());
//! assert!(scene.observe().facts().contains("book On table2"));
//! ```
#![deny(missing_docs)]

pub mod scene;
pub mod service;
