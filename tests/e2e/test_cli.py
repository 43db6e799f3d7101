"""The real CLI, end to end: sweeps, tournaments, and one-line errors for bad input."""

import json

import pytest

from harness.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_fast_sweep_writes_everything(tmp_path, capsys):
    out = tmp_path / "sweep"
    code, stdout, _ = run(
        capsys,
        *("sweep", "--fast", "--out", str(out), "-q", "--learners", "no-defence,defended"),
        *("--demo-max-rejected", "none"),
    )
    assert code == 0, stdout
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["config"]["demo_max_rejected"] is None  # 'none' reached the run, not the default
    keys = {"sigma", "learner", "seed", "mean", "std", "median", "max", "min", "ci95", "episodes"}
    assert doc["points"] and all(keys <= set(p) for p in doc["points"])
    assert {p["learner"] for p in doc["points"]} == {"no-defence", "defended"}
    report = (out / "report.md").read_text()
    assert "Table 1" in report and "255.4" in report  # the paper's numbers side by side
    assert (out / "reward_vs_sigma.png").stat().st_size > 1000
    # the recording holds every demonstration of every point
    from recordings.reader import open_recording

    rec = open_recording(out / "sweep.mcap")
    n_points = len({(p["seed"], p["sigma"], p["attack"]) for p in doc["points"]})
    assert len(list(rec.demos())) == n_points * doc["config"]["n_trajectories"]
    n_mod = sum(p["n_modified"] for p in doc["points"] if p["learner"] == "no-defence")
    assert len(list(rec.modifications())) == n_mod
    # refuses to overwrite a finished sweep
    code, _, err = run(capsys, "sweep", "--fast", "--out", str(out), "-q")
    assert code == 2 and "--overwrite" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["sweep", "--sigmas", "1.5"], "sigma must be in [0, 1]"),
        (["sweep", "--sigmas", "nan"], "sigma must be in [0, 1]"),
        (["sweep", "--attack", "nope"], "unknown attack"),
        (["sweep", "--learners", "nope"], "unknown learner"),
        (["sweep", "--expert", "sb3:/nonexistent/model.zip", "--fast"], "does not exist"),
        (["sweep", "--n-eval", "0"], "n_eval must be in [1, 10000]"),
        (["sweep", "--n-eval", "10001"], "n_eval must be in [1, 10000]"),
        (["sweep", "--locality", "step"], "unknown locality 'step'"),
        (["tournament", "--locality", "step"], "unknown locality 'step'"),
        (["tournament", "--expert-strategies", "nope"], "unknown expert strategy"),
        (["tournament", "--learner-strategies", "nope"], "unknown learner strategy"),
        (["tournament", "--env", "CartPole-v1"], "unknown environment"),
        (["tournament", "--beta-mid", "-1"], "beta_mid must be finite and >= 0"),
        (["tournament", "--n-partitions", "0"], "n_partitions must be >= 1"),
        (["tournament", "--fixed-sigma", "2"], "sigma must be in [0, 1]"),
        (["tournament", "--expert", "sb3:/nonexistent/model.zip"], "does not exist"),
        (["tournament", "--attack", "nope"], "unknown attack"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, needle, capsys, tmp_path):
    code, _, err = run(capsys, *argv, "--out", str(tmp_path / "o"))
    assert code == 2
    lines = err.strip().splitlines()
    assert lines[-1].startswith("lfd-arena: error:") and needle in lines[-1]
    assert not any("Traceback" in ln for ln in lines)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


@pytest.mark.parametrize(
    "toml, needle",
    [
        ("rounds = 3\nbogus = 1\n", "unknown config key(s)"),
        ("rounds = 'three'\n", "must be an integer"),
        ("seeds = 3\n", "must be a list"),
        ("rounds = [\n", "not valid TOML"),
    ],
)
def test_bad_config_file(toml, needle, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    code, _, err = run(capsys, "tournament", "--config", str(cfg), "--out", str(tmp_path / "o"))
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
