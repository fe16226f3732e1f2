//! Motion: the skeleton, the 262-d training representation and its decoding to joint positions
//! and rotations, forward kinematics, and the [`Dance`] type that encoders read.
//!
//! # Layout
//! - [`dance`]: the decoded duet every encoder reads (plain data);
//! - [`skeleton`]: the SMPL joint set and `skeleton.json`;
//! - [`rotation`]: matrices, quaternions, 6D;
//! - [`kinematics`]: forward kinematics;
//! - [`representation`]: the 262-d layout, decoding (rotations from 6D or fitted to positions), encoding;
//! - [`beat_sync`]: the generated steps moved onto the music's dance beats by a smooth time warp, after the sampler;
//! - [`cleanup`]: partners pushed apart, feet on the floor and locked while planted (two-bone IK), after the sampler;
//! - [`looping`]: a duet closed into a loop (its travel taken back, its end eased into its start), before the clean-up;
//! - [`contact_metrics`]: floor, sliding, body-volume overlap and smoothness of a duet;
//! - [`body`]: the feet's soles, shared by the glTF body, the clean-up and the floor measure;
//! - [`canonical`]: heading and the canonical (yaw + floor translation) transform of pair frames.

pub mod beat_sync;
pub mod body;
pub mod canonical;
pub mod cleanup;
pub mod contact_metrics;
pub mod dance;
pub mod kinematics;
pub mod looping;
pub mod representation;
pub mod rotation;
pub mod skeleton;
#[cfg(test)]
mod test_dancers;

pub use canonical::PlanarTransform;
pub use dance::{Dance, DancerMotion, EarlyGuidance, GenerationInfo, MusicInfo, Skeleton};
pub use representation::{decode_dancer, encode_dancer, DecodeError, RotationSource};
pub use skeleton::{DuetSkeleton, SkeletonError};
