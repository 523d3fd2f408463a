"""The efs-codegen Gymnasium worker: runs `gymnasium.make(ID, **kwargs)` environments for the
efs-codegen binary, which talks to it over this process's stdin and stdout.

The binary embeds this file and runs it from a short `python -c` bootstrap that takes it from
the environment variable EFS_GYM_DRIVER (so `ps` shows one line); nothing here is run by
importing it. The protocol is documented in efs-env/src/gym/mod.rs (module `efs_env::gym`):

  frame    = u32 little-endian payload length, then the payload
  payload  = one tag byte, then the tag's body
  H json   -> h json                   handshake: spaces, step limit, versions
  R seeds  -> r obs                    fresh environments, reset(seed=...)
  S steps  -> s obs, rewards, flags    one step of some of them (Discrete actions)
  C steps  -> s obs, rewards, flags    the same with commands (a 1-D Box of actions)
  P obs    -> p scores                 the user's teacher (`python:MODULE:CALLABLE`)
  Q        -> (exit)
  any error -> E json {kind, message, traceback}

Numbers are little-endian: seeds u64, slots u32, actions i64, commands, observations,
rewards and scores f64 (a float32 observation widens exactly), flags u8 (1 terminated, 2
truncated). A command goes to env.step as a float64 array, whatever the Box's dtype (see
Driver.commands).
"""

import json
import os
import struct
import sys
import traceback

PROTOCOL = 2


def _die_with_parent():
    # Linux: SIGTERM when the parent dies, however it dies (a killed parent closes no pipe
    # we would notice while inside a long step).
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() == 1:
            os._exit(1)
    except Exception:
        pass


class Failure(Exception):
    """An error the binary reports as it is: `kind` names what failed."""

    def __init__(self, kind, message, tb=""):
        super().__init__(message)
        self.kind = kind
        self.message = message
        self.tb = tb
        self.index = None


def _last_traceback_line():
    lines = [l for l in traceback.format_exc().strip().splitlines() if l.strip()]
    return lines[-1].strip() if lines else ""


class Channel:
    def __init__(self):
        # Whatever the user's code prints, from Python or from C, must not corrupt the
        # frames: the channel keeps its own copy of fd 1, and fd 1 becomes stderr.
        self.rd = os.fdopen(os.dup(0), "rb", buffering=1 << 16)
        self.wr = os.fdopen(os.dup(1), "wb", buffering=1 << 16)
        os.dup2(2, 1)
        sys.stdout = sys.stderr

    def read(self):
        head = self.rd.read(4)
        if len(head) < 4:
            return None
        (n,) = struct.unpack("<I", head)
        body = self.rd.read(n)
        if len(body) < n:
            return None
        return body

    def write(self, tag, body=b""):
        self.wr.write(struct.pack("<I", len(body) + 1))
        self.wr.write(tag)
        self.wr.write(body)
        self.wr.flush()

    def error(self, kind, message, tb="", index=None):
        body = {"kind": kind, "message": message, "traceback": tb, "index": index}
        self.write(b"E", json.dumps(body).encode())


def _import_user(spec):
    import importlib
    import importlib.util

    if spec.endswith(".py") or os.sep in spec or os.path.isfile(spec):
        path = os.path.abspath(spec)
        if not os.path.isfile(path):
            raise Failure("import", f"--import {spec}: no such file")
        name = "efs_user_" + os.path.splitext(os.path.basename(path))[0]
        module_spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[name] = module
        module_spec.loader.exec_module(module)
        return module
    return importlib.import_module(spec)


def _space(space):
    """The space as the binary reads it; `kind` is the class name, `repr` names it in errors."""
    out = {"kind": type(space).__name__, "repr": repr(space)}
    shape = getattr(space, "shape", None)
    if shape is not None:
        out["shape"] = [int(s) for s in shape]
    dtype = getattr(space, "dtype", None)
    if dtype is not None:
        out["dtype"] = str(dtype)
    if out["kind"] == "Discrete":
        out["n"] = int(space.n)
        out["start"] = int(space.start)
    if out["kind"] == "Box":
        # JSON has no infinities: a non-finite bound is the string "inf", "-inf" or "nan".
        bound = lambda v: float(v) if abs(float(v)) != float("inf") and v == v else str(float(v))
        out["low"] = [bound(v) for v in space.low.reshape(-1)]
        out["high"] = [bound(v) for v in space.high.reshape(-1)]
    return out


def _names(env, attrs):
    base = getattr(env, "unwrapped", env)
    for a in attrs:
        v = getattr(base, a, None)
        if v is not None:
            try:
                return [str(x) for x in v]
            except TypeError:
                pass
    return None


class Driver:
    def __init__(self, ch):
        self.ch = ch
        self.envs = []
        self.teacher = None

    def hello(self, req):
        if req.get("protocol") != PROTOCOL:
            raise Failure("protocol", f"the binary speaks protocol {req.get('protocol')}, this driver {PROTOCOL}")
        sys.path.insert(0, os.getcwd())
        try:
            import gymnasium as gym
        except Exception:
            raise Failure("gymnasium-missing", _last_traceback_line())
        try:
            import numpy as np
        except Exception:
            raise Failure("numpy-missing", _last_traceback_line())
        self.np = np
        self.gym = gym
        for spec in req.get("imports", []):
            try:
                _import_user(spec)
            except Failure:
                raise
            except BaseException:
                raise Failure("import", f"--import {spec} raised: {_last_traceback_line()}", traceback.format_exc())
        self.id = req["id"]
        self.kwargs = req.get("kwargs") or {}
        try:
            env = self.make()
        except BaseException:
            raise Failure("make", _last_traceback_line(), traceback.format_exc())
        self.obs_space = env.observation_space
        self.action_space = env.action_space
        self.obs_shape = tuple(getattr(self.obs_space, "shape", None) or ())
        self.obs_size = int(np.prod(self.obs_shape)) if self.obs_shape else 0
        self.start = int(getattr(self.action_space, "start", 0) or 0)
        self.discrete = isinstance(self.action_space, gym.spaces.Discrete)
        self.boxed = isinstance(self.action_space, gym.spaces.Box)
        self.action_dim = int(np.prod(self.action_space.shape)) if self.boxed else 0
        spec = getattr(env, "spec", None)
        teacher_outputs = None
        if req.get("teacher"):
            self.teacher = self.load_teacher(req["teacher"])
        reply = {
            "protocol": PROTOCOL,
            "observation_space": _space(env.observation_space),
            "action_space": _space(env.action_space),
            "max_episode_steps": getattr(spec, "max_episode_steps", None),
            "obs_names": _names(env, ["obs_names", "observation_names"]),
            "action_names": _names(env, ["action_names"]),
            "teacher_outputs": teacher_outputs,
            "versions": {
                "python": sys.version.split()[0],
                "gymnasium": gym.__version__,
                "numpy": np.__version__,
            },
        }
        env.close()
        return json.dumps(reply).encode()

    def load_teacher(self, spec):
        import importlib

        module, _, name = spec.rpartition(":")
        if not module or not name:
            raise Failure("teacher", f"python:{spec}: expected python:MODULE:CALLABLE")
        try:
            m = _import_user(module) if module.endswith(".py") else importlib.import_module(module)
            return getattr(m, name)
        except BaseException:
            raise Failure("teacher", f"python:{spec}: {_last_traceback_line()}", traceback.format_exc())

    def make(self, checked=True):
        # Episodes' instances skip gymnasium's passive env checker (it only warns, and it
        # would check the first step of every fresh instance); the handshake's keeps it.
        kwargs = self.kwargs if checked else {"disable_env_checker": True, **self.kwargs}
        return self.gym.make(self.id, **kwargs)

    def observation(self, obs, what):
        a = self.np.asarray(obs, dtype=self.np.float64)
        if a.shape != self.obs_shape:
            raise Failure("observation", f"{what} gave an observation of shape {list(a.shape)}, the space says {list(self.obs_shape)}")
        return a.reshape(-1)

    def reset(self, body):
        np = self.np
        (n,) = struct.unpack_from("<I", body, 0)
        seeds = struct.unpack_from(f"<{n}Q", body, 4)
        for e in self.envs:
            e.close()
        self.envs = []
        out = np.empty((n, self.obs_size), dtype="<f8")
        for i, s in enumerate(seeds):
            try:
                env = self.make(checked=False)
                obs, _info = env.reset(seed=int(s))
            except BaseException:
                raise Failure("reset", f"reset(seed={s}): {_last_traceback_line()}", traceback.format_exc())
            self.envs.append(env)
            out[i] = self.observation(obs, f"reset(seed={s})")
        return out.tobytes()

    def step(self, body):
        np = self.np
        (m,) = struct.unpack_from("<I", body, 0)
        slots = struct.unpack_from(f"<{m}I", body, 4)
        actions = struct.unpack_from(f"<{m}q", body, 4 + 4 * m)
        if m == 0:
            return b""
        if self.boxed:
            raise Failure("action", f"the action space {self.action_space!r} takes commands, not action indices")
        space = self.action_space
        # The binary checks 0 <= action < n for Discrete(n); another space checks here.
        check = not self.discrete
        start = self.start
        chosen = []
        for k in range(m):
            a = actions[k] + start
            if check and not space.contains(a):
                f = Failure("action", f"action {a} is not in the action space {space!r}")
                f.index = k
                raise f
            chosen.append(a)
        return self.step_all(slots, chosen, [str(a) for a in chosen])

    def commands(self, body):
        np = self.np
        (m,) = struct.unpack_from("<I", body, 0)
        slots = struct.unpack_from(f"<{m}I", body, 4)
        if m == 0:
            return b""
        if not self.boxed:
            raise Failure("action", f"the action space {self.action_space!r} takes action indices, not commands")
        k = self.action_dim
        rows = np.frombuffer(body, dtype="<f8", count=m * k, offset=4 + 4 * m).reshape((m,) + tuple(self.action_space.shape))
        # Each command is a float64 array, not cast to the space's dtype (float32 for
        # Pendulum-v1 and MountainCarContinuous-v0): Box does not check a step's action, and
        # these environments compute in float64 with it, as the binary's native ports do
        # (rounding to float32 would change the command and Pendulum's 0.001 * u**2). Not
        # clipped either: the environment clips, as it does for any caller.
        chosen = [np.array(rows[j], dtype=np.float64) for j in range(m)]
        return self.step_all(slots, chosen, [repr(rows[j].tolist()) for j in range(m)])

    def step_all(self, slots, chosen, labels):
        """Steps environment slots[k] with chosen[k] (labels[k] names it in errors)."""
        np = self.np
        m = len(slots)
        envs = self.envs
        observations = []
        rewards = []
        flags = bytearray(m)
        for k in range(m):
            a = chosen[k]
            try:
                try:
                    obs, reward, terminated, truncated, _info = envs[slots[k]].step(a)
                except BaseException:
                    raise Failure("step", f"step({labels[k]}): {_last_traceback_line()}", traceback.format_exc())
                observations.append(obs)
                rewards.append(float(reward))
                flags[k] = (1 if terminated else 0) | (2 if truncated else 0)
            except Failure as f:
                f.index = k
                raise
        try:
            out = np.asarray(observations, dtype="<f8")
        except Exception:
            out = None
        if out is None or out.shape != (m,) + self.obs_shape:
            # Find the culprit.
            for k, obs in enumerate(observations):
                try:
                    self.observation(obs, f"step({labels[k]})")
                except Failure as f:
                    f.index = k
                    raise
            raise Failure("observation", "the observations do not make one float array")
        return out.tobytes() + struct.pack(f"<{m}d", *rewards) + bytes(flags)

    def scores(self, body):
        np = self.np
        (m,) = struct.unpack_from("<I", body, 0)
        obs = np.frombuffer(body, dtype="<f8", count=m * self.obs_size, offset=4).reshape((m,) + self.obs_shape)
        try:
            s = np.asarray(self.teacher(obs), dtype=np.float64)
        except BaseException:
            raise Failure("teacher", f"the teacher raised: {_last_traceback_line()}", traceback.format_exc())
        if s.ndim != 2 or s.shape[0] != m:
            raise Failure("teacher", f"the teacher returned shape {list(s.shape)} for {m} observations (expected [{m}, actions])")
        return struct.pack("<I", s.shape[1]) + s.astype("<f8").tobytes()

    def serve(self):
        ch = self.ch
        while True:
            msg = ch.read()
            if msg is None or msg[:1] == b"Q":
                return
            tag, body = msg[:1], msg[1:]
            try:
                if tag == b"H":
                    ch.write(b"h", self.hello(json.loads(body.decode())))
                elif tag == b"R":
                    ch.write(b"r", self.reset(body))
                elif tag == b"S":
                    ch.write(b"s", self.step(body))
                elif tag == b"C":
                    ch.write(b"s", self.commands(body))
                elif tag == b"P":
                    if self.teacher is None:
                        raise Failure("teacher", "no python: teacher was named in the handshake")
                    ch.write(b"p", self.scores(body))
                else:
                    raise Failure("protocol", f"unknown message tag {tag!r}")
            except Failure as f:
                ch.error(f.kind, f.message, f.tb, f.index)
            except Exception:
                ch.error("internal", _last_traceback_line(), traceback.format_exc())


def main():
    _die_with_parent()
    ch = Channel()
    try:
        Driver(ch).serve()
    except KeyboardInterrupt:
        os._exit(130)
    except BrokenPipeError:
        os._exit(0)


main()
