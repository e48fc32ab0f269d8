//! ONNX Runtime through `ort` (`load-dynamic`): one environment per process, models loaded once.
//!
//! The shared library comes from `ORT_DYLIB_PATH` (set by `deploy/fetch-models.sh`, which takes
//! it from the PyPI `onnxruntime` wheel). Models come from a model folder
//! (`SOCRATES_MODELS` or `--models`); a missing file is reported by name at start-up.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use ort::session::Session;

/// Why models could not be loaded.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ModelError {
    #[error("ONNX Runtime library not found: set ORT_DYLIB_PATH (run `eval \"$(deploy/fetch-models.sh)\"`)")]
    NoRuntime,
    #[error("could not load ONNX Runtime from {path}: {message}")]
    Runtime { path: PathBuf, message: String },
    #[error("no model folder: set SOCRATES_MODELS or pass --models")]
    NoModelDir,
    #[error("model file {0} is missing")]
    MissingModel(PathBuf),
    #[error("could not load model {path}: {message}")]
    Load { path: PathBuf, message: String },
    #[error("model {model} failed: {message}")]
    Inference { model: &'static str, message: String },
}

static ENVIRONMENT: OnceLock<Result<ort::environment::Environment, ModelError>> = OnceLock::new();

/// The process-wide ONNX Runtime environment, loading the library on first use.
pub fn environment() -> Result<&'static ort::environment::Environment, ModelError> {
    ENVIRONMENT
        .get_or_init(|| {
            let path = std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from).ok_or(ModelError::NoRuntime)?;
            if !path.exists() {
                return Err(ModelError::Runtime { path, message: "file does not exist".into() });
            }
            let builder = ort::init_from(&path)
                .map_err(|e| ModelError::Runtime { path: path.clone(), message: e.to_string() })?;
            #[cfg(feature = "cuda")]
            let builder = builder.with_execution_providers([ort::ep::CUDA::default().build()]);
            builder.build().map_err(|e| ModelError::Runtime { path, message: e.to_string() })
        })
        .as_ref()
        .map_err(Clone::clone)
}

/// Wall time during which at least one ONNX Runtime run was in flight in this process (the
/// union of the runs' intervals, so runs that overlap on several threads count once): with a
/// pipelined batch, the time *outside* ONNX Runtime is the wall time minus this.
pub fn ort_busy_time() -> Duration {
    ACTIVITY.lock().map_or(Duration::ZERO, |a| a.busy + a.since.map_or(Duration::ZERO, |t| t.elapsed()))
}

#[derive(Debug)]
struct Activity {
    in_flight: usize,
    /// When the current busy stretch began (`None` while idle).
    since: Option<Instant>,
    busy: Duration,
}

static ACTIVITY: Mutex<Activity> = Mutex::new(Activity { in_flight: 0, since: None, busy: Duration::ZERO });

/// Marks one run in flight until dropped (a failed run still ends its stretch).
struct InFlight;

impl InFlight {
    fn begin() -> Self {
        if let Ok(mut a) = ACTIVITY.lock() {
            if a.in_flight == 0 {
                a.since = Some(Instant::now());
            }
            a.in_flight += 1;
        }
        InFlight
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        if let Ok(mut a) = ACTIVITY.lock() {
            a.in_flight = a.in_flight.saturating_sub(1);
            if a.in_flight == 0 {
                if let Some(t) = a.since.take() {
                    a.busy += t.elapsed();
                }
            }
        }
    }
}

/// The model folder from `SOCRATES_MODELS`.
pub fn model_dir_from_env() -> Result<PathBuf, ModelError> {
    std::env::var_os("SOCRATES_MODELS").map(PathBuf::from).ok_or(ModelError::NoModelDir)
}

/// A loaded model. `ort` sessions need `&mut` to run: a model holds one or more sessions of
/// the same file, each behind a mutex, so a pipelined batch runs as many frames through it at
/// once as it has sessions (more wait their turn).
#[derive(Debug)]
pub struct Model {
    pub name: &'static str,
    sessions: Vec<Mutex<Session>>,
    /// Time spent inside ONNX Runtime's `run`, nanoseconds (for the benchmark's "outside ORT").
    ort_nanos: AtomicU64,
}

impl Model {
    /// Loads `dir/file` with `threads` intra-op threads (one session).
    pub fn load(dir: &Path, file: &str, name: &'static str, threads: usize) -> Result<Self, ModelError> {
        Self::load_pool(dir, file, name, threads, 1)
    }

    /// Loads `copies` sessions of `dir/file`, each with `threads` intra-op threads.
    pub fn load_pool(
        dir: &Path,
        file: &str,
        name: &'static str,
        threads: usize,
        copies: usize,
    ) -> Result<Self, ModelError> {
        let path = dir.join(file);
        if !path.exists() {
            return Err(ModelError::MissingModel(path));
        }
        let env = environment()?;
        let load = |e: &dyn std::fmt::Display| ModelError::Load { path: path.clone(), message: e.to_string() };
        let sessions = (0..copies.max(1))
            .map(|_| {
                Session::builder(env)
                    .map_err(|e| load(&e))?
                    .with_intra_threads(threads.max(1))
                    .map_err(|e| load(&e))?
                    // Each session has its own pool; spinning workers of one model's pool would
                    // take the cores from the pre- and post-processing (and the next model)
                    // between runs.
                    .with_intra_op_spinning(false)
                    .map_err(|e| load(&e))?
                    .commit_from_file(&path)
                    .map(Mutex::new)
                    .map_err(|e| load(&e))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { name, sessions, ort_nanos: AtomicU64::new(0) })
    }

    /// Sessions of this model (frames it can run at once).
    pub fn sessions(&self) -> usize {
        self.sessions.len()
    }

    /// A free session if there is one, else the first (waiting for it).
    fn session(&self) -> Result<std::sync::MutexGuard<'_, Session>, ModelError> {
        for s in &self.sessions {
            if let Ok(guard) = s.try_lock() {
                return Ok(guard);
            }
        }
        self.sessions
            .first()
            .ok_or(ModelError::Inference { model: self.name, message: "no session".into() })?
            .lock()
            .map_err(|_| ModelError::Inference { model: self.name, message: "poisoned".into() })
    }

    /// Total time spent inside ONNX Runtime so far.
    pub fn ort_time(&self) -> Duration {
        Duration::from_nanos(self.ort_nanos.load(Ordering::Relaxed))
    }

    /// Runs the model on two named i64 inputs (token ids and attention mask) and returns the
    /// named f32 outputs, flattened.
    pub fn run_i64_pair(
        &self,
        inputs: [(&str, ndarray::ArrayD<i64>); 2],
        outputs: &[&str],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        self.run_i64(Vec::from(inputs), outputs)
    }

    /// Runs the model on named i64 inputs (text models: ids, masks, segment ids) and returns the
    /// named f32 outputs, flattened.
    pub fn run_i64(
        &self,
        inputs: Vec<(&str, ndarray::ArrayD<i64>)>,
        outputs: &[&str],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        let fail = |e: ort::Error| ModelError::Inference { model: self.name, message: e.to_string() };
        let tensors = inputs
            .into_iter()
            .map(|(name, a)| Ok((name, ort::session::SessionInputValue::from(ort::value::Tensor::from_array(a)?))))
            .collect::<Result<Vec<_>, ort::Error>>()
            .map_err(fail)?;
        let mut session = self.session()?;
        let started = Instant::now();
        let result = {
            let _in_flight = InFlight::begin();
            session.run(tensors).map_err(fail)?
        };
        self.ort_nanos.fetch_add(started.elapsed().as_nanos() as u64, Ordering::Relaxed);
        extract(self.name, &result, outputs)
    }

    /// Runs the model on one named f32 input and returns the named f32 outputs, flattened.
    pub fn run(
        &self,
        input_name: &str,
        input: ndarray::ArrayD<f32>,
        outputs: &[&str],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        let fail = |e: ort::Error| ModelError::Inference { model: self.name, message: e.to_string() };
        let tensor = ort::value::Tensor::from_array(input).map_err(fail)?;
        let mut session = self.session()?;
        let started = Instant::now();
        let result = {
            let _in_flight = InFlight::begin();
            session.run(ort::inputs![input_name => tensor]).map_err(fail)?
        };
        self.ort_nanos.fetch_add(started.elapsed().as_nanos() as u64, Ordering::Relaxed);
        extract(self.name, &result, outputs)
    }
}

fn extract(
    model: &'static str,
    result: &ort::session::SessionOutputs<'_>,
    outputs: &[&str],
) -> Result<Vec<Vec<f32>>, ModelError> {
    outputs
        .iter()
        .map(|name| {
            let value = result
                .get(*name)
                .ok_or_else(|| ModelError::Inference { model, message: format!("no output {name}") })?;
            let (_, data) = value
                .try_extract_tensor::<f32>()
                .map_err(|e| ModelError::Inference { model, message: e.to_string() })?;
            Ok(data.to_vec())
        })
        .collect()
}
