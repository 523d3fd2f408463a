//! The Gymnasium bridge: `gym:ID` environments run by Python worker processes.
//!
//! [`GymEnvs::start`] starts a worker (`python -c` a bootstrap that runs the driver
//! [`DRIVER`], embedded from `efs-env/python/efs_gym_driver.py`), shakes hands with it and checks the spaces; it is
//! then an [`EnvSource`] like the native environments. Each batch of a rollout takes an idle
//! worker, or starts one: at most one per concurrent batch, so the number of workers follows
//! the thread count. Every batch makes fresh instances, `gymnasium.make(ID, **kwargs)`, one
//! per episode, and episode `i` is `reset(seed=S+i)` in its own instance, so the results do
//! not depend on how many workers there are or which ran what.
//!
//! # Protocol (version 2)
//!
//! The binary and a worker exchange frames over the worker's stdin and stdout: a `u32`
//! little-endian length, then that many bytes of payload. A payload is a tag byte and a body.
//! All numbers are little-endian.
//!
//! | request | body | reply | body |
//! |---|---|---|---|
//! | `H` | JSON `{protocol, id, kwargs, imports, teacher}` | `h` | JSON: `observation_space`, `action_space` (`kind`, `repr`, `shape`, `dtype`, `n`, `start`, `low`, `high`), `max_episode_steps`, `obs_names`, `action_names`, `versions` (`python`, `gymnasium`, `numpy`) |
//! | `R` | `u32 n`, `n × u64` seeds | `r` | `n × dim × f64` first observations |
//! | `S` | `u32 m`, `m × u32` slots, `m × i64` actions | `s` | `m × dim × f64` observations, `m × f64` rewards, `m × u8` flags (1 terminated, 2 truncated) |
//! | `C` | `u32 m`, `m × u32` slots, `m × k × f64` commands | `s` | as for `S` |
//! | `P` | `u32 m`, `m × dim × f64` observations | `p` | `u32 k`, `m × k × f64` teacher scores |
//! | `Q` | — | — | the worker exits |
//!
//! Any request may instead get `E` with a JSON body `{kind, message, traceback}`. An `R`
//! closes the worker's previous instances. Actions are indices `0..n`; the driver adds the
//! space's `start`. A `Box` of `k` actions (shape `(k,)`, finite bounds) is stepped with
//! `C`: each command, `k` binary64 values, is passed to `env.step` as a float64 array,
//! whatever the space's dtype (see [`EnvBatch::step_commands`] for why). The worker's stderr is kept (its last lines name a crash); anything the
//! user's code prints goes there too, never into the frames.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::source::{EnvBatch, EnvSource, EnvSpec};
use crate::{EnvError, StepResult};

/// The worker's Python source, handed to the interpreter by `bootstrap()`.
pub const DRIVER: &str = include_str!("../../python/efs_gym_driver.py");

/// The environment variable that carries [`DRIVER`] to a worker.
const DRIVER_VAR: &str = "EFS_GYM_DRIVER";

/// The worker's command line, `python -c` and this: it runs [`DRIVER`] from
/// [`DRIVER_VAR`] (removed at once, so the user's code does not inherit it), so that `ps`
/// shows one short line and tracebacks name `efs_gym_driver.py`.
fn bootstrap() -> String {
    format!(
        "# efs-codegen Gymnasium worker (its driver: efs-env/python/efs_gym_driver.py)\n\
         import os\n\
         exec(compile(os.environ.pop({DRIVER_VAR:?}), 'efs_gym_driver.py', 'exec'))\n"
    )
}

/// The protocol version of [`DRIVER`].
pub const PROTOCOL: u64 = 2;

/// The prefix of a bridged environment id.
pub const PREFIX: &str = "gym:";

/// The native ports and the Gymnasium environments they reproduce bit for bit (the
/// continuous ones for float64 commands, which is what the bridge passes).
const TWINS: [(&str, &str); 5] = [
    ("cartpole", "gym:CartPole-v1"),
    ("acrobot", "gym:Acrobot-v1"),
    ("mountaincar", "gym:MountainCar-v0"),
    ("pendulum", "gym:Pendulum-v1"),
    ("mountaincar-continuous", "gym:MountainCarContinuous-v0"),
];

/// The Gymnasium environment a native port reproduces bit for bit (`cartpole` is
/// `gym:CartPole-v1`), if any.
pub fn twin(native: &str) -> Option<&'static str> {
    TWINS.iter().find(|(n, _)| *n == native).map(|&(_, g)| g)
}

/// The native port of a Gymnasium environment ([`twin`]'s inverse): `gym:CartPole-v1` is
/// `cartpole`. The per-environment defaults of the pipeline follow it, so that a twin
/// derives what its port derives.
pub fn native_twin(gym: &str) -> Option<&'static str> {
    TWINS.iter().find(|(_, g)| *g == gym).map(|&(n, _)| n)
}

/// The highest return of a native port's twin made with no keyword argument but the step
/// limit (CartPole: one per step), as the port knows it; else unknown.
fn twin_max_return(opts: &GymOptions, max_steps: usize) -> Option<f64> {
    let native = native_twin(&format!("{PREFIX}{}", opts.id))?;
    if opts.kwargs.keys().any(|k| k != "max_episode_steps") {
        return None;
    }
    let o = crate::EnvOptions {
        max_steps: Some(max_steps),
        ..Default::default()
    };
    crate::make(native, &o).ok()?.max_return()
}

/// The most episodes a worker steps per message.
pub const MAX_GYM_BATCH: usize = 256;

/// The default of [`GymOptions::timeout`].
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(60);

/// How to start and talk to the workers of a `gym:ID` environment.
#[derive(Debug, Clone, PartialEq)]
pub struct GymOptions {
    /// The Gymnasium id (without `gym:`).
    pub id: String,
    /// Keyword arguments of `gymnasium.make` (a JSON object).
    pub kwargs: serde_json::Map<String, Value>,
    /// Modules or files the worker imports first (they register the user's environments).
    pub imports: Vec<String>,
    /// The interpreter.
    pub python: PathBuf,
    /// How long a worker may take to answer one request.
    pub timeout: Duration,
    /// Observation names to use instead of the environment's.
    pub obs_names: Option<Vec<String>>,
    /// Action names to use instead of the environment's.
    pub action_names: Option<Vec<String>>,
}

impl GymOptions {
    /// Options for `id` (with or without `gym:`): no kwargs or imports, the interpreter
    /// [`default_python`], the timeout [`DEFAULT_TIMEOUT`].
    pub fn new(id: &str) -> GymOptions {
        GymOptions {
            id: id.strip_prefix(PREFIX).unwrap_or(id).to_string(),
            kwargs: serde_json::Map::new(),
            imports: Vec::new(),
            python: default_python(),
            timeout: DEFAULT_TIMEOUT,
            obs_names: None,
            action_names: None,
        }
    }
}

/// The interpreter: `$EFS_PYTHON` if set and not empty, else `python3`.
pub fn default_python() -> PathBuf {
    match std::env::var_os("EFS_PYTHON") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => PathBuf::from("python3"),
    }
}

/// What the worker said of the environment in the handshake.
#[derive(Debug, Clone, PartialEq)]
pub struct Handshake {
    /// The environment's spec, as the bridge serves it.
    pub spec: EnvSpec,
    /// The observation space, as Python prints it.
    pub observation_space: String,
    /// The action space, as Python prints it.
    pub action_space: String,
    /// The Python version.
    pub python: String,
    /// The gymnasium version.
    pub gymnasium: String,
    /// The numpy version.
    pub numpy: String,
}

/// The last bytes of a worker's stderr that are kept.
const STDERR_TAIL: usize = 4096;

/// One worker process.
struct Worker {
    child: Child,
    stdin: Option<ChildStdin>,
    frames: Receiver<std::io::Result<Vec<u8>>>,
    stderr: Arc<Mutex<VecDeque<u8>>>,
    timeout: Duration,
    label: String,
    /// The slot (index in the request) an `E` reply to a step named, if any.
    failed_at: Option<usize>,
}

fn bridge(msg: String) -> EnvError {
    EnvError::Bridge(msg)
}

impl Worker {
    fn spawn(opts: &GymOptions) -> Result<Worker, EnvError> {
        let label = format!("{PREFIX}{}", opts.id);
        let mut child = Command::new(&opts.python)
            .arg("-c")
            .arg(bootstrap())
            .env(DRIVER_VAR, DRIVER)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .env("PYTHONUNBUFFERED", "1")
            .spawn()
            .map_err(|e| {
                bridge(format!(
                    "{label}: cannot start the Python interpreter `{}`: {e} (choose one with \
                     --python PATH or the environment variable EFS_PYTHON)",
                    opts.python.display()
                ))
            })?;
        let stdin = child.stdin.take();
        let mut stdout = std::io::BufReader::with_capacity(
            1 << 16,
            child.stdout.take().expect("stdout is piped"),
        );
        let mut err_pipe = child.stderr.take().expect("stderr is piped");
        let (tx, frames) = mpsc::channel();
        std::thread::spawn(move || {
            loop {
                let mut head = [0u8; 4];
                let r = stdout.read_exact(&mut head).and_then(|()| {
                    let mut body = vec![0u8; u32::from_le_bytes(head) as usize];
                    stdout.read_exact(&mut body).map(|()| body)
                });
                let end = r.is_err();
                if tx.send(r).is_err() || end {
                    return;
                }
            }
        });
        let stderr = Arc::new(Mutex::new(VecDeque::new()));
        let tail = Arc::clone(&stderr);
        std::thread::spawn(move || {
            let mut buf = [0u8; 1024];
            while let Ok(n) = err_pipe.read(&mut buf) {
                if n == 0 {
                    return;
                }
                let mut t = tail.lock().unwrap_or_else(|p| p.into_inner());
                t.extend(&buf[..n]);
                let extra = t.len().saturating_sub(STDERR_TAIL);
                t.drain(..extra);
            }
        });
        Ok(Worker {
            child,
            stdin,
            frames,
            stderr,
            timeout: opts.timeout,
            label,
            failed_at: None,
        })
    }

    /// The last lines the worker wrote to stderr (at most a few).
    fn stderr_tail(&self) -> String {
        let t = self.stderr.lock().unwrap_or_else(|p| p.into_inner());
        let text = String::from_utf8_lossy(&t.iter().copied().collect::<Vec<u8>>()).into_owned();
        let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
        lines[lines.len().saturating_sub(5)..].join("\n")
    }

    /// Why the worker stopped answering: its exit status and stderr tail.
    fn died(&mut self) -> EnvError {
        let deadline = Instant::now() + Duration::from_secs(2);
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break Some(s),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                _ => break None,
            }
        };
        // Let the stderr reader drain what the worker wrote last.
        std::thread::sleep(Duration::from_millis(50));
        let tail = self.stderr_tail();
        let status = status.map_or("did not exit".to_string(), |s| s.to_string());
        bridge(format!(
            "{}: the worker process died ({status}){}",
            self.label,
            if tail.is_empty() {
                String::new()
            } else {
                format!("; its stderr ends:\n{tail}")
            }
        ))
    }

    /// Sends `tag body` and waits for the reply tagged `want`.
    fn call(&mut self, tag: u8, body: &[u8], want: u8) -> Result<Vec<u8>, EnvError> {
        let len = u32::try_from(body.len() + 1)
            .map_err(|_| bridge(format!("{}: a request too large to send", self.label)))?;
        // One write per frame: one system call.
        let mut frame = Vec::with_capacity(body.len() + 5);
        frame.extend(len.to_le_bytes());
        frame.push(tag);
        frame.extend_from_slice(body);
        let sent = match self.stdin.as_mut() {
            Some(w) => w.write_all(&frame).and_then(|()| w.flush()),
            None => Err(std::io::ErrorKind::BrokenPipe.into()),
        };
        if sent.is_err() {
            return Err(self.died());
        }
        let reply = match self.frames.recv_timeout(self.timeout) {
            Ok(Ok(r)) => r,
            Ok(Err(_)) | Err(RecvTimeoutError::Disconnected) => return Err(self.died()),
            Err(RecvTimeoutError::Timeout) => {
                let _ = self.child.kill();
                return Err(bridge(format!(
                    "{}: the worker did not answer within {:.1} s (a step that hangs? raise \
                     --env-timeout)",
                    self.label,
                    self.timeout.as_secs_f64()
                )));
            }
        };
        match reply.first() {
            Some(&t) if t == want => Ok(reply[1..].to_vec()),
            Some(b'E') => Err(self.failure(&reply[1..])),
            _ => Err(bridge(format!(
                "{}: the worker broke the protocol (expected a `{}` reply)",
                self.label, want as char
            ))),
        }
    }

    /// The error an `E` reply reports.
    fn failure(&mut self, body: &[u8]) -> EnvError {
        let v: Value = serde_json::from_slice(body).unwrap_or(Value::Null);
        self.failed_at = v["index"].as_u64().map(|i| i as usize);
        let kind = v["kind"].as_str().unwrap_or("internal");
        let message = v["message"].as_str().unwrap_or("(no message)");
        let label = &self.label;
        bridge(match kind {
            "gymnasium-missing" => format!(
                "{label}: the interpreter cannot import gymnasium ({message}); install it into \
                 that interpreter, e.g. `python3 -m pip install gymnasium==1.4.0`, or choose \
                 another one with --python PATH or EFS_PYTHON"
            ),
            "numpy-missing" => format!(
                "{label}: the interpreter cannot import numpy ({message}); install gymnasium \
                 (it brings numpy): `python3 -m pip install gymnasium==1.4.0`"
            ),
            "make" => format!("{label}: gymnasium.make failed: {message}"),
            "teacher" => format!("{label}: {message}"),
            "import" => format!("{label}: {message}"),
            "action" => format!("{label}: the environment refuses an action: {message}"),
            "observation" => format!("{label}: {message}"),
            _ => format!("{label}: {message}"),
        })
    }

    /// The handshake, loading the user's teacher `MODULE:CALLABLE` too when given.
    fn hello_with(
        &mut self,
        opts: &GymOptions,
        teacher: Option<&str>,
    ) -> Result<Handshake, EnvError> {
        let req = json!({
            "protocol": PROTOCOL,
            "id": opts.id,
            "kwargs": opts.kwargs,
            "imports": opts.imports,
            "teacher": teacher,
        });
        let reply = self.call(b'H', req.to_string().as_bytes(), b'h')?;
        let v: Value = serde_json::from_slice(&reply)
            .map_err(|e| bridge(format!("{}: an unreadable handshake: {e}", self.label)))?;
        handshake(&self.label, &v, opts)
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        if let Some(mut w) = self.stdin.take() {
            let _ = w.write_all(&1u32.to_le_bytes());
            let _ = w.write_all(b"Q");
        }
        let deadline = Instant::now() + Duration::from_millis(500);
        loop {
            match self.child.try_wait() {
                Ok(Some(_)) => return,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(2))
                }
                _ => break,
            }
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `name` made a safe identifier: ASCII letters, digits and `_`, not starting with a digit.
pub fn safe_name(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    s
}

/// Names from the user, else the environment, else `prefix0..`: `n` of them, made safe and
/// distinct.
fn names(
    label: &str,
    what: &str,
    given: Option<&[String]>,
    n: usize,
    prefix: &str,
) -> Result<Vec<String>, EnvError> {
    let names: Vec<String> = match given {
        Some(g) if g.len() != n => {
            return Err(bridge(format!(
                "{label}: {} {what} names for {n} {what}s",
                g.len()
            )));
        }
        Some(g) => g.iter().map(|s| safe_name(s)).collect(),
        None => (0..n).map(|i| format!("{prefix}{i}")).collect(),
    };
    let mut seen = std::collections::BTreeSet::new();
    for s in &names {
        if !seen.insert(s.as_str()) {
            return Err(bridge(format!(
                "{label}: the {what} name `{s}` appears twice"
            )));
        }
    }
    Ok(names)
}

fn strings(v: &Value) -> Option<Vec<String>> {
    v.as_array()?
        .iter()
        .map(|s| s.as_str().map(str::to_string))
        .collect()
}

/// Continuous actions' `[low, high]` per component.
type Bounds = Vec<[f64; 2]>;

/// The actions of a handshake's action space: `Discrete(n)`, `n ≥ 2` (the number of
/// actions, no bounds), or a 1-D float `Box` of `k` commands with finite bounds (`k` and
/// the bounds).
fn action_space(label: &str, act: &Value) -> Result<(usize, Option<Bounds>), EnvError> {
    let repr = act["repr"].as_str().unwrap_or("?");
    if act["kind"] == "Discrete" {
        let n = act["n"].as_u64().unwrap_or(0) as usize;
        if n < 2 {
            return Err(bridge(format!(
                "{label}: the action space {repr} has fewer than two actions"
            )));
        }
        return Ok((n, None));
    }
    let shape: Vec<u64> = act["shape"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_u64).collect())
        .unwrap_or_default();
    let float = act["dtype"]
        .as_str()
        .is_some_and(|d| d.starts_with("float"));
    if act["kind"] != "Box" || shape.len() != 1 || shape[0] == 0 || !float {
        return Err(bridge(format!(
            "{label}: the action space {repr} is not supported: efs-codegen takes Discrete(n) \
             actions or a 1-D float Box of commands"
        )));
    }
    let k = shape[0] as usize;
    // The driver sends a non-finite bound as the string "inf", "-inf" or "nan".
    let side = |key: &str| -> Vec<Option<f64>> {
        act[key]
            .as_array()
            .map(|a| a.iter().map(Value::as_f64).collect())
            .unwrap_or_default()
    };
    let (low, high) = (side("low"), side("high"));
    let finite =
        |v: &[Option<f64>]| v.len() == k && v.iter().all(|x| x.is_some_and(f64::is_finite));
    if !finite(&low) || !finite(&high) {
        return Err(bridge(format!(
            "{label}: the action space {repr} has bounds that are not finite (low {}, high {}): \
             a controller clips its commands to finite bounds (wrap the environment, e.g. in \
             gymnasium.wrappers.ClipAction over a Box with finite bounds)",
            act["low"], act["high"]
        )));
    }
    let bounds: Vec<[f64; 2]> = low
        .iter()
        .zip(&high)
        .map(|(l, h)| [l.unwrap_or_default(), h.unwrap_or_default()])
        .collect();
    if bounds.iter().any(|[l, h]| l > h) {
        return Err(bridge(format!(
            "{label}: the action space {repr} has a low bound above its high bound"
        )));
    }
    Ok((k, Some(bounds)))
}

/// Checks the handshake's spaces: a 1-D float `Box` of observations, `Discrete` actions or a
/// 1-D float `Box` of commands with finite bounds ([`action_space`]), and a step limit.
fn handshake(label: &str, v: &Value, opts: &GymOptions) -> Result<Handshake, EnvError> {
    let obs = &v["observation_space"];
    let act = &v["action_space"];
    let repr = |s: &Value| s["repr"].as_str().unwrap_or("?").to_string();
    let shape: Vec<u64> = obs["shape"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_u64).collect())
        .unwrap_or_default();
    let float = obs["dtype"]
        .as_str()
        .is_some_and(|d| d.starts_with("float"));
    if obs["kind"] != "Box" || shape.len() != 1 || !float {
        return Err(bridge(format!(
            "{label}: the observation space {} is not supported: efs-codegen takes a 1-D \
             float Box of observations",
            repr(obs)
        )));
    }
    let (n, action_bounds) = action_space(label, act)?;
    let max_steps = v["max_episode_steps"]
        .as_u64()
        .filter(|&m| m > 0)
        .ok_or_else(|| {
            bridge(format!(
                "{label}: the environment has no step limit (spec.max_episode_steps is None); \
             give one: --env-kwargs '{{\"max_episode_steps\": 1000}}'"
            ))
        })? as usize;
    let dim = shape[0] as usize;
    let own_obs = strings(&v["obs_names"]).filter(|s| s.len() == dim);
    let own_act = strings(&v["action_names"]).filter(|s| s.len() == n);
    let obs_names = names(
        label,
        "observation",
        opts.obs_names.as_deref().or(own_obs.as_deref()),
        dim,
        "obs",
    )?;
    let action_names = names(
        label,
        "action",
        opts.action_names.as_deref().or(own_act.as_deref()),
        n,
        "a",
    )?;
    let version = |k: &str| v["versions"][k].as_str().unwrap_or("?").to_string();
    Ok(Handshake {
        spec: EnvSpec {
            id: format!("{PREFIX}{}", opts.id),
            obs_names,
            action_names,
            action_bounds,
            max_steps,
            max_return: twin_max_return(opts, max_steps),
        },
        observation_space: repr(obs),
        action_space: repr(act),
        python: version("python"),
        gymnasium: version("gymnasium"),
        numpy: version("numpy"),
    })
}

/// Workers started alike (the environment of `opts`, with the Python teacher `teacher`
/// loaded if any): the idle ones, and the first one's handshake, which every later worker
/// must repeat.
struct Pool {
    opts: GymOptions,
    teacher: Option<String>,
    hello: Handshake,
    idle: Mutex<Vec<Worker>>,
}

impl Pool {
    fn start(opts: &GymOptions, teacher: Option<&str>) -> Result<Pool, EnvError> {
        let mut w = Worker::spawn(opts)?;
        let hello = w.hello_with(opts, teacher)?;
        Ok(Pool {
            opts: opts.clone(),
            teacher: teacher.map(str::to_string),
            hello,
            idle: Mutex::new(vec![w]),
        })
    }

    /// An idle worker, or a new one.
    fn take(&self) -> Result<Worker, EnvError> {
        if let Some(w) = self.idle().pop() {
            return Ok(w);
        }
        let mut w = Worker::spawn(&self.opts)?;
        let hello = w.hello_with(&self.opts, self.teacher.as_deref())?;
        if hello.spec != self.hello.spec {
            return Err(bridge(format!(
                "{}: a second worker saw another environment ({:?}, not {:?})",
                w.label, hello.spec, self.hello.spec
            )));
        }
        Ok(w)
    }

    /// Returns a worker that answered its last request.
    fn put(&self, w: Worker) {
        self.idle().push(w);
    }

    fn idle(&self) -> std::sync::MutexGuard<'_, Vec<Worker>> {
        self.idle.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// A `gym:ID` environment served by worker processes ([module docs](self)).
pub struct GymEnvs {
    pool: Pool,
}

impl std::fmt::Debug for GymEnvs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GymEnvs")
            .field("opts", &self.pool.opts)
            .field("hello", &self.pool.hello)
            .finish()
    }
}

impl GymEnvs {
    /// Starts a first worker and checks the environment: the interpreter starts, gymnasium
    /// imports, the imports run, `make` succeeds, and the spaces are supported.
    pub fn start(opts: &GymOptions) -> Result<GymEnvs, EnvError> {
        Ok(GymEnvs {
            pool: Pool::start(opts, None)?,
        })
    }

    /// The handshake of the first worker.
    pub fn handshake(&self) -> &Handshake {
        &self.pool.hello
    }

    /// The options the workers were started with.
    pub fn options(&self) -> &GymOptions {
        &self.pool.opts
    }

    /// How many workers are idle (all of them between rollouts).
    pub fn workers(&self) -> usize {
        self.pool.idle().len()
    }
}

impl EnvSource for GymEnvs {
    fn spec(&self) -> &EnvSpec {
        &self.pool.hello.spec
    }

    /// One batch per thread (at most [`MAX_GYM_BATCH`] episodes): a step of a batch is one
    /// round trip to a worker.
    fn batch_size(&self, episodes: usize) -> usize {
        episodes
            .div_ceil(rayon::current_num_threads().max(1))
            .clamp(1, MAX_GYM_BATCH)
    }

    fn batch(&self, count: usize) -> Result<Box<dyn EnvBatch + '_>, EnvError> {
        Ok(Box::new(GymBatch {
            envs: self,
            worker: Some(self.pool.take()?),
            count,
            dim: self.pool.hello.spec.obs_dim(),
            n_actions: self.pool.hello.spec.n_actions(),
            failed: None,
            failed_index: None,
            buf: Vec::new(),
        }))
    }
}

/// One batch's worker; it goes back to the idle workers when the batch ends, unless it
/// failed.
struct GymBatch<'a> {
    envs: &'a GymEnvs,
    worker: Option<Worker>,
    count: usize,
    dim: usize,
    n_actions: usize,
    /// The error that ended the batch's worker: every later call fails with it.
    failed: Option<EnvError>,
    /// The slot the failing step named (once).
    failed_index: Option<usize>,
    buf: Vec<u8>,
}

impl GymBatch<'_> {
    fn call(&mut self, tag: u8, want: u8) -> Result<Vec<u8>, EnvError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        let w = self
            .worker
            .as_mut()
            .expect("a batch has its worker until it fails");
        let r = w.call(tag, &self.buf, want);
        if let Err(e) = &r {
            self.failed_index = w.failed_at;
            self.failed = Some(e.clone());
            self.worker = None;
        }
        r
    }

    fn check_obs(
        &mut self,
        obs: &[f64],
        what: &dyn Fn(usize) -> String,
    ) -> Result<(), (usize, EnvError)> {
        for (k, row) in obs.chunks_exact(self.dim.max(1)).enumerate() {
            if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                let e = bridge(format!(
                    "{}: {} gave a non-finite observation ({} = {})",
                    self.envs.pool.hello.spec.id,
                    what(k),
                    self.envs.pool.hello.spec.obs_names[j],
                    row[j]
                ));
                self.failed = Some(e.clone());
                self.worker = None;
                return Err((k, e));
            }
        }
        Ok(())
    }
}

fn f64s(bytes: &[u8], out: &mut [f64]) {
    for (o, b) in out.iter_mut().zip(bytes.chunks_exact(8)) {
        *o = f64::from_le_bytes(b.try_into().expect("8 bytes"));
    }
}

impl EnvBatch for GymBatch<'_> {
    fn len(&self) -> usize {
        self.count
    }

    fn reset(&mut self, seeds: &[u64], obs: &mut [f64]) -> Result<(), EnvError> {
        let n = seeds.len();
        self.count = n;
        self.buf.clear();
        self.buf.extend((n as u32).to_le_bytes());
        for s in seeds {
            self.buf.extend(s.to_le_bytes());
        }
        let reply = self.call(b'R', b'r')?;
        let want = n * self.dim * 8;
        if reply.len() != want {
            return Err(bridge(format!(
                "{}: a reset reply of {} bytes, expected {want}",
                self.envs.pool.hello.spec.id,
                reply.len()
            )));
        }
        f64s(&reply, &mut obs[..n * self.dim]);
        self.check_obs(&obs[..n * self.dim], &|k| {
            format!("reset(seed={})", seeds[k])
        })
        .map_err(|(_, e)| e)
    }

    fn step(
        &mut self,
        slots: &[usize],
        actions: &[usize],
        obs: &mut [f64],
        out: &mut [StepResult],
    ) -> Result<(), (usize, EnvError)> {
        let spec = &self.envs.pool.hello.spec;
        if spec.is_continuous() {
            return Err((
                0,
                EnvError::NeedsCommand {
                    env: spec.id.clone(),
                },
            ));
        }
        if let Some(k) = actions.iter().position(|&a| a >= self.n_actions) {
            return Err((
                k,
                EnvError::BadAction {
                    action: actions[k],
                    n_actions: self.n_actions,
                },
            ));
        }
        self.buf.clear();
        self.buf.extend((slots.len() as u32).to_le_bytes());
        for &s in slots {
            self.buf.extend((s as u32).to_le_bytes());
        }
        for &a in actions {
            self.buf.extend((a as i64).to_le_bytes());
        }
        self.stepped(b'S', slots, obs, out, &|k| {
            format!("step({}) in slot {}", actions[k], slots[k])
        })
    }

    /// The commands go to the worker as binary64 and on to `env.step` as a float64 array of
    /// shape `(k,)`, whatever the action space's dtype: neither rounded to the space's
    /// float32 (Pendulum-v1's, MountainCarContinuous-v0's) nor clipped, since Gymnasium's
    /// `Box` does not check a step's action and these environments clip and compute in
    /// float64 with it, which is what the native ports reproduce bit for bit
    /// (`tests/reference/golden/continuous_control/README.md`). A float32 array would
    /// round each command and make Pendulum's `0.001·u²` a float32 product.
    fn step_commands(
        &mut self,
        slots: &[usize],
        commands: &[f64],
        obs: &mut [f64],
        out: &mut [StepResult],
    ) -> Result<(), (usize, EnvError)> {
        let spec = &self.envs.pool.hello.spec;
        if !spec.is_continuous() {
            return Err((
                0,
                EnvError::NeedsAction {
                    env: spec.id.clone(),
                },
            ));
        }
        let k = self.n_actions;
        if commands.len() != slots.len() * k {
            return Err((
                0,
                EnvError::BadCommand {
                    env: spec.id.clone(),
                    expected: k,
                    got: commands.len() / slots.len().max(1),
                },
            ));
        }
        self.buf.clear();
        self.buf.extend((slots.len() as u32).to_le_bytes());
        for &s in slots {
            self.buf.extend((s as u32).to_le_bytes());
        }
        for c in commands {
            self.buf.extend(c.to_le_bytes());
        }
        self.stepped(b'C', slots, obs, out, &|j| {
            format!(
                "step({:?}) in slot {}",
                &commands[j * k..(j + 1) * k],
                slots[j]
            )
        })
    }
}

impl GymBatch<'_> {
    /// Sends the step request in `buf` (tag `tag`) and reads the `s` reply of `slots` into
    /// `obs` and `out`; `label(k)` names slot `k`'s step in an error.
    fn stepped(
        &mut self,
        tag: u8,
        slots: &[usize],
        obs: &mut [f64],
        out: &mut [StepResult],
        label: &dyn Fn(usize) -> String,
    ) -> Result<(), (usize, EnvError)> {
        let m = slots.len();
        let reply = match self.call(tag, b's') {
            Ok(r) => r,
            Err(e) => return Err((self.failed_index.take().unwrap_or(0), e)),
        };
        let d = self.dim;
        if reply.len() != m * (d * 8 + 9) {
            return Err((
                0,
                bridge(format!(
                    "{}: a step reply of {} bytes, expected {}",
                    self.envs.pool.hello.spec.id,
                    reply.len(),
                    m * (d * 8 + 9)
                )),
            ));
        }
        f64s(&reply[..m * d * 8], &mut obs[..m * d]);
        let rewards = &reply[m * d * 8..m * (d + 1) * 8];
        let flags = &reply[m * (d + 1) * 8..];
        for k in 0..m {
            let reward = f64::from_le_bytes(rewards[k * 8..k * 8 + 8].try_into().expect("8 bytes"));
            out[k] = StepResult {
                reward,
                terminated: flags[k] & 1 != 0,
                truncated: flags[k] & 2 != 0,
            };
        }
        self.check_obs(&obs[..m * d], label)
    }
}

impl Drop for GymBatch<'_> {
    fn drop(&mut self) {
        if let Some(w) = self.worker.take() {
            self.envs.pool.put(w);
        }
    }
}

/// A teacher written in Python, `python:MODULE:CALLABLE`: a function from a batch of
/// observations (`numpy` array `(m, dim)`) to a batch of scores (`(m, actions)`), run in
/// bridge workers of its own that import the user's code as the environment's do. Nothing
/// runs it but a command line that names it.
pub struct PyScorer {
    callable: String,
    pool: Pool,
}

impl std::fmt::Debug for PyScorer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PyScorer")
            .field("callable", &self.callable)
            .finish()
    }
}

impl PyScorer {
    /// Starts a worker for the environment of `opts` with the teacher `callable`
    /// (`MODULE:CALLABLE`, the module a name or a `.py` file) loaded.
    pub fn start(opts: &GymOptions, callable: &str) -> Result<PyScorer, EnvError> {
        Ok(PyScorer {
            callable: callable.to_string(),
            pool: Pool::start(opts, Some(callable))?,
        })
    }

    /// The environment the teacher was loaded with.
    pub fn spec(&self) -> &EnvSpec {
        &self.pool.hello.spec
    }

    /// The teacher's name, `MODULE:CALLABLE`.
    pub fn callable(&self) -> &str {
        &self.callable
    }

    /// The scores of `n` observations stored row after row in `obs`: `n × actions` values,
    /// row after row.
    pub fn scores(&self, obs: &[f64], n: usize) -> Result<Vec<f64>, EnvError> {
        let mut w = self.pool.take()?;
        let mut body = Vec::with_capacity(4 + obs.len() * 8);
        body.extend((n as u32).to_le_bytes());
        for v in obs {
            body.extend(v.to_le_bytes());
        }
        // A worker that failed is dropped (and stopped), not reused.
        let reply = w.call(b'P', &body, b'p')?;
        let k = reply
            .get(..4)
            .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
            .unwrap_or(0);
        if reply.len() != 4 + n * k * 8 {
            return Err(bridge(format!(
                "python:{}: a scores reply of {} bytes for {n} rows of {k} scores",
                self.callable,
                reply.len()
            )));
        }
        let mut out = vec![0.0; n * k];
        f64s(&reply[4..], &mut out);
        self.pool.put(w);
        Ok(out)
    }
}
