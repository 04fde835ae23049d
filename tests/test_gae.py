import numpy as np

from tscl.rl.gae import gae


def test_gae_matches_a_hand_computed_example():
    # One actor, three steps; the episode ends with the second action.
    rewards = np.array([[1.0], [0.0], [2.0]], dtype=np.float32)
    values = np.array([[0.5], [0.4], [0.3]], dtype=np.float32)
    dones = np.array([[False], [True], [False]])
    last_values = np.array([0.6], dtype=np.float32)
    advantages, returns = gae(rewards, values, dones, last_values, discount=0.9, gae_lambda=0.8)
    # t=2: delta = 2 + 0.9*0.6 - 0.3 = 2.24                 A = 2.24
    # t=1: done, delta = 0 - 0.4 = -0.4                      A = -0.4
    # t=0: delta = 1 + 0.9*0.4 - 0.5 = 0.86                  A = 0.86 + 0.9*0.8*(-0.4) = 0.572
    np.testing.assert_allclose(advantages[:, 0], [0.572, -0.4, 2.24], rtol=1e-6)
    np.testing.assert_allclose(returns[:, 0], [1.072, 0.0, 2.54], rtol=1e-6)


def test_lambda_one_gives_discounted_returns_minus_values():
    rewards = np.array([[1.0, 0.0], [1.0, 1.0]], dtype=np.float32)
    values = np.zeros((2, 2), dtype=np.float32)
    dones = np.zeros((2, 2), dtype=bool)
    advantages, _ = gae(rewards, values, dones, np.array([10.0, 0.0], np.float32), 0.5, 1.0)
    np.testing.assert_allclose(advantages, [[1 + 0.5 + 0.25 * 10, 0 + 0.5], [1 + 0.5 * 10, 1]])
