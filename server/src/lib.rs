//! # DuoDance server
//!
//! Data flow of one request, and where each step lives:
//!
//! ```text
//! upload ─▶ http/ ─▶ pipeline ─▶ duodance-audio (decode → features → beats)
//!                              ─▶ duodance-inference (DDIM sampler on worker threads, ONNX Runtime)
//!                              ─▶ duodance-motion (262-d → joints, rotations, contacts) ─▶ Dance
//!        ◀─ http/ ◀─ duodance-export (JSON | glTF/GLB | BVH | PNG) ◀─┘
//! ```

pub mod cli;
pub mod config;
pub mod http;
pub mod pipeline;
pub mod store;
pub mod telemetry;
