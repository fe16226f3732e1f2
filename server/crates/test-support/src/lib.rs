//! Helpers shared by the tests and benches of the DuoDance crates (a `[dev-dependencies]` entry
//! only; the product never depends on it). Everything is at the crate root:
//!
//! - Paths, computed from this crate's own manifest directory, so they are the same whichever
//!   crate's test calls them:
//!   - [`repo_root`]`() -> PathBuf`: the repository root (the workspace's `Cargo.toml`).
//!   - [`fixtures`]`() -> PathBuf`: `tests/fixtures/` of the repository (`audio/`, `golden/`,
//!     `models/`, `motion/`).
//!   - [`shared_music`]`() -> PathBuf`: `../shared/music` beside the repository (real recordings
//!     and bad inputs, read-only; tests may read it, the product never does). Panics if absent.
//! - [`read_npy`]`(&Path) -> (Vec<usize>, Vec<f32>)`: a C-order `.npy` file's shape and values as
//!   f32, for the dtypes of the goldens: `<f4`, `<f2` (librosa references) and `|i1` (recorded
//!   noise). Panics on anything else.
//! - [`wav_bytes`]`(`[`WavFormat`]`, rate, channels, &[f32]) -> Vec<u8>`: a WAV file of interleaved
//!   samples in −1…1, encoded as u8, s16, s24, s32 or f32.
//! - [`relative_error`]`(&[f32], &[f32]) -> f64`: `max |got − want| / max |want|`, the parity
//!   metric of `tests/fixtures/golden/README.md`.
//! - [`UNREAL_BONE_NAMES`]: Unreal's mannequin bone names in SMPL joint order, for characters
//!   named the way a user's Unreal export is.
//!
//! ```no_run
//! use duodance_test_support::{fixtures, read_npy, relative_error, wav_bytes, WavFormat};
//! let (shape, motion) = read_npy(&fixtures().join("motion/take12_10s.npy"));
//! assert_eq!(shape, [300, 524]);
//! assert_eq!(relative_error(&motion, &motion), 0.0);
//! let tone: Vec<f32> = (0..8_000).map(|i| (i as f32 * 0.1).sin() * 0.5).collect();
//! let file = wav_bytes(WavFormat::S16, 8_000, 1, &tone);
//! assert_eq!(file.len(), 44 + 2 * tone.len());
//! ```

mod metrics;
mod npy;
mod paths;
mod wav;

pub use metrics::relative_error;
pub use npy::read_npy;
pub use paths::{fixtures, repo_root, shared_music};
pub use wav::{wav_bytes, WavFormat};

/// Unreal's mannequin bone names, in SMPL joint order (22 joints): how a character exported from
/// Unreal names its bones (the tests name our mannequin's bones so).
pub const UNREAL_BONE_NAMES: [&str; 22] = [
    "pelvis",
    "thigh_l",
    "thigh_r",
    "spine_01",
    "calf_l",
    "calf_r",
    "spine_02",
    "foot_l",
    "foot_r",
    "spine_03",
    "ball_l",
    "ball_r",
    "neck_01",
    "clavicle_l",
    "clavicle_r",
    "head",
    "upperarm_l",
    "upperarm_r",
    "lowerarm_l",
    "lowerarm_r",
    "hand_l",
    "hand_r",
];
