//! ONNX Runtime sessions (ort with `load-dynamic`): the runtime library is found by the
//! project's own setup, never downloaded, and a missing one is an error that says how to
//! install it. One environment per process; sessions with a configurable thread count, on
//! the CPU, or on CUDA when the loaded runtime has that execution provider (the
//! onnxruntime-gpu wheel) and `UVU_DEVICE` is not `cpu` ([`device`]).

pub mod generator;
pub mod text;
pub mod tokenizer;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::environment::Environment;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use thiserror::Error;

pub use text::TextEncoder;
pub use tokenizer::{Codes, Evaluator, ModelInfo, SkeletonInput, Tokenizer};

/// Why a model could not be loaded or run.
#[derive(Debug, Error)]
pub enum ModelError {
    #[error(
        "ONNX Runtime is not available: {0}\n  install it with `bash scripts/setup-python.sh` \
         (the onnxruntime wheel in .venv), or `pip install onnxruntime` and set \
         ORT_DYLIB_PATH=.../site-packages/onnxruntime/capi/libonnxruntime.so.1.NN.N"
    )]
    NoRuntime(String),
    #[error("{path}: {message}")]
    Model { path: String, message: String },
    #[error("{0}")]
    Device(String),
}

fn model_err(path: &Path) -> impl Fn(ort::Error) -> ModelError + '_ {
    move |e| ModelError::Model {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// The folders where the project's `.venv` may be: the working directory, the repository
/// of the running executable (`target/PROFILE/uvu`), and the source tree it was built from.
fn project_roots() -> Vec<PathBuf> {
    let mut roots = vec![PathBuf::from(".")];
    if let Ok(exe) = std::env::current_exe() {
        roots.extend(exe.ancestors().nth(3).map(Path::to_path_buf));
    }
    roots.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    roots
}

/// The ONNX Runtime library: `ORT_DYLIB_PATH`, else the onnxruntime wheel's
/// `libonnxruntime.so.*` in the project's `.venv`.
pub fn runtime_library() -> Result<PathBuf, ModelError> {
    runtime_library_at(std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from))
}

/// [`runtime_library`] with `explicit` standing for `ORT_DYLIB_PATH`.
pub fn runtime_library_at(explicit: Option<PathBuf>) -> Result<PathBuf, ModelError> {
    if let Some(path) = explicit {
        if path.is_file() {
            return Ok(path);
        }
        return Err(ModelError::NoRuntime(format!(
            "ORT_DYLIB_PATH={} is not a file",
            path.display()
        )));
    }
    for root in project_roots() {
        let Ok(libs) = std::fs::read_dir(root.join(".venv/lib")) else {
            continue;
        };
        for python in libs.flatten() {
            let capi = python.path().join("site-packages/onnxruntime/capi");
            let Ok(files) = std::fs::read_dir(&capi) else {
                continue;
            };
            let mut found: Vec<PathBuf> = files
                .flatten()
                .map(|f| f.path())
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("libonnxruntime.so"))
                })
                .collect();
            found.sort();
            if let Some(lib) = found.pop() {
                return Ok(lib);
            }
        }
    }
    Err(ModelError::NoRuntime(
        "no ORT_DYLIB_PATH and no .venv/lib/python*/site-packages/onnxruntime/capi/libonnxruntime.so*"
            .into(),
    ))
}

/// The process's ONNX Runtime environment, created on first use.
pub fn environment() -> Result<&'static Environment, ModelError> {
    static ENV: OnceLock<Result<Environment, String>> = OnceLock::new();
    ENV.get_or_init(|| {
        let lib = runtime_library().map_err(|e| e.to_string())?;
        let builder = ort::init_from(&lib).map_err(|e| match e {
            ort::LoadDynamicError::Dlopen { error, path } => {
                format!("cannot load {}: {error}", path.display())
            }
            other => other.to_string(),
        });
        builder
            .and_then(|b| b.with_name("uvu").build().map_err(|e| e.to_string()))
            .map_err(|e| ModelError::NoRuntime(e).to_string())
    })
    .as_ref()
    .map_err(|e| ModelError::NoRuntime(e.clone()))
}

/// Where sessions run: `UVU_DEVICE` is `cpu`, `cuda` (an error when the loaded runtime
/// has no CUDA execution provider) or `auto` (the default: CUDA when it has one).
pub fn device() -> Result<&'static str, ModelError> {
    use ort::ep::ExecutionProvider as _;
    environment()?;
    let wanted = std::env::var("UVU_DEVICE").unwrap_or_else(|_| "auto".into());
    let cuda = ort::ep::CUDA::is_available().unwrap_or(false);
    match (wanted.as_str(), cuda) {
        ("cpu", _) | ("auto", false) => Ok("cpu"),
        ("cuda" | "auto", true) => Ok("cuda"),
        ("cuda", false) => Err(ModelError::Device(
            "UVU_DEVICE=cuda, but the loaded ONNX Runtime has no CUDA execution provider \
             (install onnxruntime-gpu in .venv, or point ORT_DYLIB_PATH at its library)"
                .into(),
        )),
        (other, _) => Err(ModelError::Device(format!(
            "UVU_DEVICE={other}: expected cpu, cuda or auto"
        ))),
    }
}

/// A session of the ONNX file at `path` on [`device`], all graph optimizations on,
/// `threads` intra-op threads (0: the runtime's default, one per core).
pub fn session(path: &Path, threads: usize) -> Result<Session, ModelError> {
    let env = environment()?;
    let on_cuda = device()? == "cuda";
    let err = model_err(path);
    let builder = Session::builder(env)
        .map_err(&err)?
        .with_optimization_level(GraphOptimizationLevel::All)
        .map_err(|e| err(e.into()))?;
    let mut builder = if threads > 0 {
        builder
            .with_intra_threads(threads)
            .map_err(|e| err(e.into()))?
    } else {
        builder
    };
    if on_cuda {
        builder = builder
            .with_execution_providers([ort::ep::CUDA::default().build().error_on_failure()])
            .map_err(|e| err(e.into()))?;
    }
    if !path.is_file() {
        return Err(ModelError::Model {
            path: path.display().to_string(),
            message: "no such ONNX file".into(),
        });
    }
    builder.commit_from_file(path).map_err(err)
}
