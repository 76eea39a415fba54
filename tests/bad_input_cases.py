"""Bad-input cases for envs, the trajectory window, the solver, the model and the metrics.

Each case is ``(what, call, exception, pattern)``: ``call(tmp_path)`` must raise
``exception`` with a message that ``pattern`` matches (``re.search``). Patterns quote the
argument and the value received, so each matches its own message and no other case's
(tests/test_bad_input.py checks that).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

import envs
from identifier import GraphIdentifier, IdentifierConfig, metrics, solve_graph
from identifier.config import CalibrationConfig, EncoderConfig, FeaturesConfig, SolverConfig
from training.monitor import LinkMonitor, NominalLeastSquares

Case = tuple[str, Callable[[Path], object], type[BaseException], str]


def _flock(*args: object, **kw: object) -> envs.FlockingEnv:
    return envs.FlockingEnv(*(args or (5,)), **kw)  # type: ignore[arg-type]


def _form(**kw: object) -> envs.FormationEnv:
    return envs.FormationEnv(5, **kw)  # type: ignore[arg-type]


def _reset(env_cls: type, options: dict, n: int = 5) -> None:
    env_cls(n).reset(seed=0, options=options)


def _act(action: object) -> None:
    env = envs.FlockingEnv(5)
    env.reset(seed=0)
    env.step(action)  # type: ignore[arg-type]


def _step_after_end() -> None:
    env = envs.FlockingEnv(5, max_cycles=1)
    env.reset(seed=0)
    env.step({})
    env.step({})


def _window(**kw: object) -> None:
    envs.TrajectoryWindow(envs.FlockingEnv(5), **kw)  # type: ignore[arg-type]


def _window_too_early() -> None:
    win = envs.TrajectoryWindow(envs.FlockingEnv(5), length=10)
    win.reset(seed=0)
    win.window()


def _dist(n: int = 4) -> torch.Tensor:
    pts = torch.arange(n, dtype=torch.float64)[:, None]
    return (pts - pts.T) ** 2


def _nan_dist() -> torch.Tensor:
    d = _dist()
    d[0, 1] = d[1, 0] = float("nan")
    return d


def _asym_dist() -> torch.Tensor:
    d = _dist()
    d[0, 1] += 1.0
    return d


def _solve(dist: object = None, alpha: object = 1.0, beta: object = 1.0, **kw: object) -> None:
    solve_graph(_dist() if dist is None else dist, alpha, beta, **kw)  # type: ignore[arg-type]


def _model(states: object) -> None:
    GraphIdentifier()(states)  # type: ignore[arg-type]


def _states(value: float = 0.0, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    x = torch.zeros(1, 4, 3, 2, dtype=dtype)
    if value:
        x[0, 1, 2, 0] = value
    return x


def _adj(n: int = 4) -> torch.Tensor:
    a = torch.rand(1, n, n, generator=torch.Generator().manual_seed(0))
    return (a + a.transpose(1, 2)) / 2


NOMINAL = np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]], dtype=float)


def _monitor_nan() -> None:
    monitor = LinkMonitor(NOMINAL, identify=lambda s: np.full((3, 3), np.nan))
    monitor.update(np.zeros((3, 10, 2)))


ENV_CASES: list[Case] = [
    # -- environments: constructor ---------------------------------------------------------
    (
        "env n_robots < 2",
        lambda t: envs.FlockingEnv(1),
        ValueError,
        r"n_robots must be an int >= 2, got 1$",
    ),
    (
        "env n_robots float",
        lambda t: _flock(5.0),
        ValueError,
        r"n_robots must be an int >= 2, got 5\.0",
    ),
    (
        "env n_robots bool",
        lambda t: _flock(True),
        ValueError,
        r"n_robots must be an int >= 2, got True",
    ),
    (
        "env n_robots str",
        lambda t: _flock("5"),
        ValueError,
        r"n_robots must be an int >= 2, got '5'",
    ),
    (
        "env n_robots 10**6",
        lambda t: _flock(10**6),
        ValueError,
        r"n_robots must fit the arena, got 1000000: at most about \d+",
    ),
    (
        "env max_cycles 0",
        lambda t: _flock(max_cycles=0),
        ValueError,
        r"max_cycles must be an int >= 1, got 0",
    ),
    ("env p > 1", lambda t: _form(p=1.5), ValueError, r"^p must be in \[0, 1\], got 1\.5"),
    ("env p < 0", lambda t: _form(p=-0.1), ValueError, r"^p must be in \[0, 1\], got -0\.1"),
    ("env p NaN", lambda t: _form(p=float("nan")), ValueError, r"^p must be in \[0, 1\], got nan"),
    (
        "env negative radius",
        lambda t: _flock(comm_radius=-1.0),
        ValueError,
        r"comm_radius must be a finite float > 0, got -1\.0",
    ),
    (
        "env dt = 0",
        lambda t: _flock(dt=0.0),
        ValueError,
        r"^dt must be a finite float > 0, got 0\.0",
    ),
    (
        "env dt < 0",
        lambda t: _flock(dt=-0.1),
        ValueError,
        r"^dt must be a finite float > 0, got -0\.1",
    ),
    (
        "env dt = True",
        lambda t: _flock(dt=True),
        ValueError,
        r"^dt must be a real number \(not a bool, complex or string\), got True",
    ),
    (
        "env dt complex",
        lambda t: _flock(dt=0.04j),
        ValueError,
        r"^dt must be a real number .*, got 0\.04j",
    ),
    (
        "env dt string",
        lambda t: _flock(dt="0.04"),
        ValueError,
        r"^dt must be a real number .*, got '0\.04'",
    ),
    (
        "env dt numpy array",
        lambda t: _flock(dt=np.array([0.04])),
        ValueError,
        r"^dt must be a real number .*, got array\(\[0\.04\]\)",
    ),
    (
        "env substeps float",
        lambda t: _flock(substeps=2.0),
        ValueError,
        r"^substeps must be an int, got 2\.0",
    ),
    (
        "env substeps 0",
        lambda t: _flock(substeps=0),
        ValueError,
        r"^substeps must be an int >= 1, got 0",
    ),
    (
        "env n_neighbors 0",
        lambda t: _flock(n_neighbors=0),
        ValueError,
        r"^n_neighbors must be an int >= 1, got 0",
    ),
    (
        "env elasticity > 1",
        lambda t: _flock(elasticity=1.5),
        ValueError,
        r"^elasticity must be in \[0, 1\], got 1\.5",
    ),
    (
        "env comm_radius numpy bool",
        lambda t: _flock(comm_radius=np.True_),
        ValueError,
        r"^comm_radius must be a real number .*, got np\.True_",
    ),
    (
        "env render mode",
        lambda t: _flock(render_mode="3d"),
        ValueError,
        r"render_mode must be None, 'rgb_array' or 'human', got '3d'",
    ),
    (
        "env unknown option",
        lambda t: _flock(speed_of_light=1),
        TypeError,
        r"unknown FlockingConfig field\(s\): speed_of_light",
    ),
    (
        "env desired >= radius",
        lambda t: _flock(desired_distance=1.5),
        ValueError,
        r"^desired_distance must be < comm_radius = 1\.2, got 1\.5",
    ),
    (
        "env spawn_size > arena",
        lambda t: _flock(spawn_size=20.0),
        ValueError,
        r"^spawn_size must be in \(0, arena_size - 2 \* robot_radius = 11\.9\], got 20\.0",
    ),
    ("env h = 1", lambda t: _flock(h=1.0), ValueError, r"^h must be in \[0, 1\), got 1\.0"),
    (
        "env target not numbers",
        lambda t: _flock(target=("a", 0)),
        ValueError,
        r"^target must be a pair of real numbers, got \('a', 0\)",
    ),
    (
        "env target NaN",
        lambda t: _flock(target=(float("nan"), 0.0)),
        ValueError,
        r"^target must be a pair of finite floats, got \(nan, 0\.0\)",
    ),
    (
        "env arena < 4 radii",
        lambda t: _flock(arena_size=0.1, spawn_size=0.01),
        ValueError,
        r"^arena_size must be > 4 \* robot_radius = 0\.2, got 0\.1",
    ),
    (
        "env formation radius",
        lambda t: _form(formation_radius=7.0),
        ValueError,
        r"^formation_radius must be <= arena_size / 2 - 2 \* robot_radius = 5\.9, got 7\.0",
    ),
    (
        "env link_drop_prob 2",
        lambda t: _flock(link_drop_prob=2),
        ValueError,
        r"^link_drop_prob must be in \[0, 1\], got 2\.0",
    ),
    # -- environments: reset options -------------------------------------------------------
    (
        "reset desired_distance",
        lambda t: _reset(envs.FlockingEnv, {"desired_distance": -1.0}),
        ValueError,
        r"invalid reset option: desired_distance must be a finite float > 0, got -1\.0",
    ),
    (
        "reset desired_distance str",
        lambda t: _reset(envs.FlockingEnv, {"desired_distance": "0.8"}),
        ValueError,
        r"invalid reset option: desired_distance must be a real number .*, got '0\.8'",
    ),
    (
        "reset spawn_size",
        lambda t: _reset(envs.FlockingEnv, {"spawn_size": 0.0}),
        ValueError,
        r"invalid reset option: spawn_size must be in \(0, .*11\.9\], got 0\.0",
    ),
    (
        "reset spawn too small for team",
        lambda t: _reset(envs.FlockingEnv, {"spawn_size": 1.0}, n=200),
        ValueError,
        r"cannot place 200 robots 0\.11 m apart in a 1 m square: they would cover",
    ),
    (
        "reset comm_radius NaN",
        lambda t: _reset(envs.FlockingEnv, {"comm_radius": float("nan")}),
        ValueError,
        r"invalid reset option: comm_radius must be a finite float > 0, got nan",
    ),
    (
        "reset p",
        lambda t: _reset(envs.FormationEnv, {"p": 2.0}),
        ValueError,
        r"invalid reset option: p must be in \[0, 1\], got 2\.0",
    ),
    (
        "reset adjacency shape",
        lambda t: _reset(envs.FormationEnv, {"adjacency": np.ones((4, 4))}),
        ValueError,
        r"adjacency option must have shape \(5, 5\), got shape \(4, 4\)",
    ),
    (
        "reset adjacency diagonal",
        lambda t: _reset(envs.FormationEnv, {"adjacency": np.eye(5)}),
        ValueError,
        r"adjacency option must be finite, .* have a zero diagonal, got array\(\[\[1\.",
    ),
    (
        "reset adjacency not numbers",
        lambda t: _reset(envs.FormationEnv, {"adjacency": "ring"}),
        ValueError,
        r"adjacency option must be an \(n, n\) array, got 'ring'",
    ),
    (
        "reset link_drop_prob",
        lambda t: _reset(envs.FlockingEnv, {"link_drop_prob": -0.5}),
        ValueError,
        r"link_drop_prob option must be in \[0, 1\], got -0\.5",
    ),
    (
        "reset outage self-link",
        lambda t: _reset(envs.FlockingEnv, {"outages": [(2, 2, 0, 5)]}),
        ValueError,
        r"outage j must differ from i \(no self-links\), got i = j = 2",
    ),
    # -- environments: step and actions ----------------------------------------------------
    (
        "action shape",
        lambda t: _act({"robot_0": np.zeros(3)}),
        ValueError,
        r"action of robot_0 must have shape \(2,\), got shape \(3,\)",
    ),
    (
        "action NaN",
        lambda t: _act({"robot_1": np.array([np.nan, 0.0])}),
        ValueError,
        r"action of robot_1 is not finite: \[nan  0\.\]",
    ),
    (
        "action inf",
        lambda t: _act({"robot_2": np.array([np.inf, 0.0])}),
        ValueError,
        r"action of robot_2 is not finite: \[inf  0\.\]",
    ),
    (
        "action unknown agent",
        lambda t: _act({"robot_9": np.zeros(2)}),
        ValueError,
        r"unknown agent 'robot_9' in actions; agents are robot_0 … robot_4",
    ),
    (
        "action strings",
        lambda t: _act({"robot_3": ["1.5", "2"]}),
        ValueError,
        r"action of robot_3 must hold real numbers .*, got \['1\.5', '2'\] \(dtype <U3\)",
    ),
    (
        "action complex",
        lambda t: _act({"robot_4": np.array([1 + 2j, 0])}),
        ValueError,
        r"action of robot_4 must hold real numbers .*\(dtype complex128\)",
    ),
    (
        "action bool",
        lambda t: _act({"robot_0": np.array([True, False])}),
        ValueError,
        r"action of robot_0 must hold real numbers .*\(dtype bool\)",
    ),
    (
        "action None",
        lambda t: _act({"robot_1": [None, 1.0]}),
        ValueError,
        r"action of robot_1 must hold real numbers .*got \[None, 1\.0\] \(dtype object\)",
    ),
    (
        "step with an array",
        lambda t: _act(np.zeros((5, 2))),
        TypeError,
        r"actions must be a dict \{agent: \(2,\) acceleration\}, got ndarray of shape \(5, 2\)",
    ),
    (
        "step with a list",
        lambda t: _act([[0.0, 0.0]] * 5),
        TypeError,
        r"actions must be a dict .*got list; turn an \(n, 2\) array",
    ),
    (
        "step after the end",
        lambda t: _step_after_end(),
        RuntimeError,
        r"step\(\) called after the episode ended \(every agent was truncated at step 1\)",
    ),
    (
        "step before reset",
        lambda t: envs.FlockingEnv(5).step({}),
        RuntimeError,
        r"^call reset\(\) before step\(\)$",
    ),
    # -- trajectory window -----------------------------------------------------------------
    (
        "window length 0",
        lambda t: _window(length=0),
        ValueError,
        r"length must be an int >= 1, actual value: 0$",
    ),
    (
        "window length str",
        lambda t: _window(length="10"),
        ValueError,
        r"length must be an int >= 1, actual value: '10'",
    ),
    (
        "window length bool",
        lambda t: _window(length=True),
        ValueError,
        r"length must be an int >= 1, actual value: True",
    ),
    (
        "window target",
        lambda t: _window(length=3, target="median"),
        ValueError,
        r"target must be 'mean' or 'last', actual value: 'median'",
    ),
    (
        "window state dims",
        lambda t: _window(length=3, state_dims=(7,)),
        ValueError,
        r"state_dims must be a non-empty tuple of indices in \[0, 4\), actual value: \(7,\)",
    ),
    (
        "window no state dims",
        lambda t: _window(length=3, state_dims=()),
        ValueError,
        r"state_dims must be a non-empty tuple .*, actual value: \(\)",
    ),
    (
        "window before ready",
        lambda t: _window_too_early(),
        RuntimeError,
        r"window\(\) needs 10 buffered states, only 1 buffered since reset",
    ),
]

IDENTIFIER_CASES: list[Case] = [
    # -- solver ----------------------------------------------------------------------------
    (
        "solver non-square",
        lambda t: _solve(torch.zeros(1, 3, 4)),
        ValueError,
        r"dist must be square in its last two axes, got \(1, 3, 4\)",
    ),
    (
        "solver asymmetric",
        lambda t: _solve(_asym_dist()),
        ValueError,
        r"dist must be symmetric, got max \|dist - distᵀ\| = 1\.0",
    ),
    (
        "solver negative",
        lambda t: _solve(-_dist()),
        ValueError,
        r"dist must be non-negative \(squared distances\), got minimum -9\.0",
    ),
    (
        "solver NaN",
        lambda t: _solve(_nan_dist()),
        ValueError,
        r"dist must be finite, got a tensor containing nan",
    ),
    (
        "solver n = 1",
        lambda t: _solve(torch.zeros(1, 1, 1)),
        ValueError,
        r"dist must describe at least 2 nodes, got n = 1$",
    ),
    (
        "solver not a tensor",
        lambda t: _solve(np.zeros((3, 3))),
        ValueError,
        r"dist must be a torch\.Tensor, got ndarray",
    ),
    (
        "solver int dtype",
        lambda t: _solve(_dist().long()),
        ValueError,
        r"dist must be float32 or float64, got torch\.int64",
    ),
    ("solver alpha <= 0", lambda t: _solve(alpha=0.0), ValueError, r"alpha must be > 0, got 0\.0"),
    ("solver beta <= 0", lambda t: _solve(beta=-2.0), ValueError, r"beta must be > 0, got -2\.0"),
    (
        "solver alpha bool",
        lambda t: _solve(alpha=True),
        ValueError,
        r"alpha must be a real number or tensor, got True",
    ),
    (
        "solver beta complex",
        lambda t: _solve(beta=torch.tensor(1j)),
        ValueError,
        r"beta must be a real number or tensor, got tensor\(0\.\+1\.j\)",
    ),
    (
        "solver alpha NaN",
        lambda t: _solve(alpha=float("nan")),
        ValueError,
        r"alpha must be finite, got a tensor containing nan",
    ),
    (
        "solver alpha shape",
        lambda t: _solve(alpha=torch.ones(3)),
        ValueError,
        r"alpha must be a scalar or have shape \(1,\), got \(3,\)",
    ),
    (
        "solver iterations 0",
        lambda t: _solve(iterations=0),
        ValueError,
        r"^iterations must be an int >= 1, got 0$",
    ),
    (
        "solver iterations float",
        lambda t: _solve(iterations=2.5),
        ValueError,
        r"iterations must be an int >= 1, got 2\.5",
    ),
    ("solver tol < 0", lambda t: _solve(tol=-1.0), ValueError, r"tol must be >= 0, got -1\.0"),
    (
        "solver method",
        lambda t: _solve(method="gpu"),
        ValueError,
        r"method must be one of \('auto', 'cpp', 'eager', 'compile'\), got 'gpu'",
    ),
    # -- model -----------------------------------------------------------------------------
    (
        "model rank",
        lambda t: _model(torch.zeros(4, 10, 2)),
        ValueError,
        r"states must be a \(B, n, d, s\) tensor, got \(4, 10, 2\)",
    ),
    (
        "model empty batch",
        lambda t: _model(torch.zeros(0, 4, 10, 2)),
        ValueError,
        r"states must hold at least one window, got B = 0 \(0, 4, 10, 2\)",
    ),
    (
        "model one robot",
        lambda t: _model(torch.zeros(1, 1, 10, 2)),
        ValueError,
        r"states must hold at least 2 robots, got n = 1",
    ),
    (
        "model state dim",
        lambda t: _model(torch.zeros(1, 4, 10, 3)),
        ValueError,
        r"states must have s = 2 state dims, got 3",
    ),
    (
        "model NaN states",
        lambda t: _model(_states(float("nan"))),
        ValueError,
        r"states must be finite, got a tensor containing nan",
    ),
    (
        "model inf states",
        lambda t: _model(_states(float("inf"))),
        ValueError,
        r"states must be finite, got a tensor containing inf",
    ),
    (
        "model not a tensor",
        lambda t: _model(np.zeros((1, 4, 10, 2))),
        ValueError,
        r"states must be a \(B, n, d, s\) tensor, got <class 'numpy\.ndarray'>",
    ),
    (
        "model complex states",
        lambda t: _model(_states(dtype=torch.complex64)),
        ValueError,
        r"states must be a real \(int or float\) tensor, got torch\.complex64",
    ),
    (
        "model bool states",
        lambda t: _model(_states(dtype=torch.bool)),
        ValueError,
        r"states must be a real \(int or float\) tensor, got torch\.bool",
    ),
    # -- identifier configuration ----------------------------------------------------------
    (
        "config precision threshold <= 0",
        lambda t: FeaturesConfig(precision=True, precision_null_threshold=0.0),
        ValueError,
        r"features\.precision_null_threshold must be a finite float > 0, got 0\.0",
    ),
    (
        "config post_layers chain",
        lambda t: EncoderConfig(post_layers=(3, 8, 3)),
        ValueError,
        r"encoder\.post_layers must be a tuple starting at pre_layers\[-1\] = 2, got \(3, 8, 3\)",
    ),
    (
        "config head_layers",
        lambda t: EncoderConfig(head_layers=(2, 4, 1)),
        ValueError,
        r"encoder\.head_layers must be a tuple from 1 input to 1 output .*, got \(2, 4, 1\)",
    ),
    (
        "config pre_layers 0",
        lambda t: EncoderConfig(pre_layers=(2, 0, 2)),
        ValueError,
        r"encoder\.pre_layers must be a tuple of at least 2 layer sizes, each an int >= 1, "
        r"got \(2, 0, 2\)",
    ),
    (
        "config head_out",
        lambda t: EncoderConfig(head_out="relu"),
        ValueError,
        r"encoder\.head_out must be 'sigmoid' or 'tanh', got 'relu'",
    ),
    (
        "config calibration",
        lambda t: CalibrationConfig(kind="isotonic"),
        ValueError,
        r"calibration\.kind must be 'monotone' or 'pairwise', got 'isotonic'",
    ),
    (
        "config solver iterations 0",
        lambda t: SolverConfig(iterations=0),
        ValueError,
        r"solver\.iterations must be an int >= 1, got 0",
    ),
    (
        "config grad_iterations 0",
        lambda t: SolverConfig(grad_iterations=0),
        ValueError,
        r"^solver\.grad_iterations must be an int >= 1, got 0$",
    ),
    (
        "config unused components",
        lambda t: CalibrationConfig(kind="pairwise", components=2),
        ValueError,
        r"calibration\.components must be left at 4 with calibration\.kind='pairwise'",
    ),
    (
        "config standardize with motion",
        lambda t: IdentifierConfig(
            encoder=EncoderConfig(kind="motion"), features=FeaturesConfig(standardize=True)
        ),
        ValueError,
        r"features\.standardize must be left at False with encoder\.kind='motion'",
    ),
    (
        "config distance_power 1",
        lambda t: FeaturesConfig(distance_power=1.0),
        ValueError,
        r"features\.distance_power must be a finite float > 1, or None, got 1\.0",
    ),
    (
        "config solver tol NaN",
        lambda t: SolverConfig(tol=float("nan")),
        ValueError,
        r"solver\.tol must be a finite float >= 0, got nan",
    ),
    (
        "config residual not bool",
        lambda t: EncoderConfig(residual="yes"),
        ValueError,
        r"encoder\.residual must be True or False, got 'yes'",
    ),
    # -- metrics and the link monitor ------------------------------------------------------
    (
        "f1 threshold NaN",
        lambda t: metrics.f1(_adj(), _adj(), threshold=float("nan")),
        ValueError,
        r"^threshold must be a finite real number, got nan",
    ),
    (
        "f1_at_k threshold inf",
        lambda t: metrics.f1_at_k(_adj(), _adj(), true_threshold=float("inf")),
        ValueError,
        r"^true_threshold must be a finite real number, got inf",
    ),
    (
        "auroc threshold bool",
        lambda t: metrics.auroc(_adj(), _adj(), true_threshold=True),
        ValueError,
        r"^true_threshold must be a finite real number, got True",
    ),
    (
        "metric shapes differ",
        lambda t: metrics.f1(_adj(4), _adj(5)),
        ValueError,
        r"adj_hat \(1, 4, 4\) and adj \(1, 5, 5\) differ",
    ),
    (
        "monitor collapse ratio",
        lambda t: LinkMonitor(NOMINAL, identify=lambda s: NOMINAL, collapse_ratio=1.5),
        ValueError,
        r"collapse_ratio must be in \(0, 1\), got 1\.5",
    ),
    (
        "monitor NaN identifier",
        lambda t: _monitor_nan(),
        FloatingPointError,
        r"non-finite weights for links \[\(0, 1\), \(0, 2\), \(1, 2\)\] in baseline window 1",
    ),
    (
        "monitor asymmetric graph",
        lambda t: LinkMonitor(np.triu(NOMINAL), identify=lambda s: NOMINAL),
        ValueError,
        r"nominal_adj must be symmetric, got nominal_adj\[0, 1\] = 1\.0 != .*\[1, 0\] = 0\.0",
    ),
    (
        "least squares dt 0",
        lambda t: NominalLeastSquares(NOMINAL, 0.0),
        ValueError,
        r"dt must be > 0 and ridge >= 0, got dt=0\.0, ridge=1e-06",
    ),
]
