"""Where the reward is most sensitive to the state (components.reward_grad)."""

import numpy as np

from components.reward_grad import shaping_grad_norm


def test_analytic_shaping_gradient_is_degenerate(heuristic_pool):
    obs = np.concatenate([t.obs for t in heuristic_pool[:5]])
    g = shaping_grad_norm(obs)
    moving = np.linalg.norm(obs[:, 2:4], axis=1) > 1e-3
    # ~173.2 = sqrt(3) * 100 at every state with non-zero position and velocity
    assert np.allclose(g[moving], np.sqrt(3) * 100, rtol=1e-3)


def test_learned_reward_gradient_peaks_where_the_outcome_is_decided(heuristic_pool, reward_model):
    """LunarLander's large rewards (+10 per leg contact, +-100 at the end) all arrive at
    touchdown, so a model that explains them is steepest late in a landing: in most
    trajectories (more than half) the gradient's peak lies in the second half and its mean
    over the last quarter exceeds that over the first quarter. The analytic shaping
    gradient, constant along a trajectory, can do neither."""
    trajs = heuristic_pool[:10]
    late = steeper_end = 0
    for t in trajs:
        g = reward_model.grad_norms(t)
        assert g.shape == (len(t),) and np.all(np.isfinite(g))
        q = len(t) // 4
        late += np.argmax(g) >= len(t) / 2
        steeper_end += g[-q:].mean() > g[:q].mean()
    assert late > len(trajs) / 2
    assert steeper_end > len(trajs) / 2
