//! Audio front end: decode any upload, compute the model's features, find the beat.

pub mod error;

pub use error::AudioError;
