"""Read a stable-baselines3 model zip without unpickling anything.

An SB3 zip holds ``data`` (JSON) and ``policy.pth`` (the policy's state dict, written by
``torch.save``). Objects that JSON cannot hold (spaces, schedules, classes, any
``policy_kwargs`` holding a class) are stored in ``data`` as a base64 pickle under
``":serialized:"`` *beside* readable fields: ``str()`` or the JSON value of each of the
object's attributes, e.g. ``observation_space: {"_shape": [8], ...}``, ``action_space:
{"n": "4", "start": "0", ...}``, ``policy_kwargs: {"activation_fn": "<class
'torch.nn.modules.activation.ReLU'>", ...}``, and for the policy class its ``__module__``
and its methods, e.g. ``"__init__": "<function DQNPolicy.__init__ at 0x...>"``.

:func:`load_mlp` reads only those readable fields (``json``; the ``":serialized:"`` values
are never decoded) and the tensors of ``policy.pth`` (:mod:`components.torch_weights`, which
does not unpickle either), and returns the greedy policy as an :class:`MlpPolicy`:

- DQN (``MlpPolicy``): ``q_net.q_net.{0,2,..}`` linear layers, the activation between
  them; the action is the argmax of the Q-values.
- PPO and A2C (``MlpPolicy``): ``mlp_extractor.policy_net.{0,2,..}``, each followed by
  the activation, then ``action_net``; the action is the mode of the categorical
  distribution, as SB3's ``predict(deterministic=True)`` computes it.

The activation is SB3's default (DQN ReLU, PPO/A2C Tanh) unless ``policy_kwargs`` names one
of :data:`ACTIVATIONS`. Box observations reach SB3's network unchanged (no normalisation is
stored in the zip; VecNormalize statistics are saved elsewhere), so none is applied here.
Whatever is not exactly this (another policy class, a features extractor, an unknown
``policy_kwargs`` entry or activation, extra tensors, shapes that do not chain from
``OBS_DIM`` to ``N_ACTIONS``) is refused with an :class:`ExpertLoadError` naming the opt-in
to SB3's own loader (:data:`UNPICKLE_HINT`).
"""

from __future__ import annotations

import dataclasses
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from components.torch_weights import ZIP_ERRORS, WeightsError, read_entry, read_state_dict
from components.types import N_ACTIONS, OBS_DIM

__all__ = [
    "ACTIVATIONS",
    "SB3_ALGOS",
    "UNPICKLE_HINT",
    "ExpertLoadError",
    "MlpPolicy",
    "load_mlp",
    "read_model_json",
    "sb3_algo_of",
]

SB3_ALGOS = ("dqn", "ppo", "a2c")

UNPICKLE_HINT = (
    "pass --allow-unpickle (or --expert sb3-unpickle:PATH) to use stable-baselines3's own "
    "loader, which unpickles the zip and can run code from it: only for a file you trust"
)
"""The opt-in named by every refusal that SB3's own loader might not share."""

_TORCH_ACT = "<class 'torch.nn.modules.activation.{}'>"
ACTIVATIONS = ("ReLU", "Tanh", "LeakyReLU", "ELU", "SiLU", "GELU", "Sigmoid")
"""torch activations (built with their default arguments, as SB3 does) read from
``policy_kwargs["activation_fn"]``."""

_DEFAULT_ACTIVATION = {"dqn": "ReLU", "ppo": "Tanh", "a2c": "Tanh"}
_POLICY_INIT = {"dqn": "DQNPolicy.__init__", "ppo": "ActorCriticPolicy.__init__"}
_POLICY_MODULE = {
    "dqn": "stable_baselines3.dqn.policies",
    "ppo": "stable_baselines3.common.policies",
}
_NO_EFFECT_KWARGS = frozenset(
    {
        # shapes are read from the tensors; the rest matters for training or for
        # continuous actions only, not for a greedy discrete action
        "net_arch",
        "ortho_init",
        "optimizer_class",
        "optimizer_kwargs",
        "normalize_images",
        "share_features_extractor",
        "log_std_init",
        "full_std",
        "use_expln",
        "squash_output",
    }
)
_FLATTEN = "<class 'stable_baselines3.common.torch_layers.FlattenExtractor'>"
_LAYER_KEY = re.compile(r"(\d+)\.(weight|bias)")


class ExpertLoadError(ValueError):
    """A model file that cannot serve as a LunarLander expert."""


def _refuse(path: Path, what: str, hint: bool = True) -> ExpertLoadError:
    return ExpertLoadError(f"{str(path)!r} {what}" + (f"; {UNPICKLE_HINT}" if hint else ""))


@dataclasses.dataclass(frozen=True)
class MlpPolicy:
    """A greedy MLP read from an SB3 zip: ``x -> act(W_0 x + b_0) -> ... -> W_k x + b_k``
    (the activation after every layer but the last), then the argmax of the output
    (``head="q"``, DQN) or the mode of the categorical distribution (``head="logits"``)."""

    algo: str
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activation: str
    head: str

    def __post_init__(self) -> None:
        if self.algo not in SB3_ALGOS or self.head not in ("q", "logits"):
            raise ValueError(f"unknown algorithm {self.algo!r} or head {self.head!r}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {self.activation!r}")
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValueError("an MLP needs as many bias vectors as weight matrices, at least one")
        width = OBS_DIM
        ws, bs = [], []
        for w, b in zip(self.weights, self.biases, strict=True):
            w = np.array(w, dtype=np.float32)
            b = np.array(b, dtype=np.float32)
            if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
                raise ValueError(f"layer shapes {w.shape}, {b.shape} do not follow width {width}")
            width = w.shape[0]
            w.flags.writeable = False
            b.flags.writeable = False
            ws.append(w)
            bs.append(b)
        if width != N_ACTIONS:
            raise ValueError(f"the last layer has {width} outputs, LunarLander has {N_ACTIONS}")
        object.__setattr__(self, "weights", tuple(ws))
        object.__setattr__(self, "biases", tuple(bs))

    @property
    def hidden(self) -> tuple[int, ...]:
        return tuple(w.shape[0] for w in self.weights[:-1])


def read_model_json(path: Path) -> dict[str, Any]:
    """The zip's ``data`` entry parsed as JSON, after checking that ``policy.pth`` exists."""
    if not path.is_file():
        raise ExpertLoadError(f"expert model {str(path)!r} does not exist or is not a file")
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
            if "data" not in names or "policy.pth" not in names:
                raise _refuse(path, "is a zip but not a stable-baselines3 model", hint=False)
            data = json.loads(read_entry(zf, "data"))
    except zipfile.BadZipFile as exc:
        raise _refuse(path, "is not a stable-baselines3 model zip", hint=False) from exc
    except ZIP_ERRORS as exc:
        raise _refuse(path, f"is a damaged zip ({exc})", hint=False) from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise _refuse(path, "has a corrupt 'data' entry", hint=False) from exc
    except WeightsError as exc:
        raise _refuse(path, f"cannot be read: {exc}", hint=False) from exc
    if not isinstance(data, dict):
        raise _refuse(path, "has a 'data' entry that is not a JSON object", hint=False)
    return data


def sb3_algo_of(path: Path, data: dict[str, Any]) -> str:
    """dqn, ppo or a2c, from the policy class's module (readable without unpickling);
    PPO and A2C share the actor-critic policy: only PPO saves ``clip_range``."""
    policy_class = data.get("policy_class")
    module = str(policy_class.get("__module__", "")) if isinstance(policy_class, dict) else ""
    if module.startswith("stable_baselines3.dqn."):
        return "dqn"
    if module.startswith(("stable_baselines3.ppo.", "stable_baselines3.a2c.")):
        return module.split(".")[1]
    if module == "stable_baselines3.common.policies":
        return "ppo" if "clip_range" in data else "a2c"
    raise _refuse(
        path,
        f"holds a policy from {module or 'an unknown module'}; supported: "
        f"{', '.join(SB3_ALGOS)} with a discrete LunarLander action space",
        hint=False,
    )


def _check_spaces(path: Path, data: dict[str, Any]) -> None:
    """The spaces' readable fields: a Box of shape (OBS_DIM,), Discrete(N_ACTIONS) from 0."""
    obs, act = data.get("observation_space"), data.get("action_space")
    if not isinstance(obs, dict) or not isinstance(act, dict):
        raise _refuse(path, "has no readable observation or action space")
    if not str(obs.get(":type:", "")).endswith(".spaces.box.Box'>") or not isinstance(
        obs.get("_shape"), list
    ):
        raise _refuse(
            path, f"has an observation space {obs.get(':type:')} the safe loader cannot read"
        )
    shape = tuple(obs["_shape"])
    if shape != (OBS_DIM,):
        raise _refuse(
            path, f"expects observations of shape {shape}, LunarLander has ({OBS_DIM},)", hint=False
        )
    kind = str(act.get(":type:", ""))
    if not kind.endswith(".spaces.discrete.Discrete'>"):
        raise _refuse(
            path, f"has action space {kind}, LunarLander has Discrete({N_ACTIONS})", hint=False
        )
    n, start = str(act.get("n", "")), str(act.get("start", "0"))
    if n != str(N_ACTIONS) or start != "0":
        raise _refuse(
            path,
            f"has action space Discrete({n}, start={start}), LunarLander has Discrete({N_ACTIONS})",
            hint=False,
        )


def _activation(path: Path, algo: str, data: dict[str, Any]) -> str:
    """The policy class (by its readable ``__init__``) and the activation of its MLP."""
    base = "dqn" if algo == "dqn" else "ppo"
    policy_class = data.get("policy_class")
    init = str(policy_class.get("__init__", "")) if isinstance(policy_class, dict) else ""
    module = str(policy_class.get("__module__", "")) if isinstance(policy_class, dict) else ""
    if module != _POLICY_MODULE[base] or not init.startswith(f"<function {_POLICY_INIT[base]} "):
        found = init.split(" ")[1].removesuffix(".__init__") if init.count(" ") >= 2 else "?"
        raise _refuse(path, f"holds a {algo} policy {found} that is not SB3's MlpPolicy")
    kwargs = data.get("policy_kwargs") or {}
    if not isinstance(kwargs, dict):
        raise _refuse(path, "has unreadable policy_kwargs")
    if ":serialized:" in kwargs and kwargs.get(":type:") != "<class 'dict'>":
        raise _refuse(path, f"has policy_kwargs of type {kwargs.get(':type:')}")
    activation = _DEFAULT_ACTIVATION[algo]
    for key, value in kwargs.items():
        if key in (":type:", ":serialized:") or key in _NO_EFFECT_KWARGS:
            continue
        if key == "activation_fn":
            names = [a for a in ACTIVATIONS if value == _TORCH_ACT.format(a)]
            if not names:
                raise _refuse(
                    path, f"uses the activation {value}, which the safe loader does not build"
                )
            activation = names[0]
        elif key == "features_extractor_class" and value == _FLATTEN:
            continue
        elif key == "features_extractor_kwargs" and value in ({}, None):
            continue
        else:
            raise _refuse(path, f"sets policy_kwargs[{key!r}] = {str(value)[:80]}")
    return activation


def _chain(path: Path, state: dict[str, np.ndarray], prefix: str) -> list[tuple[np.ndarray, ...]]:
    """The (weight, bias) pairs of an ``nn.Sequential`` of linear layers at indices 0, 2, .."""
    layers: dict[int, dict[str, np.ndarray]] = {}
    for key, value in state.items():
        if key.startswith(prefix):
            m = _LAYER_KEY.fullmatch(key[len(prefix) :])
            if m is None:
                raise _refuse(path, f"has a tensor {key!r} that is not of a linear layer")
            layers.setdefault(int(m.group(1)), {})[m.group(2)] = value
    if sorted(layers) != list(range(0, 2 * len(layers), 2)) or any(
        set(p) != {"weight", "bias"} for p in layers.values()
    ):
        raise _refuse(
            path, f"has layers {sorted(layers)} under {prefix!r}, not linear ones at 0, 2, .."
        )
    return [(layers[i]["weight"], layers[i]["bias"]) for i in sorted(layers)]


def _network(path: Path, algo: str, state: dict[str, np.ndarray]) -> list[tuple[np.ndarray, ...]]:
    """The policy's layers in order, refusing any tensor that is not of the expected MLP."""
    if algo == "dqn":
        own, ignored = ("q_net.q_net.",), ("q_net_target.q_net.",)
    else:
        own, ignored = (
            ("mlp_extractor.policy_net.", "action_net."),
            (
                "mlp_extractor.value_net.",
                "value_net.",
            ),
        )
    head = {"action_net.weight", "action_net.bias", "value_net.weight", "value_net.bias"}
    for key in state:
        if not key.startswith(own + ignored):
            raise _refuse(path, f"has a tensor {key!r} that SB3's MlpPolicy for {algo} has not")
        if key.startswith(("action_net.", "value_net.")) and key not in head:
            raise _refuse(path, f"has a tensor {key!r} that SB3's MlpPolicy for {algo} has not")
    _chain(path, state, ignored[0])  # the target or value network: checked for form, not used
    if algo == "dqn":
        layers = _chain(path, state, own[0])
    else:
        if "action_net.weight" not in state or "action_net.bias" not in state:
            raise _refuse(path, "has no action_net tensors")
        layers = [
            *_chain(path, state, own[0]),
            (state["action_net.weight"], state["action_net.bias"]),
        ]
    if not layers:
        raise _refuse(path, f"has no {own[0]} layers")
    for w, b in layers:
        if w.dtype != np.float32 or b.dtype != np.float32:
            raise _refuse(path, f"has {w.dtype} weights, not float32")
    return layers


def load_mlp(path: str | Path) -> MlpPolicy:
    """The greedy policy of an SB3 DQN/PPO/A2C ``MlpPolicy`` zip, read without unpickling."""
    path = Path(path)
    data = read_model_json(path)
    algo = sb3_algo_of(path, data)
    _check_spaces(path, data)
    activation = _activation(path, algo, data)
    try:
        with zipfile.ZipFile(path) as zf:
            state = read_state_dict(read_entry(zf, "policy.pth"))
    except WeightsError as exc:
        raise _refuse(path, f"has a policy.pth the safe loader cannot read: {exc}") from exc
    except ZIP_ERRORS as exc:
        raise _refuse(path, f"is a damaged zip ({exc})", hint=False) from exc
    layers = _network(path, algo, state)
    try:
        return MlpPolicy(
            algo=algo,
            weights=tuple(w for w, _ in layers),
            biases=tuple(b for _, b in layers),
            activation=activation,
            head="q" if algo == "dqn" else "logits",
        )
    except ValueError as exc:
        raise _refuse(path, f"has network shapes the safe loader cannot use: {exc}") from exc
