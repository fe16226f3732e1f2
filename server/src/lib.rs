//! # DuoDance server
//!
//! Data flow of one request, and where each step lives:
//!
//! ```text
//! upload ─▶ http/ | cli/ ─▶ duodance-engine (request resolution, given motion, worker jobs)
//!                            ─▶ duodance-audio (decode → features → beats)
//!                            ─▶ duodance-inference (DDIM sampler on worker threads, ONNX Runtime)
//!                            ─▶ duodance-motion (262-d → joints, rotations, contacts, clean-up) ─▶ Dance
//!        ◀─ http/ | cli/ ◀─ duodance-export (JSON | glTF/GLB | BVH | PNG) ◀─┘
//! ```
//!
//! This crate holds the binary's front ends (`cli/`, `http/`), the result store and the
//! configuration; generation itself is `duodance-engine`'s.

pub mod cli;
pub mod config;
pub mod http;
pub mod store;
pub mod telemetry;
