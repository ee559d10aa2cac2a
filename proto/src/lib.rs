//! tal-proto: the `tal.v1` wire contract, compiled from `proto/tal/v1/*.proto`.
//!
//! The .proto files are the API's documentation; this crate only makes them Rust: prost
//! messages, the tonic `House` client and server traits, and the encoded file descriptor set
//! that server reflection serves; [`client`] connects a client with the bearer token.

#![deny(missing_docs)]

pub mod client;

/// Package `tal.v1`: messages, `house_client::HouseClient`, `house_server::{House, HouseServer}`.
pub mod v1 {
    #![allow(missing_docs)]
    tonic::include_proto!("tal.v1");

    /// The encoded `FileDescriptorSet` of `tal.v1`, for tonic-reflection.
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("tal_v1_descriptor");
}
