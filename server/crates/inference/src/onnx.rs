//! The ONNX Runtime backend: the only module that knows `ort`.
//!
//! ONNX Runtime is opened at run time (`load-dynamic`) from a library path, once per process
//! (`ort` allows one environment per process, hence the `OnceLock`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::TensorRef;

use crate::denoiser::{
    check_context_input, check_input, AudioContext, ContextInput, DenoiseError, Denoiser, DenoiserInput,
};
use crate::manifest::{ContextTensor, WINDOW_FRAMES};
use duodance_motion::representation::PAIR_DIMS;

/// Environment variable naming the ONNX Runtime library (ort's own convention).
pub const LIBRARY_ENV: &str = "ORT_DYLIB_PATH";
/// Where `scripts/fetch-onnxruntime.sh` puts the library, relative to the working directory.
pub const DEFAULT_LIBRARY: &str = ".ort/libonnxruntime.so";
/// The library version this build is written against (ort rc.15 = API 1.31).
pub const REQUIRED_MINOR_VERSION: u32 = 31;

#[derive(Debug, thiserror::Error, Clone)]
pub enum OnnxError {
    #[error("cannot load ONNX Runtime from {path}: {message} (run scripts/fetch-onnxruntime.sh or set {LIBRARY_ENV})")]
    Library { path: PathBuf, message: String },
    #[error("ONNX Runtime was already initialised from {first}; cannot switch to {requested}")]
    AlreadyInitialised { first: PathBuf, requested: PathBuf },
    #[error("cannot open the ONNX graph {path}: {message}")]
    Graph { path: PathBuf, message: String },
    #[error("the ONNX graph {path} does not match the manifest: {message}")]
    Signature { path: PathBuf, message: String },
}

/// The library path: an explicit one, else `$ORT_DYLIB_PATH`, else [`DEFAULT_LIBRARY`].
pub fn resolve_library(explicit: Option<&Path>) -> PathBuf {
    explicit
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os(LIBRARY_ENV).map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from(DEFAULT_LIBRARY))
}

struct Runtime {
    library: PathBuf,
    environment: Result<ort::environment::Environment, OnnxError>,
}

static RUNTIME: OnceLock<Runtime> = OnceLock::new();

/// ONNX Runtime, opened: the handle [`Model::open_denoiser`](crate::Model::open_denoiser) opens
/// sessions with, so that no `ort` type reaches a caller.
#[derive(Clone, Copy)]
pub struct OnnxRuntime {
    environment: &'static ort::environment::Environment,
}

/// Opens ONNX Runtime from `library` (once per process; later calls must name the same file).
/// A missing file, a file that is not ONNX Runtime, or a version older than 1.31 is an error,
/// not a panic.
pub fn init_runtime(library: &Path) -> Result<OnnxRuntime, OnnxError> {
    let runtime =
        RUNTIME.get_or_init(|| Runtime { library: library.to_path_buf(), environment: open_environment(library) });
    if runtime.library != library {
        return Err(OnnxError::AlreadyInitialised { first: runtime.library.clone(), requested: library.to_path_buf() });
    }
    let environment = runtime.environment.as_ref().map_err(Clone::clone)?;
    Ok(OnnxRuntime { environment })
}

fn open_environment(library: &Path) -> Result<ort::environment::Environment, OnnxError> {
    let error = |message: String| OnnxError::Library { path: library.to_path_buf(), message };
    if !library.is_file() {
        return Err(error("no such file".into()));
    }
    let builder = ort::init_from(library).map_err(|e| error(e.to_string()))?;
    builder.with_name("duodance").build().map_err(|e| error(e.to_string()))
}

/// The two graphs of a model directory (docs/contracts.md §4).
#[derive(Debug, Clone)]
pub struct GraphFiles {
    /// `audio`, `audio_mask` → the context tensors.
    pub audio_context: PathBuf,
    /// `x_t`, `timestep`, the context tensors → `x0`.
    pub denoiser: PathBuf,
}

/// A model's two sessions. Not shared: `Session::run` takes `&mut self`.
pub struct OnnxDenoiser {
    audio_context: Session,
    denoiser: Session,
    audio_dims: usize,
    context: Vec<ContextTensor>,
    context_values: Vec<usize>,
}

/// How a worker's sessions use the cores: `intra_op` threads per session, and whether those
/// threads spin between operators instead of sleeping. Spinning took 17% off the shipped model's
/// 30-second song with two threads on an idle 2-core machine (benchmarks/inference.md), but
/// spinning threads of several workers steal each other's cores, so it is on only when the pool's
/// threads fit the cores. One worker's two sessions never run at the same time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SessionThreads {
    pub intra_op: usize,
    pub spinning: bool,
}

impl SessionThreads {
    /// For a pool of `workers` workers with `intra_op` threads each on this machine's cores.
    pub fn for_pool(workers: usize, intra_op: usize) -> Self {
        let cores = std::thread::available_parallelism().map_or(1, usize::from);
        Self::for_pool_on(workers, intra_op, cores)
    }

    fn for_pool_on(workers: usize, intra_op: usize, cores: usize) -> Self {
        let intra_op = intra_op.max(1);
        SessionThreads { intra_op, spinning: intra_op > 1 && workers.max(1) * intra_op <= cores }
    }
}

impl OnnxDenoiser {
    /// Opens both graphs with `threads` and checks their inputs and outputs against the contract
    /// (§4) and the manifest's context tensors.
    pub fn open(
        runtime: OnnxRuntime,
        graphs: &GraphFiles,
        audio_dims: usize,
        context: Vec<ContextTensor>,
        threads: SessionThreads,
    ) -> Result<Self, OnnxError> {
        let window = WINDOW_FRAMES as i64;
        let context_outputs: Vec<(&str, Vec<i64>)> = context
            .iter()
            .map(|tensor| {
                (tensor.name.as_str(), std::iter::once(-1).chain(tensor.shape.iter().map(|&d| d as i64)).collect())
            })
            .collect();
        let audio_inputs = [("audio", vec![-1, window, audio_dims as i64]), ("audio_mask", vec![-1])];
        let environment = runtime.environment;
        let audio_context =
            open_session(environment, &graphs.audio_context, threads, false, &audio_inputs, &context_outputs)?;
        let mut step_inputs = vec![("x_t", vec![-1, window, PAIR_DIMS as i64]), ("timestep", vec![-1])];
        step_inputs.extend(context_outputs.iter().cloned());
        let x0 = [("x0", vec![-1, window, PAIR_DIMS as i64])];
        let denoiser = open_session(environment, &graphs.denoiser, threads, true, &step_inputs, &x0)?;
        let context_values = context.iter().map(ContextTensor::values).collect();
        Ok(OnnxDenoiser { audio_context, denoiser, audio_dims, context, context_values })
    }
}

/// One session on `graph`, its inputs and outputs checked against `inputs` and `outputs` (name,
/// shape with `-1` for the batch). `arena`: ONNX Runtime's CPU memory arena and memory pattern,
/// which keep the largest call's buffers for the next call. Right for the per-step graph (30
/// calls of the same shape per chunk); the audio-context graph runs a few calls per request, and
/// without them a 3-minute song peaked at 339 MiB instead of 379 MiB, with identical output.
fn open_session(
    environment: &ort::environment::Environment,
    graph: &Path,
    threads: SessionThreads,
    arena: bool,
    inputs: &[(&str, Vec<i64>)],
    outputs: &[(&str, Vec<i64>)],
) -> Result<Session, OnnxError> {
    let graph_error = |message: String| OnnxError::Graph { path: graph.to_path_buf(), message };
    if !graph.is_file() {
        return Err(graph_error("no such file".into()));
    }
    let option_error = |e: ort::Error<_>| graph_error(e.to_string());
    let session = Session::builder(environment)
        .map_err(|e| graph_error(e.to_string()))?
        .with_optimization_level(GraphOptimizationLevel::Level3)
        .map_err(option_error)?
        .with_intra_threads(threads.intra_op)
        .map_err(option_error)?
        .with_inter_threads(1)
        .map_err(option_error)?
        .with_intra_op_spinning(threads.spinning)
        .map_err(option_error)?
        .with_execution_providers([ort::ep::CPU::default().with_arena_allocator(arena).build()])
        .map_err(option_error)?
        .with_memory_pattern(arena)
        .map_err(option_error)?
        .commit_from_file(graph)
        .map_err(|e| graph_error(e.to_string()))?;
    let signature_error = |message: String| OnnxError::Signature { path: graph.to_path_buf(), message };
    check_outlets("input", session.inputs(), inputs).map_err(signature_error)?;
    check_outlets("output", session.outputs(), outputs).map_err(signature_error)?;
    Ok(session)
}

/// Every expected tensor is among `outlets` with a fitting shape, and there are no others.
fn check_outlets(kind: &str, outlets: &[ort::value::Outlet], expected: &[(&str, Vec<i64>)]) -> Result<(), String> {
    for (name, want) in expected {
        let outlet = outlets.iter().find(|o| o.name() == *name).ok_or(format!("no {kind} `{name}`"))?;
        check_dims(name, outlet.dtype().tensor_shape().map(|s| s.to_vec()), want)?;
    }
    match outlets.iter().find(|o| !expected.iter().any(|(name, _)| o.name() == *name)) {
        Some(extra) => Err(format!("unexpected {kind} `{}`", extra.name())),
        None => Ok(()),
    }
}

/// Fixed dims must match; a dynamic graph dim (`-1`) matches anything, and the batch dim must be
/// dynamic.
fn check_dims(name: &str, got: Option<Vec<i64>>, want: &[i64]) -> Result<(), String> {
    let got = got.ok_or(format!("`{name}` is not a tensor"))?;
    let fits = got.len() == want.len()
        && got.iter().zip(want).enumerate().all(|(i, (g, w))| if i == 0 { *g < 0 } else { *g < 0 || g == w });
    if fits {
        Ok(())
    } else {
        Err(format!("`{name}` has shape {got:?}, expected {want:?}"))
    }
}

fn backend(e: ort::Error) -> DenoiseError {
    DenoiseError::Backend(e.to_string())
}

impl Denoiser for OnnxDenoiser {
    fn audio_dims(&self) -> usize {
        self.audio_dims
    }

    fn context_values(&self) -> &[usize] {
        &self.context_values
    }

    fn encode_audio(&mut self, input: &ContextInput<'_>, context: &mut AudioContext) -> Result<(), DenoiseError> {
        check_context_input(input, self.audio_dims)?;
        let rows = input.rows();
        let audio =
            TensorRef::from_array_view(([rows, WINDOW_FRAMES, self.audio_dims], input.audio)).map_err(backend)?;
        let mask = TensorRef::from_array_view(([rows], input.audio_mask)).map_err(backend)?;
        let outputs = self.audio_context.run(ort::inputs!["audio" => audio, "audio_mask" => mask]).map_err(backend)?;
        let mut tensors = Vec::with_capacity(self.context.len());
        for tensor in &self.context {
            tensors.push(outputs[tensor.name.as_str()].try_extract_tensor::<f32>().map_err(backend)?.1);
        }
        context.extend(&tensors)
    }

    fn denoise(&mut self, input: &DenoiserInput<'_>, x0: &mut [f32]) -> Result<(), DenoiseError> {
        check_input(input, &self.context_values, x0.len())?;
        let rows = input.rows();
        let x_t = TensorRef::from_array_view(([rows, WINDOW_FRAMES, PAIR_DIMS], input.x_t)).map_err(backend)?;
        let timestep = TensorRef::from_array_view(([rows], input.timesteps)).map_err(backend)?;
        let mut inputs = ort::inputs!["x_t" => x_t, "timestep" => timestep];
        for (tensor, values) in self.context.iter().zip(&input.context.tensors) {
            let shape: Vec<usize> = std::iter::once(rows).chain(tensor.shape.iter().copied()).collect();
            let value = TensorRef::from_array_view((shape, *values)).map_err(backend)?;
            inputs.push((tensor.name.as_str().into(), value.into()));
        }
        let outputs = self.denoiser.run(inputs).map_err(backend)?;
        let (_, values) = outputs["x0"].try_extract_tensor::<f32>().map_err(backend)?;
        if values.len() != x0.len() {
            return Err(DenoiseError::Backend(format!("x0 has {} values, expected {}", values.len(), x0.len())));
        }
        x0.copy_from_slice(values);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_library_is_an_error_not_a_panic() {
        let error = open_environment(Path::new("/nonexistent/libonnxruntime.so")).unwrap_err();
        assert!(matches!(error, OnnxError::Library { .. }), "{error}");
    }

    #[test]
    fn batch_dims_must_be_dynamic_and_fixed_dims_equal() {
        assert!(check_dims("x_t", Some(vec![-1, 150, 524]), &[-1, 150, 524]).is_ok());
        assert!(check_dims("x_t", Some(vec![2, 150, 524]), &[-1, 150, 524]).is_err());
        assert!(check_dims("audio", Some(vec![-1, 150, 35]), &[-1, 150, 80]).is_err());
        assert!(check_dims("audio", None, &[-1]).is_err());
    }

    #[test]
    fn threads_spin_only_when_the_pool_fits_the_cores() {
        assert_eq!(SessionThreads::for_pool_on(1, 2, 2), SessionThreads { intra_op: 2, spinning: true });
        assert!(!SessionThreads::for_pool_on(2, 2, 2).spinning, "four spinning threads on two cores");
        assert!(!SessionThreads::for_pool_on(2, 1, 2).spinning, "one thread per session has no pool to spin");
        assert_eq!(SessionThreads::for_pool_on(1, 0, 2), SessionThreads { intra_op: 1, spinning: false });
    }
}
