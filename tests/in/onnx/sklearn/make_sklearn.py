"""Writes the scikit-learn teachers the tests load: real skl2onnx exports, with onnxruntime's
outputs beside them, so that the Rust tests (which have no Python) check tract against
onnxruntime.

Setup (exact versions in requirements.txt beside this script):

    python3 -m venv /tmp/skl && /tmp/skl/bin/pip install -r tests/in/onnx/sklearn/requirements.txt
    efs-codegen collect --env cartpole --teacher generated/teachers/cartpole --episodes 50 \
        -o /tmp/cartpole.csv
    /tmp/skl/bin/python tests/in/onnx/sklearn/make_sklearn.py /tmp/cartpole.csv

The models learn from the shipped CartPole teacher's behaviour (50 episodes of 1001 steps,
seeds 10000..10049): the observations, its actions and its Q-values. Training is seeded, but
its floating-point sums depend on the BLAS numpy uses: on another machine the models may come
out slightly different; the committed files are the reference.

Models (beside this script):
* mlp_zipmap.onnx: MLPClassifier(hidden_layer_sizes=(16,), solver="lbfgs") on the teacher's
  actions,
  skl2onnx's default export: outputs `output_label` (int64) and `output_probability`, a ZipMap
  (a sequence of maps {class: probability}) of the float tensor of probabilities.
* mlp.onnx: the same classifier exported with options={'zipmap': False}: outputs `label`
  (int64) and `probabilities` (float, (N, 2)).
* mlp_regressor.onnx: MLPRegressor(hidden_layer_sizes=(16,)) on the teacher's two Q-values;
  skl2onnx ends it in Reshape(-1, 1), so one observation gives shape (2, 1).
* logreg.onnx: LogisticRegression on the teacher's actions, options={'zipmap': False}: the
  ONNX-ML operator LinearClassifier (post_transform LOGISTIC).
* linreg.onnx: LinearRegression on the Q-values: the ONNX-ML operator LinearRegressor.
* scaler_logreg.onnx: Pipeline(StandardScaler, LogisticRegression), options={'zipmap': False}:
  the ONNX-ML operator Scaler, which the Rust loader does not support (an error case).
* scaler_logreg_std.onnx: the same pipeline exported with black_op={'Scaler'}, the option the
  loader's error suggests: the Scaler becomes Sub and Mul.
Hand-made graphs for error cases (onnx.helper, not an exporter):
* two_float_outputs.onnx: obs (N, 4) -> Gemm -> logits (N, 2), and -> Gemm -> value (N, 1),
  an actor-critic's two heads.
* ambiguous_reshape.onnx: obs (N, 4) -> Gemm -> (N, 6) -> Reshape (N, 2, 3) -> Reshape(-1, 1).

Reference outputs, computed by onnxruntime (CPU):
* <model>.expected.csv: observations (60 CartPole states visited in the episodes below, then
  40 states drawn uniformly from a wider box) and the model's scores for each,
  float32 printed with 9 significant digits (round-trip), and the argmax action.
* episodes.csv: each classifier (mlp_zipmap, mlp, logreg) playing CartPole-v1 in Gymnasium
  with max_episode_steps=1001 (the project's protocol), reset with seeds 0..9, acting by
  argmax of onnxruntime's scores: seed, return, length and the actions taken, one digit per
  step. The regressors are left out: their two Q-values are nearly equal along the episodes
  (the script prints the smallest margin; for linreg it is 0, an exact float32 tie), so which
  action they take there is decided by rounding, not by the model.
"""

import csv
import os
import sys

import gymnasium as gym
import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper
from skl2onnx import to_onnx
from skl2onnx.common.data_types import FloatTensorType
from sklearn.linear_model import LinearRegression, LogisticRegression
from sklearn.neural_network import MLPClassifier, MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

HERE = os.path.dirname(os.path.abspath(__file__))
EPISODES = 10
MAX_STEPS = 1001


def load_data(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    obs = np.array([[float(r[k]) for k in ("x", "x_dot", "theta", "theta_dot")] for r in rows])
    actions = np.array([int(r["action"]) for r in rows])
    q = np.array([[float(r["score_push_left"]), float(r["score_push_right"])] for r in rows])
    return obs.astype(np.float32), actions, q.astype(np.float32)


def save(model, name):
    onnx.save(model, os.path.join(HERE, name))
    return name


class Scorer:
    """onnxruntime's scores for a batch of observations, whatever the export's outputs."""

    def __init__(self, name, output):
        self.session = ort.InferenceSession(
            os.path.join(HERE, name), providers=["CPUExecutionProvider"]
        )
        self.input = self.session.get_inputs()[0].name
        self.output = output

    def __call__(self, obs):
        out = self.session.run([self.output], {self.input: obs.astype(np.float32)})[0]
        if isinstance(out, list):  # ZipMap: one {class: probability} per row
            return np.array([[row[k] for k in sorted(row)] for row in out], dtype=np.float32)
        return np.asarray(out, dtype=np.float32).reshape(len(obs), -1)


def play(scorer, seed):
    env = gym.make("CartPole-v1", max_episode_steps=MAX_STEPS)
    obs, _ = env.reset(seed=seed)
    actions, states, ret, margins = [], [], 0.0, []
    while True:
        s = scorer(obs[None, :])[0]
        a = int(np.argmax(s))
        margins.append(abs(float(s[0]) - float(s[1])))
        states.append(obs.astype(np.float64))
        actions.append(a)
        obs, r, terminated, truncated, _ = env.step(a)
        ret += r
        if terminated or truncated:
            return ret, actions, states, min(margins)


def write_expected(name, scorer, states):
    scores = scorer(np.array(states, dtype=np.float32))
    path = os.path.join(HERE, name.replace(".onnx", ".expected.csv"))
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["x", "x_dot", "theta", "theta_dot"] + [f"score_{i}" for i in range(scores.shape[1])] + ["action"])
        for o, s in zip(states, scores):
            w.writerow([repr(float(v)) for v in o] + [f"{float(v):.9g}" for v in s] + [int(np.argmax(s))])


def hand_made():
    rng = np.random.default_rng(7)
    w = lambda *shape: numpy_helper.from_array(rng.uniform(-1, 1, shape).astype(np.float32))
    obs = helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", 4])
    inits = []
    for name, shape in [("wl", (2, 4)), ("bl", (2,)), ("wv", (1, 4)), ("bv", (1,))]:
        t = w(*shape)
        t.name = name
        inits.append(t)
    g = helper.make_graph(
        [
            helper.make_node("Gemm", ["obs", "wl", "bl"], ["logits"], transB=1),
            helper.make_node("Gemm", ["obs", "wv", "bv"], ["value"], transB=1),
        ],
        "actor_critic",
        [obs],
        [
            helper.make_tensor_value_info("logits", TensorProto.FLOAT, ["batch", 2]),
            helper.make_tensor_value_info("value", TensorProto.FLOAT, ["batch", 1]),
        ],
        inits,
    )
    save(helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)], producer_name="make_sklearn.py"), "two_float_outputs.onnx")
    t = w(6, 4)
    t.name = "w"
    b = w(6)
    b.name = "b"
    s1 = numpy_helper.from_array(np.array([-1, 2, 3], dtype=np.int64), "s1")
    s2 = numpy_helper.from_array(np.array([-1, 1], dtype=np.int64), "s2")
    g = helper.make_graph(
        [
            helper.make_node("Gemm", ["obs", "w", "b"], ["h"], transB=1),
            helper.make_node("Reshape", ["h", "s1"], ["cube"]),
            helper.make_node("Reshape", ["cube", "s2"], ["variable"]),
        ],
        "ambiguous",
        [obs],
        [helper.make_tensor_value_info("variable", TensorProto.FLOAT, [None, 1])],
        [t, b, s1, s2],
    )
    save(helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)], producer_name="make_sklearn.py"), "ambiguous_reshape.onnx")


def main():
    obs, actions, q = load_data(sys.argv[1])
    # The input: float32, any batch size, the 4 observations.
    X = [("X", FloatTensorType([None, 4]))]
    # lbfgs: full-batch, and it plays CartPole to the step limit where adam's stochastic
    # steps (the default) left the same network at a mean return of about 700.
    mlp = MLPClassifier(
        hidden_layer_sizes=(16,), solver="lbfgs", max_iter=1000, random_state=0
    ).fit(obs, actions)
    print(f"MLPClassifier accuracy on the teacher's data: {mlp.score(obs, actions):.4f}")
    reg = MLPRegressor(hidden_layer_sizes=(16,), max_iter=500, random_state=0).fit(obs, q)
    logreg = LogisticRegression().fit(obs, actions)
    print(f"LogisticRegression accuracy: {logreg.score(obs, actions):.4f}")
    linreg = LinearRegression().fit(obs, q)
    pipe = make_pipeline(StandardScaler(), LogisticRegression()).fit(obs, actions)
    # The model, the output holding its scores, and whether it plays the recorded episodes.
    models = [
        (save(to_onnx(mlp, initial_types=X), "mlp_zipmap.onnx"), "output_probability", True),
        (save(to_onnx(mlp, initial_types=X, options={id(mlp): {"zipmap": False}}), "mlp.onnx"), "probabilities", True),
        (save(to_onnx(reg, initial_types=X), "mlp_regressor.onnx"), "variable", False),
        (save(to_onnx(logreg, initial_types=X, options={id(logreg): {"zipmap": False}}), "logreg.onnx"), "probabilities", True),
        (save(to_onnx(linreg, initial_types=X), "linreg.onnx"), "variable", False),
        (
            save(
                to_onnx(pipe, initial_types=X, options={id(pipe.steps[-1][1]): {"zipmap": False}}, black_op={"Scaler"}),
                "scaler_logreg_std.onnx",
            ),
            "probabilities",
            False,
        ),
    ]
    save(to_onnx(pipe, initial_types=X, options={id(pipe.steps[-1][1]): {"zipmap": False}}), "scaler_logreg.onnx")
    hand_made()
    # The uniform box: wider than the episodes visit (CartPole terminates at |x| > 2.4,
    # |theta| > 0.2095).
    rng = np.random.default_rng(0)
    box = rng.uniform([-2.4, -3.0, -0.21, -3.5], [2.4, 3.0, 0.21, 3.5], size=(40, 4))
    box = box.astype(np.float32).astype(np.float64)
    with open(os.path.join(HERE, "episodes.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["model", "seed", "return", "length", "actions"])
        for name, output, episodes in models:
            scorer = Scorer(name, output)
            visited, rets, margins = [], [], []
            for seed in range(EPISODES):
                ret, acts, states, margin = play(scorer, seed)
                visited += states[::50]
                rets.append(ret)
                margins.append(margin)
                if episodes:
                    w.writerow([name, seed, repr(ret), len(acts), "".join(map(str, acts))])
            print(
                f"{name}: mean return {np.mean(rets):.1f} over seeds 0..{EPISODES - 1}, "
                f"smallest score margin along them {min(margins):.3g}"
            )
            write_expected(name, scorer, visited[::3][:60] + list(box))


if __name__ == "__main__":
    main()
