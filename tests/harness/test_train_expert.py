"""train-expert through the CLI with a tiny budget: a real SB3 DQN trained, saved, reloaded."""

from harness.cli import main


def test_train_expert_tiny(tmp_path, capsys):
    out = tmp_path / "dqn.zip"
    code = main(
        [
            "train-expert",
            "--algo",
            "dqn",
            "--out",
            str(out),
            "--timesteps",
            "300",
            "--n-eval",
            "1",
            "-q",
        ]
    )
    assert code == 0
    assert out.stat().st_size > 1000
    assert "mean" in capsys.readouterr().out
    from components.experts import load_expert

    assert load_expert(f"sb3:{out}").algo == "dqn"
    # refuses to overwrite
    assert main(["train-expert", "--out", str(out), "--timesteps", "10", "-q"]) == 2
    assert "exists" in capsys.readouterr().err
