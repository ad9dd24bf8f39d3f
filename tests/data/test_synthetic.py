import numpy as np

from cpidlm.data.synthetic import DEFAULT_PARAM_RANGES, generate_platoons
from cpidlm.physics.idm import PARAM_NAMES


def test_same_seed_same_data_other_seed_other_data():
    a = generate_platoons(n_platoons=3, duration=20.0, seed=5).platoons
    b = generate_platoons(n_platoons=3, duration=20.0, seed=5).platoons
    c = generate_platoons(n_platoons=3, duration=20.0, seed=6).platoons
    np.testing.assert_array_equal(a[1].x, b[1].x)
    assert not np.allclose(a[1].x, c[1].x)


def test_heterogeneous_drifting_drivers_and_stop_and_go():
    result = generate_platoons(n_platoons=20, duration=60.0, seed=0)
    platoons = result.platoons
    assert len(platoons) == 20 and all(p.n_vehicles == 6 and p.n_steps == 601 for p in platoons)
    params = np.stack([p.meta["idm_params"] for p in platoons])  # (P, 5 followers, T, 5)
    for i, name in enumerate(PARAM_NAMES):
        lo, hi = DEFAULT_PARAM_RANGES[name]
        base = params[..., 0, i]
        assert base.std() > 0.1 * (hi - lo)  # drivers differ
    drift = params.max(axis=2) / params.min(axis=2)
    assert (drift > 1.05).mean() > 0.9  # and each drifts in time
    leader_v = np.stack([p.v[0] for p in platoons])
    assert (leader_v.min(axis=1) < 1.5).mean() > 0.3  # many leaders nearly stop
    assert all((p.gap > 0).all() for p in platoons)
    assert np.abs(np.concatenate([p.a.ravel() for p in platoons])).max() < 6.0


def test_followers_obey_the_idm_up_to_noise():
    p = generate_platoons(
        n_platoons=1, duration=30.0, seed=2, noise_x=0.0, noise_v=0.0, noise_a=0.0
    ).platoons[0]
    # Euler: v[k+1] = v[k] + a[k] dt for the followers
    np.testing.assert_allclose(
        p.v[1:, 1:], np.clip(p.v[1:, :-1] + p.a[1:, :-1] * p.dt, 0, None), atol=1e-9
    )
    noisy = generate_platoons(n_platoons=1, duration=30.0, seed=2).platoons[0]
    assert 0.03 < np.std(noisy.v - p.v) < 0.07
