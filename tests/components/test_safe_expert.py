"""The default SB3 expert loader (``--expert sb3:PATH``) unpickles nothing.

Every zip here is saved by stable-baselines3 itself (tiny networks, weights redrawn so
that the greedy actions vary); crafted zips replace one entry of such a zip with a pickle
whose ``__reduce__`` creates a marker file. Each payload test also shows the payload is
live: SB3's own loader (``sb3-unpickle:``), or ``torch.load(weights_only=False)`` for the
weights, does create the marker.
"""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import shlex
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import A2C, DQN, PPO

from components.env import rollout
from components.experts import (
    UNPICKLE_HINT,
    ExpertLoadError,
    HeuristicExpert,
    SB3Expert,
    SB3UnpickledExpert,
    allow_unpickle,
    load_expert,
)
from components.sb3_safe import MlpPolicy

ALGOS = {"dqn": DQN, "ppo": PPO, "a2c": A2C}
MODELS = {
    # name: (algo, policy_kwargs)
    "dqn": ("dqn", {"net_arch": [32, 32]}),
    "dqn-tanh": ("dqn", {"net_arch": [16], "activation_fn": torch.nn.Tanh}),
    "ppo": ("ppo", {"net_arch": [32, 32]}),
    "a2c-relu": ("a2c", {"net_arch": {"pi": [16, 16], "vf": [8]}, "activation_fn": torch.nn.ReLU}),
    "ppo-hardswish": ("ppo", {"net_arch": [16], "activation_fn": torch.nn.Hardswish}),
    "dqn-relu-named": ("dqn", {"net_arch": [32, 32], "activation_fn": torch.nn.ReLU}),
}


def _save(path: Path, algo: str, policy_kwargs: dict, seed: int) -> Path:
    kwargs = {"buffer_size": 100, "learning_starts": 0} if algo == "dqn" else {"n_steps": 8}
    if algo == "ppo":
        kwargs["batch_size"] = 8
    model = ALGOS[algo](
        "MlpPolicy",
        "LunarLander-v3",
        policy_kwargs=policy_kwargs,
        device="cpu",
        seed=seed,
        **kwargs,
    )
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():  # an untrained net mostly picks one action: redraw the weights
        for p in model.policy.parameters():
            scale = 2.0 / p.shape[-1] ** 0.5 if p.ndim == 2 else 0.1
            p.copy_(torch.randn(p.shape, generator=gen) * scale)
    model.save(path)
    return path


@pytest.fixture(scope="module")
def zips(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("sb3")
    return {
        name: _save(d / f"{name}.zip", algo, kw, seed)
        for seed, (name, (algo, kw)) in enumerate(MODELS.items())
    }


@pytest.fixture(scope="module")
def states() -> np.ndarray:
    """500 states: 300 from real LunarLander episodes, 200 drawn around them."""
    real = np.concatenate([t.obs for t in rollout(HeuristicExpert(), [0, 1])])[:300]
    rng = np.random.default_rng(0)
    drawn = rng.normal(0, 1, (200, 8)) * real.std(0) + real.mean(0)
    drawn[:, 6:] = rng.integers(0, 2, (200, 2))
    return np.concatenate([real, drawn]).astype(np.float32)


def _sb3_actions(path: Path, states: np.ndarray) -> np.ndarray:
    algo = MODELS[path.stem][0] if path.stem in MODELS else "dqn"
    model = ALGOS[algo].load(str(path), device="cpu")
    return np.asarray(model.predict(states, deterministic=True)[0]).reshape(-1)


@pytest.mark.parametrize("name", ["dqn", "dqn-tanh", "ppo", "a2c-relu"])
def test_predictions_equal_sb3(name, zips, states):
    path = zips[name]
    expert = load_expert(f"sb3:{path}")
    assert isinstance(expert, SB3Expert) and expert.name == f"sb3:{MODELS[name][0]}"
    ours = expert.predict(states)
    ref = _sb3_actions(path, states)
    assert ours.dtype == np.int64 and ours.shape == (len(states),)
    assert len(set(ref.tolist())) >= 3, "too few distinct actions for a meaningful test"
    np.testing.assert_array_equal(ours, ref)
    one_by_one = np.concatenate([expert.predict(s) for s in states[:40]])
    np.testing.assert_array_equal(one_by_one, ref[:40])
    # the comparison is sensitive: the same weights with another activation disagree
    p = expert.policy
    other = "ReLU" if p.activation != "ReLU" else "Tanh"
    wrong = SB3Expert(MlpPolicy(p.algo, p.weights, p.biases, other, p.head), str(path))
    assert (wrong.predict(states) != ref).sum() > 0


def test_activation_and_algorithm_read_from_json(zips):
    assert SB3Expert.load(zips["dqn"]).policy.activation == "ReLU"  # DQN's default
    assert SB3Expert.load(zips["ppo"]).policy.activation == "Tanh"  # PPO's default
    assert SB3Expert.load(zips["dqn-tanh"]).policy.activation == "Tanh"
    a2c = SB3Expert.load(zips["a2c-relu"])
    assert (a2c.algo, a2c.policy.activation, a2c.policy.hidden) == ("a2c", "ReLU", (16, 16))


@pytest.fixture
def no_unpickling(monkeypatch):
    import cloudpickle

    def refuse(*args, **kwargs):
        raise AssertionError("a model was unpickled")

    for mod, name in [
        (pickle, "loads"),
        (pickle, "load"),
        (pickle, "Unpickler"),
        (pickle, "_Unpickler"),
        (cloudpickle, "loads"),
        (cloudpickle, "load"),
        (torch, "load"),
    ]:
        monkeypatch.setattr(mod, name, refuse)


def test_default_loader_calls_no_unpickler(zips, states, no_unpickling):
    acts = load_expert(f"sb3:{zips['dqn-relu-named']}").predict(states)
    assert acts.shape == (len(states),)
    # the check would catch SB3's own loader
    with pytest.raises(ExpertLoadError, match="a model was unpickled"):
        load_expert(f"sb3-unpickle:{zips['dqn-relu-named']}")


class _Touch:
    """Unpickling this runs ``touch MARKER`` in a shell."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {shlex.quote(str(self.marker))}",))


def _rewrite(src: Path, dst: Path, **entries: bytes) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            zout.writestr(item, entries.get(item.filename, zin.read(item.filename)))
    return dst


def _with_payload(src: Path, dst: Path, entry: str, marker: Path) -> Path:
    with zipfile.ZipFile(src) as zf:
        data = json.loads(zf.read("data"))
    assert ":serialized:" in data[entry]  # SB3 did pickle this entry
    data[entry][":serialized:"] = base64.b64encode(pickle.dumps(_Touch(marker))).decode()
    return _rewrite(src, dst, data=json.dumps(data).encode())


@pytest.mark.parametrize("entry", ["observation_space", "policy_kwargs", "lr_schedule"])
def test_pickle_payload_in_data_never_runs(entry, zips, states, tmp_path):
    clean = zips["dqn-relu-named"]
    marker = tmp_path / "pwned"
    evil = _with_payload(clean, tmp_path / "evil.zip", entry, marker)
    expert = load_expert(f"sb3:{evil}")
    assert not marker.exists()
    np.testing.assert_array_equal(expert.predict(states), SB3Expert.load(clean).predict(states))
    np.testing.assert_array_equal(expert.predict(states), _sb3_actions(clean, states))
    assert not marker.exists()
    # the payload is live: SB3's own loader runs it
    try:
        load_expert(f"sb3-unpickle:{evil}")
    except ExpertLoadError:
        pass  # a space or schedule replaced by os.system's return value
    assert marker.exists()


def _evil_weights(marker: Path) -> bytes:
    buf = io.BytesIO()
    torch.save({"q_net.q_net.0.weight": _Touch(marker)}, buf)
    return buf.getvalue()


def test_pickle_payload_in_weights_is_refused(zips, tmp_path, no_unpickling):
    marker = tmp_path / "pwned"
    weights = _evil_weights(marker)
    evil = _rewrite(zips["dqn"], tmp_path / "evil.zip", **{"policy.pth": weights})
    with pytest.raises(ExpertLoadError) as err:
        load_expert(f"sb3:{evil}")
    msg = str(err.value)
    assert "\n" not in msg and "posix.system" in msg and "--allow-unpickle" in msg, msg
    assert not marker.exists()


def test_pickle_payload_in_weights_is_live(zips, tmp_path):
    marker = tmp_path / "pwned"
    weights = _evil_weights(marker)
    evil = _rewrite(zips["dqn"], tmp_path / "evil.zip", **{"policy.pth": weights})
    # SB3's own loader reads weights with weights_only=True, which refuses it too
    with pytest.raises(ExpertLoadError, match="cannot load"):
        load_expert(f"sb3-unpickle:{evil}")
    assert not marker.exists()
    torch.load(io.BytesIO(weights), weights_only=False)  # a full unpickler runs it
    assert marker.exists()


def _tamper_json(src: Path, dst: Path, edit) -> Path:
    with zipfile.ZipFile(src) as zf:
        data = json.loads(zf.read("data"))
    edit(data)
    return _rewrite(src, dst, data=json.dumps(data).encode())


def _tamper_weights(src: Path, dst: Path, edit, **save_kwargs) -> Path:
    with zipfile.ZipFile(src) as zf:
        state = torch.load(io.BytesIO(zf.read("policy.pth")), weights_only=True)
    edit(state)
    buf = io.BytesIO()
    torch.save(state, buf, **save_kwargs)
    return _rewrite(src, dst, **{"policy.pth": buf.getvalue()})


def _cnn(data):
    data["policy_class"]["__init__"] = "<function CnnPolicy.__init__ at 0x0>"


def _extractor(data):
    data["policy_kwargs"]["features_extractor_class"] = "<class 'my.Extractor'>"


def _unknown_kwarg(data):
    data["policy_kwargs"]["dueling"] = True


def _extra_tensor(state):
    state["q_net.q_net.1.weight"] = torch.ones(3)


def _bad_shape(state):
    state["q_net.q_net.2.weight"] = torch.ones(32, 5)


def _no_bias(state):
    del state["q_net.q_net.0.bias"]


@pytest.mark.parametrize(
    "make, needle",
    [
        (
            lambda z, d: z["ppo-hardswish"],
            "uses the activation <class 'torch.nn.modules.activation.Hardswish'>",
        ),
        (
            lambda z, d: _tamper_json(z["dqn-relu-named"], d, _cnn),
            "CnnPolicy that is not SB3's MlpPolicy",
        ),
        (lambda z, d: _tamper_json(z["dqn-relu-named"], d, _extractor), "features_extractor_class"),
        (
            lambda z, d: _tamper_json(z["dqn-relu-named"], d, _unknown_kwarg),
            "policy_kwargs['dueling']",
        ),
        (lambda z, d: _tamper_weights(z["dqn"], d, _extra_tensor), "not linear ones at 0, 2"),
        (lambda z, d: _tamper_weights(z["dqn"], d, _bad_shape), "network shapes"),
        (lambda z, d: _tamper_weights(z["dqn"], d, _no_bias), "not linear ones at 0, 2"),
        (
            lambda z, d: _tamper_weights(
                z["dqn"], d, lambda s: None, _use_new_zipfile_serialization=False
            ),
            "not in torch's zip format",
        ),
    ],
    ids=["activation", "cnn", "extractor", "kwarg", "extra", "shape", "bias", "legacy"],
)
def test_unreadable_zip_refused_naming_the_opt_in(make, needle, zips, tmp_path):
    path = make(zips, tmp_path / "model.zip")
    with pytest.raises(ExpertLoadError) as err:
        load_expert(f"sb3:{path}")
    msg = str(err.value)
    assert needle in msg and msg.endswith(UNPICKLE_HINT) and "\n" not in msg, msg


def test_opt_in_loads_what_the_safe_loader_refuses(zips, states):
    path = zips["ppo-hardswish"]
    expert = load_expert(allow_unpickle(f"sb3:{path}"))
    assert isinstance(expert, SB3UnpickledExpert) and expert.name == "sb3:ppo"
    np.testing.assert_array_equal(expert.predict(states), _sb3_actions(path, states))
    assert allow_unpickle("heuristic") == "heuristic"
    assert allow_unpickle(f"sb3-unpickle:{path}") == f"sb3-unpickle:{path}"


@pytest.mark.parametrize("spec", ["sb3-unpickle:", "sb3-unpickled:x.zip"])
def test_unknown_unpickle_spec(spec):
    with pytest.raises(ValueError, match=r"unknown expert .* 'sb3-unpickle:PATH'"):
        load_expert(spec)


def _cli(capsys, argv) -> tuple[int, list[str]]:
    from harness.cli import main

    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, [line for line in err.strip().splitlines() if line.startswith("lfd-arena:")]


@pytest.mark.parametrize("command", ["sweep", "tournament"])
def test_cli_refusal_is_one_line_naming_the_flag(command, zips, tmp_path, capsys):
    out = tmp_path / "out"
    argv = [command, "--fast", "--expert", f"sb3:{zips['ppo-hardswish']}", "--out", out, "-q"]
    code, lines = _cli(capsys, argv)
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith("lfd-arena: error: ") and "pass --allow-unpickle" in lines[0]
    assert not out.exists()


def test_cli_flag_routes_to_sb3_loader(zips, tmp_path, capsys):
    """``--allow-unpickle`` turns ``sb3:`` into ``sb3-unpickle:``: the zip with a payload
    in its weights is then refused by SB3's loader (weights_only), with SB3's message."""
    from harness.cli import build_parser
    from harness.cli.tournament import config_from_args

    evil = _rewrite(
        zips["dqn"], tmp_path / "evil.zip", **{"policy.pth": _evil_weights(tmp_path / "m")}
    )
    argv = [
        "sweep",
        "--fast",
        "--allow-unpickle",
        "--expert",
        f"sb3:{evil}",
        "--out",
        tmp_path / "o",
    ]
    code, lines = _cli(capsys, [*argv, "-q"])
    assert code == 2 and len(lines) == 1 and "cannot load" in lines[0], lines
    assert not (tmp_path / "m").exists()
    args = build_parser().parse_args(
        ["tournament", "--fast", "--allow-unpickle", "--expert", f"sb3:{zips['ppo-hardswish']}"]
    )
    assert config_from_args(args).expert == f"sb3-unpickle:{zips['ppo-hardswish']}"
    code, lines = _cli(capsys, ["sweep", "--resume", tmp_path / "o", "--allow-unpickle"])
    assert code == 2 and "does not combine with --allow-unpickle" in lines[0], lines


def test_weights_reader_equals_torch_load():
    """Views with strides and offsets, shared storages, other dtypes and empty tensors read
    as ``torch.load(weights_only=True)`` reads them."""
    from components.torch_weights import read_state_dict

    base = torch.arange(24, dtype=torch.float32).reshape(4, 6)
    state = {
        "t": base.t(),
        "slice": base[1:, 2:5],
        "row": base[2],
        "f64": torch.linspace(0, 1, 7, dtype=torch.float64),
        "i64": torch.tensor([3, -1, 2**40]),
        "empty": torch.zeros(0, 3),
        "scalar": torch.tensor(2.5),
    }
    buf = io.BytesIO()
    torch.save(state, buf)
    ours = read_state_dict(buf.getvalue())
    ref = torch.load(io.BytesIO(buf.getvalue()), weights_only=True)
    assert set(ours) == set(ref)
    for k, v in ref.items():
        assert ours[k].dtype == v.numpy().dtype and ours[k].shape == tuple(v.shape), k
        np.testing.assert_array_equal(ours[k], v.numpy())


def test_weights_reader_refuses_a_short_storage(zips):
    from components.torch_weights import WeightsError, read_state_dict

    with zipfile.ZipFile(zips["dqn"]) as zf:
        blob = zf.read("policy.pth")
    src = zipfile.ZipFile(io.BytesIO(blob))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            dst.writestr(item, data[:8] if item.filename.endswith("/data/0") else data)
    with pytest.raises(WeightsError, match="shorter than declared"):
        read_state_dict(out.getvalue())


def test_weights_reader_refuses_a_view_too_large_to_copy():
    """A 4-byte storage viewed with stride 0 as 2**27 floats (512 MB once copied)."""
    from components.torch_weights import WeightsError, read_state_dict

    buf = io.BytesIO()
    torch.save({"w": torch.ones(1).expand(2**27)}, buf)
    assert len(buf.getvalue()) < 10_000
    with pytest.raises(WeightsError, match="tensors exceed"):
        read_state_dict(buf.getvalue())
