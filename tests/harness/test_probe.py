"""The best-response expert's surrogate learner (harness.distributed.actors.probe_arms) on real
heuristic trajectories and real LunarLander episodes."""

from __future__ import annotations

from components.attacks import CostScale
from components.experts import HeuristicExpert
from components.reward_grad import RewardModel
from harness.distributed.actors import fitted_attack, probe_arms
from harness.tournament.config import TournamentConfig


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


def test_the_algorithm_1_surrogate_filters_what_behaviour_cloning_learns_from(heuristic_pool):
    """The probe's Algorithm 1 surrogate (its default filter, on a trusted set of the
    attacker's own) is not fooled by a blatant attack as behaviour cloning is: every
    demonstration modified on 80% of its steps, it lands better than the BC surrogate on the
    same data. A function of its inputs, like the BC probe."""
    from components.experts import generate_trajectories
    from components.learner import DefendedLearner
    from harness.seeds import attacker_seeds

    acfg = TournamentConfig.fast(epochs=4, min_updates=300).actor_config()
    expert = HeuristicExpert()
    model, scale = RewardModel.fit(heuristic_pool, seed=0), CostScale.fit(heuristic_pool)

    def attack_of(name):
        return fitted_attack(name, expert, model, scale, acfg)

    own = generate_trajectories(expert, attacker_seeds(3, acfg.n_trusted))
    surrogate = DefendedLearner(own, acfg.learner, seed=3)
    arms = [(1.0, "reward-gradient")]
    args = (heuristic_pool, attack_of, arms, 3, acfg, 10, "LunarLander-v3")
    (bc,) = probe_arms(*args)
    (alg1,) = probe_arms(*args, surrogate)
    assert alg1 > bc
    assert probe_arms(*args, surrogate) == [alg1]
