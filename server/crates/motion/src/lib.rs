//! Motion: the skeleton, the 262-d training representation and its decoding to joint positions
//! and rotations, forward kinematics, and the [`Dance`] type that encoders read.

pub mod dance;

pub use dance::{Dance, DancerMotion, GenerationInfo, MusicInfo, Skeleton};
