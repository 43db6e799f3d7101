"""The best-response expert's surrogate learner (harness.actors.probe_arms) on real
heuristic trajectories and real LunarLander episodes."""

from __future__ import annotations

from components.attacks import CostScale
from components.experts import HeuristicExpert
from components.reward_grad import RewardModel
from harness.actors import fitted_attack, probe_arms
from harness.config import TournamentConfig


def test_a_surrogate_cloned_from_poisoned_data_scores_below_the_clean_one(heuristic_pool):
    """Every demonstration modified by the reward-gradient attack (80% of its steps given the
    action the reward model rates worst) teaches the surrogate bad actions: it must land
    worse than the one cloned from the clean pool. The probe is a function of its inputs."""
    acfg = TournamentConfig.fast(epochs=4, min_updates=300).actor_config()
    expert = HeuristicExpert()
    model, scale = RewardModel.fit(heuristic_pool, seed=0), CostScale.fit(heuristic_pool)

    def attack_of(name):
        return fitted_attack(name, expert, model, scale, acfg)

    arms = [(0.0, "reward-gradient"), (1.0, "reward-gradient")]
    clean, poisoned = probe_arms(heuristic_pool, attack_of, arms, 3, acfg, 10, "LunarLander-v3")
    assert poisoned < clean
    assert probe_arms(heuristic_pool, attack_of, arms, 3, acfg, 10, "LunarLander-v3") == [
        clean,
        poisoned,
    ]
