//! The revision of what the pipeline makes of a request.

/// Revision of what the pipeline makes of a request: decoding, features, sampler, clean-up and
/// encoders. Hashed into every result key, so a change that alters the dance for the same
/// request is never answered from results the old code stored.
///
/// The golden fixtures (`tests/fixtures/`: the Python reference's features and sampler outputs,
/// the tiny test model, the motion fixtures) are the outputs both sides are pinned to; they change
/// whenever the pipeline's output does. `tests/pipeline_revision.rs` fails while
/// their sha256 differs from [`PIPELINE_GOLDENS_SHA256`]: bump the revision and record the new
/// sum. A Rust-only change to the output (the clean-up, an encoder) bumps it by hand.
pub const PIPELINE_REVISION: u32 = 9;
/// sha256 of the golden fixtures at [`PIPELINE_REVISION`] (how it is computed:
/// `tests/pipeline_revision.rs` of this crate).
pub const PIPELINE_GOLDENS_SHA256: &str = "d3f294ece5fc11eec7881d1b71a010cd32c3aa4b691720b3ddcf948a381ce918";
