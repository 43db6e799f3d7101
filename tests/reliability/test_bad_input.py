"""Bad input through the real ``lfd-arena`` entry point: each case ends in one line
``lfd-arena: error: ...`` naming the problem, exit code 2, no traceback, and nothing
written or overwritten (the output tree is compared byte for byte before and after).

Complements tests/e2e/test_cli.py (range checks of sweep and tournament options) and
tests/recordings/test_rec_errors.py (damaged recordings through the reader)."""

from __future__ import annotations

import hashlib
import zipfile
from pathlib import Path

import pytest

from harness.cli import main


def snapshot(root: Path) -> dict[str, str]:
    if not root.exists():
        return {}
    return {
        str(p.relative_to(root)): (
            hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
        )
        for p in sorted(root.rglob("*"))
    }


def run_bad(capsys, argv, needle, watch: Path) -> None:
    before = snapshot(watch)
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert lines and lines[-1].startswith("lfd-arena: error:"), err
    assert needle in lines[-1], lines[-1]
    assert "Traceback" not in err
    # Ray may print its own worker notices; ours is exactly one line
    assert sum(line.startswith("lfd-arena:") for line in lines) == 1
    assert snapshot(watch) == before


@pytest.fixture(scope="module")
def model_zips(tmp_path_factory):
    """Real stable-baselines3 zips that cannot serve as a LunarLander expert, and fakes."""
    from stable_baselines3 import DQN, SAC

    d = tmp_path_factory.mktemp("zips")
    SAC("MlpPolicy", "Pendulum-v1", buffer_size=100, learning_starts=0).save(d / "sac.zip")
    DQN("MlpPolicy", "CartPole-v1", buffer_size=100).save(d / "cartpole.zip")
    with zipfile.ZipFile(d / "other.zip", "w") as z:
        z.writestr("hello.txt", "not a model")
    (d / "garbage.zip").write_bytes(b"PK\x03\x04" + b"\x00garbage" * 64)
    (d / "empty.zip").write_bytes(b"")
    return d


@pytest.mark.parametrize(
    "name, needle",
    [
        ("sac.zip", "supported: dqn, ppo, a2c"),  # the wrong algorithm (continuous actions)
        ("cartpole.zip", "expects observations of shape (4,)"),  # another observation space
        ("other.zip", "is a zip but not a stable-baselines3 model"),
        ("garbage.zip", "is not a stable-baselines3 model zip"),
        ("empty.zip", "is not a stable-baselines3 model zip"),
        ("missing.zip", "does not exist"),
    ],
)
@pytest.mark.parametrize("command", ["sweep", "tournament"])
def test_bad_expert_model(command, name, needle, model_zips, tmp_path, capsys):
    out = tmp_path / "out"
    run_bad(
        capsys,
        [command, "--fast", "--expert", f"sb3:{model_zips / name}", "--out", out, "-q"],
        needle,
        tmp_path,
    )
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["tournament", "--fixed-sigma", "nan"], "sigma must be in [0, 1], got nan"),
        (["tournament", "--fixed-sigma", "-0.1"], "sigma must be in [0, 1]"),
        (["tournament", "--beta-hi", "nan"], "beta_hi must be finite and >= 0"),
        (["tournament", "--beta-mid", "-0.5"], "beta_mid must be finite and >= 0"),
        (["tournament", "--n-partitions", "-3"], "n_partitions must be >= 1"),
        (["tournament", "--rounds", "0"], "rounds must be >= 1"),
        (["tournament", "--expert-strategies", "fixed,bogus"], "unknown expert strategy 'bogus'"),
        (["tournament", "--attack", "bogus"], "unknown attack 'bogus'"),
        (["tournament", "--env", "Bogus-v0"], "unknown environment 'Bogus-v0'"),
        (["tournament", "--expert-strategies", "fixed:1.5"], "sigma must be in [0, 1]"),
        (["tournament", "--expert-strategies", "fixed:abc"], "'abc' is not a sigma"),
        (["tournament", "--memory", "forever"], "unknown memory 'forever'"),
        (["tournament", "--dagger", "-2"], "dagger must be >= 0"),
        (["tournament", "--expert-attacks", "bogus"], "unknown attack 'bogus'"),
        (["tournament", "--fast", "--preset", "figure3"], "--fast and --preset do not combine"),
        (["sweep", "--sigmas", "0,nan"], "sigma must be in [0, 1], got nan"),
        (["sweep", "--sigmas", "0,-1"], "sigma must be in [0, 1]"),
        (["sweep", "--attack", "bogus"], "unknown attack 'bogus'"),
        (["sweep", "--n-trusted", "0"], "n_trusted must be in"),
        (["sweep", "--partition-init", "bogus"], "partition_init must be one of trusted, pooled"),
        (["sweep", "--demo-max-rejected", "5"], "demo_max_rejected must be in [0, 5) or none"),
    ],
)
def test_bad_values(argv, needle, tmp_path, capsys):
    run_bad(capsys, [*argv, "--out", tmp_path / "out"], needle, tmp_path)
    assert not (tmp_path / "out").exists()


def test_a_count_that_is_not_one_is_an_argparse_error(tmp_path, capsys):
    """``--demo-max-rejected two``: argparse's one-line usage error, exit code 2."""
    with pytest.raises(SystemExit) as exit_:
        main(["sweep", "--demo-max-rejected", "two", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2
    assert "expected an integer or 'none', got 'two'" in err[-1]
    assert not (tmp_path / "out").exists()


def test_partitions_longer_than_a_trajectory(ray_session, tmp_path, capsys):
    """Found only when an actor sees the trajectories: still one line, and the run
    directory it had started is removed again."""
    run_bad(
        capsys,
        [
            "tournament",
            "--fast",
            "--n-partitions",
            "400",
            "--out",
            tmp_path / "runs",
            "--run-id",
            "r",
            "-q",
        ],
        "exceeds the shortest trajectory",
        tmp_path,
    )
    assert not (tmp_path / "runs" / "r").exists()


@pytest.mark.parametrize("command", ["sweep", "tournament"])
def test_unwritable_output(command, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("a file, not a directory")
    run_bad(
        capsys, [command, "--fast", "--out", blocker / "sub", "-q"], "is not writable", tmp_path
    )
    run_bad(
        capsys,
        [command, "--fast", "--out", "/proc/lfd-arena-test", "-q"],
        "is not writable",
        tmp_path,
    )


def test_tournament_refuses_an_existing_run(tmp_path, capsys):
    run = tmp_path / "runs" / "r"
    run.mkdir(parents=True)
    (run / "results.json").write_text('{"earlier": true}')
    (run / "tournament.mcap").write_bytes(b"earlier recording")
    run_bad(
        capsys,
        ["tournament", "--fast", "--out", tmp_path / "runs", "--run-id", "r", "-q"],
        "--overwrite",
        tmp_path,
    )


@pytest.mark.parametrize(
    "kind, needle",
    [
        ("missing", "no such file"),
        ("empty", "empty"),
        ("not-mcap", "not an MCAP file"),
        ("truncated", ""),
    ],
)
@pytest.mark.parametrize("command", ["audit", "replay"])
def test_bad_recording(command, kind, needle, tmp_path, capsys, heuristic_pool):
    from recordings.writer import RecordingWriter

    path = tmp_path / "run.mcap"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "not-mcap":
        path.write_text("hello, not a recording\n" * 20)
    elif kind == "truncated":
        good = tmp_path / "good.mcap"
        with RecordingWriter(good, config={"test": True}) as w:
            for t in heuristic_pool:
                w.write_demo(t, match="m", round=0)
        path.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
        good.unlink()
    argv = [command, path] + (["--out", tmp_path / "out.rrd"] if command == "replay" else [])
    run_bad(capsys, argv, needle, tmp_path)
    assert not (tmp_path / "out.rrd").exists()
