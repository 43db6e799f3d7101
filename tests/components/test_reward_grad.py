"""Where the reward is most sensitive to the state (components.reward_grad)."""

import numpy as np

from components.reward_grad import shaping_grad_norm


def test_analytic_shaping_gradient_is_degenerate(heuristic_pool):
    obs = np.concatenate([t.obs for t in heuristic_pool[:5]])
    g = shaping_grad_norm(obs)
    moving = np.linalg.norm(obs[:, 2:4], axis=1) > 1e-3
    # ~173.2 = sqrt(3) * 100 at every state with non-zero position and velocity
    assert np.allclose(g[moving], np.sqrt(3) * 100, rtol=1e-3)


def test_learned_reward_gradient_ranking_is_not_degenerate(heuristic_pool, reward_model):
    late = 0
    for t in heuristic_pool[:10]:
        g = reward_model.grad_norms(t)
        assert g.shape == (len(t),)
        assert g.std() / g.mean() > 0.05  # spread out (the analytic gradient's ratio is ~0)
        assert g.max() > 1.2 * np.median(g)  # a real peak, not a constant
        late += np.argmax(g) > 0.5 * len(t)
    assert late >= 7  # the peak sits around touchdown, where the outcome is decided
