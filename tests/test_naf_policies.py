"""The quadratic NAF head: P symmetric positive definite, Q(x, mu) = V, argmax_u Q = mu, NAF-P noise covariance."""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st
from stable_baselines3.common.utils import ConstantSchedule

from sb3_skilltree.naf.network import NAFNetwork, drop_removed_options
from sb3_skilltree.naf.policies import MultiInputPolicy, NAFPolicy


def make_policy(obs_dim: int, action_dim: int, seed: int = 0, **kwargs) -> NAFPolicy:
    th.manual_seed(seed)
    obs_space = spaces.Box(-10.0, 10.0, (obs_dim,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (action_dim,), np.float32)
    kwargs.setdefault("net_arch", [32, 32])
    policy = NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), **kwargs)
    policy.set_training_mode(False)
    return policy


def reference_cholesky(net: NAFNetwork, obs: th.Tensor) -> th.Tensor:
    """L built the slow, obvious way: diag = exp(bounded), strictly lower part filled row by row from tril_indices."""
    n = net.action_dim
    entries = net.l_net(net._latent(obs))
    chol = th.zeros(obs.shape[0], n, n)
    diag = th.exp(net.max_log_diag * th.tanh(entries[:, :n] / net.max_log_diag))
    chol[:, range(n), range(n)] = diag
    rows, cols = th.tril_indices(n, n, offset=-1)
    chol[:, rows, cols] = entries[:, n:]
    return chol


@pytest.mark.parametrize("action_dim", [1, 2, 3, 6])
@pytest.mark.parametrize("share_trunk", [True, False])
def test_cholesky_matches_reference_and_is_lower_triangular(action_dim: int, share_trunk: bool) -> None:
    policy = make_policy(5, action_dim, share_trunk=share_trunk)
    obs = th.randn(64, 5) * 3
    with th.no_grad():
        _, chol = policy.naf_net.mu_and_cholesky(obs)
        expected = reference_cholesky(policy.naf_net, obs)
    th.testing.assert_close(chol, expected)
    assert th.all(th.triu(chol, diagonal=1) == 0)
    assert th.all(th.diagonal(chol, dim1=1, dim2=2) > 0)


@settings(max_examples=25, deadline=None)
@given(
    action_dim=st.integers(1, 6),
    obs_scale=st.floats(0.01, 100.0),
    seed=st.integers(0, 2**16),
)
def test_precision_is_symmetric_positive_definite(action_dim: int, obs_scale: float, seed: int) -> None:
    policy = make_policy(4, action_dim, seed=seed)
    obs = th.randn(32, 4) * obs_scale
    with th.no_grad():
        _, chol = policy.naf_net.mu_and_cholesky(obs)
        advantages = policy.naf_net.evaluate(obs, th.rand(32, action_dim) * 2 - 1).advantages
    # P = L L^T, formed in float64: the algorithm itself never forms P, it uses A = -1/2 ||L^T (u - mu)||^2
    chol = chol.double()
    precision = chol @ chol.transpose(1, 2)
    th.testing.assert_close(precision, precision.transpose(1, 2))
    # A triangular L with a positive diagonal is invertible, so L L^T is positive definite: det L > 0
    assert th.all(th.diagonal(chol, dim1=1, dim2=2) > 0)
    assert th.all(advantages <= 0)
    # Eigenvalues: positive, up to float64 round-off relative to the largest one (for huge inputs the
    # off-diagonal entries grow while the diagonal is bounded, and P becomes badly conditioned)
    eigenvalues = th.linalg.eigvalsh(precision)
    assert th.all(eigenvalues > -1e-12 * eigenvalues[:, -1:]), eigenvalues.min()
    if obs_scale <= 10:
        assert th.all(eigenvalues > 0), eigenvalues.min()
        assert th.all(th.linalg.cholesky_ex(precision).info == 0)


def test_log_diag_is_bounded_so_exp_cannot_overflow() -> None:
    policy = make_policy(3, 2, max_log_diag=5.0)
    with th.no_grad():
        for param in policy.naf_net.parameters():
            param.fill_(1e4)  # absurd weights: the raw diagonal entries are ~1e12
        obs = th.ones(8, 3)
        out = policy.naf_net.evaluate(obs, th.zeros(8, 2))
        _, chol = policy.naf_net.mu_and_cholesky(obs)
    diag = th.diagonal(chol, dim1=1, dim2=2)
    assert th.all(th.isfinite(diag)) and th.all(diag <= np.exp(5.0) * (1 + 1e-5))
    assert th.all(th.isfinite(out.log_det)) and th.all(out.log_det <= 2 * 2 * 5.0 + 1e-4)


@pytest.mark.parametrize("action_dim", [1, 2, 4])
def test_q_at_mu_equals_value_and_advantage_is_quadratic_form(action_dim: int) -> None:
    policy = make_policy(6, action_dim)
    net = policy.naf_net
    obs = th.randn(50, 6)
    with th.no_grad():
        mu = net(obs)
        at_mu = net.evaluate(obs, mu)
        actions = th.rand(50, action_dim) * 2 - 1
        out = net.evaluate(obs, actions)
        precision = net.precision(obs)
    th.testing.assert_close(at_mu.q_values, at_mu.values)
    th.testing.assert_close(at_mu.advantages, th.zeros_like(at_mu.advantages))
    th.testing.assert_close(out.values, net.value(obs))
    delta = (actions - mu).unsqueeze(-1)
    expected = -0.5 * (delta.transpose(1, 2) @ precision @ delta).squeeze(-1)
    th.testing.assert_close(out.advantages, expected, rtol=1e-4, atol=1e-5)
    th.testing.assert_close(out.q_values, out.values + out.advantages)
    assert th.all(out.advantages <= 0)
    th.testing.assert_close(out.log_det, th.logdet(precision), rtol=1e-4, atol=1e-4)
    assert th.all(mu.abs() < 1)


@pytest.mark.parametrize("action_dim", [1, 2])
def test_argmax_over_dense_grid_is_mu(action_dim: int) -> None:
    policy = make_policy(3, action_dim, seed=3)
    net = policy.naf_net
    points = th.linspace(-1, 1, 401 if action_dim == 1 else 81)
    grid = th.cartesian_prod(*([points] * action_dim)).reshape(-1, action_dim)
    spacing = float(points[1] - points[0])
    for obs in th.randn(5, 3):
        batch_obs = obs.expand(grid.shape[0], -1)
        with th.no_grad():
            q_values = net.evaluate(batch_obs, grid).q_values.squeeze(1)
            mu = net(obs.unsqueeze(0))[0]
        best = grid[q_values.argmax()]
        assert th.all((best - mu).abs() <= spacing / 2 + 1e-6), (best, mu)


def test_predict_returns_unscaled_greedy_action() -> None:
    th.manual_seed(0)
    obs_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = spaces.Box(np.array([-2.0, 0.0], dtype=np.float32), np.array([2.0, 10.0], dtype=np.float32))
    policy = NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), net_arch=[8])
    obs = np.random.default_rng(0).uniform(-1, 1, (4, 3)).astype(np.float32)
    actions, _ = policy.predict(obs, deterministic=True)
    with th.no_grad():
        mu = policy.naf_net(th.as_tensor(obs)).numpy()
    np.testing.assert_allclose(actions, policy.unscale_action(mu), rtol=1e-5)
    assert np.all(actions >= action_space.low) and np.all(actions <= action_space.high)


def test_naf_p_noise_has_covariance_c_times_inverse_p() -> None:
    policy = make_policy(2, 2, seed=1, net_arch=[8])
    obs = th.randn(1, 2)
    scale = 0.01  # small enough that clipping to [-1, 1] does not matter
    with th.no_grad():
        mu, _ = policy.naf_net.mu_and_cholesky(obs)
        precision = policy.naf_net.precision(obs)[0].double()
        samples = policy.explore(obs.expand(40_000, -1), scale).double()
    assert th.all(samples.abs() <= 1)
    noise = samples - mu.double()
    th.testing.assert_close(noise.mean(0), th.zeros(2, dtype=th.float64), atol=3e-3, rtol=0)
    empirical = th.cov(noise.T)
    expected = scale * th.linalg.inv(precision)
    th.testing.assert_close(empirical, expected, rtol=0.05, atol=5e-4)


def test_target_is_a_copy_in_eval_mode_and_batch_norm_layers_exist() -> None:
    policy = make_policy(3, 2, batch_norm=True, share_trunk=False)
    assert not policy.naf_net_target.training
    for p, p_target in zip(policy.naf_net.parameters(), policy.naf_net_target.parameters(), strict=True):
        assert th.equal(p, p_target) and p is not p_target
    assert sum(isinstance(m, th.nn.BatchNorm1d) for m in policy.naf_net.modules()) == 9  # input + 2 hidden, 3 heads
    policy.set_training_mode(True)
    assert policy.naf_net.training and not policy.naf_net_target.training


@pytest.mark.parametrize("share_trunk", [True, False])
def test_batch_norm_input_off_normalises_hidden_layers_only(share_trunk: bool) -> None:
    policy = make_policy(3, 2, batch_norm=True, batch_norm_input=False, share_trunk=share_trunk)
    mlps = [policy.naf_net.trunk] if share_trunk else [head[0] for head in (policy.naf_net.value_net, policy.naf_net.mu_net)]
    for mlp in mlps:
        assert isinstance(mlp[0], th.nn.Linear)  # the observation goes in raw
        assert [m.num_features for m in mlp if isinstance(m, th.nn.BatchNorm1d)] == policy.net_arch
    # A feature constant in training (variance 0) changes the output in proportion when it varies, not ~300-fold
    policy.set_training_mode(True)
    batch = th.randn(64, 3)
    batch[:, 2] = 0.0
    with th.no_grad():
        policy.naf_net(batch)
    policy.set_training_mode(False)
    probe = th.zeros(2, 3)
    probe[1, 2] = 0.3
    raw_first = policy.naf_net.trunk[0] if share_trunk else policy.naf_net.value_net[0][0]
    with th.no_grad():
        change = (raw_first(probe[1:]) - raw_first(probe[:1])).abs().max()
    assert change <= 0.3 * raw_first.weight[:, 2].abs().max() + 1e-6
    assert make_policy(3, 2, batch_norm=True)._get_constructor_parameters()["batch_norm_input"]
    assert not policy._get_constructor_parameters()["batch_norm_input"]


def test_multi_input_policy_uses_combined_extractor() -> None:
    obs_space = spaces.Dict({"a": spaces.Box(-1, 1, (2,)), "b": spaces.Box(-1, 1, (3,))})
    policy = MultiInputPolicy(obs_space, spaces.Box(-1, 1, (2,)), ConstantSchedule(1e-3), net_arch=[8], batch_norm=True)
    obs = {"a": th.zeros(4, 2), "b": th.ones(4, 3)}
    with th.no_grad():
        assert policy.naf_net(obs).shape == (4, 2)
    assert type(policy.naf_net.features_extractor).__name__ == "CombinedExtractor"
    assert policy.batch_norm and any(isinstance(m, th.nn.BatchNorm1d) for m in policy.naf_net.modules())


def test_policy_rejects_bad_arguments() -> None:
    obs_space, action_space = spaces.Box(-1, 1, (3,)), spaces.Box(-1, 1, (2,))
    with pytest.raises(TypeError, match="Box action space"):
        NAFPolicy(obs_space, spaces.Discrete(3), ConstantSchedule(1e-3))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"net_arch\[1\] must be an integer >= 1"):
        NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), net_arch=[16, -1])
    with pytest.raises(TypeError, match="net_arch"):
        NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), net_arch=(16,))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="max_log_diag must be in"):
        NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), max_log_diag=0.0)
    with pytest.raises(TypeError, match="max_log_diag must be a number"):
        NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), max_log_diag="5")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="batch_norm_input=False only applies with batch_norm=True"):
        NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), batch_norm_input=False)
    for name in ("batch_norm", "share_trunk", "batch_norm_input"):
        for bad in ("yes", 1, None):
            with pytest.raises(TypeError, match=f"{name} must be a bool"):
                NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), **{name: bad})  # type: ignore[arg-type]
    policy = make_policy(3, 2)
    with pytest.raises(TypeError, match="batch_norm must be a bool"):
        NAFNetwork(**policy._update_features_extractor({**policy.net_args, "batch_norm": "Renorm"}))
    with pytest.raises(ValueError, match="n_critics must be an integer >= 1"):
        NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), n_critics=0)
    for bad in (1.5, True):
        with pytest.raises(TypeError, match="n_critics must be an integer"):
            NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), n_critics=bad)  # type: ignore[arg-type]


def test_removed_options_are_refused_naming_them() -> None:
    obs_space, action_space = spaces.Box(-1, 1, (3,)), spaces.Box(-1, 1, (2,))
    with pytest.raises(TypeError, match=r"batch_norm='renorm' was removed in 0\.1\.0; see docs/changelog\.md"):
        NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), batch_norm="renorm")  # type: ignore[arg-type]
    for name in ("mu_squash", "layer_norm"):
        with pytest.raises(TypeError, match=name):
            NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), **{name: True})  # type: ignore[arg-type]
    # What a pre-0.1.0 file holds: the neutral values go, any other value is named
    kept = {"net_arch": [8], "batch_norm": True}
    neutral = {"mu_squash": "tanh", "layer_norm": False, "use_target_network": True, "mu_regularization": 0.0}
    assert drop_removed_options({**kept, **neutral, "mu_regularization_threshold": 0.0}) == kept
    for name, value in [("mu_squash", "clip"), ("layer_norm", True), ("use_target_network", False)]:
        with pytest.raises(TypeError, match=f"{name}={value!r} was removed"):
            drop_removed_options({**kept, name: value})
    for value in (1e-3, 0):  # 0 (an int) is not the 0.0 NAF stored, so it was set by hand: refused too
        with pytest.raises(TypeError, match="mu_regularization="):
            drop_removed_options({"mu_regularization": value})


def test_policy_saved_before_the_removal_still_loads(tmp_path) -> None:
    policy = make_policy(3, 2, batch_norm=True)
    policy.save(str(tmp_path / "policy.pth"))
    saved = th.load(tmp_path / "policy.pth", weights_only=False)
    obs = th.randn(4, 3)
    with th.no_grad():
        expected = policy.naf_net(obs)
    # Policies saved by 0.0.x carry mu_squash and layer_norm in their constructor arguments
    saved["data"].update(mu_squash="tanh", layer_norm=False)
    th.save(saved, tmp_path / "old.pth")
    loaded = NAFPolicy.load(str(tmp_path / "old.pth"))
    loaded.set_training_mode(False)
    with th.no_grad():
        th.testing.assert_close(loaded.naf_net(obs), expected)
    saved["data"].update(mu_squash="clip")
    th.save(saved, tmp_path / "clip.pth")
    with pytest.raises(TypeError, match="mu_squash='clip' was removed"):
        NAFPolicy.load(str(tmp_path / "clip.pth"))


def test_twin_networks_are_independent_and_one_network_keeps_its_state_dict_keys() -> None:
    obs_space, action_space = spaces.Box(-1, 1, (3,)), spaces.Box(-1, 1, (2,))
    single = NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), net_arch=[8])
    assert all(key.startswith(("naf_net.", "naf_net_target.")) for key in single.state_dict())
    twin = NAFPolicy(obs_space, action_space, ConstantSchedule(1e-3), net_arch=[8], n_critics=3)
    assert len(twin.online_nets()) == len(twin.target_nets()) == 3
    nets = twin.online_nets()
    assert not th.equal(nets[0].mu_net.weight, nets[1].mu_net.weight)
    for online, target in zip(nets, twin.target_nets(), strict=True):
        assert all(th.equal(a, b) for a, b in zip(online.parameters(), target.parameters(), strict=True))
        assert not target.training
    # The optimizer trains every online network, never a target
    optimised = {id(p) for group in twin.optimizer.param_groups for p in group["params"]}
    assert optimised == {id(p) for net in nets for p in net.parameters()}


def separate_heads_evaluate(net: NAFNetwork, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """Q(x, u) from the three heads applied one by one (the path before they were stacked into one product)."""
    latent = net._latent(obs)
    chol, _ = net._cholesky(latent)
    mu = th.tanh(net.mu_net(latent))
    projected = th.bmm((actions - mu).unsqueeze(1), chol).squeeze(1)
    return net.value_net(latent) - 0.5 * projected.square().sum(dim=1, keepdim=True)


@pytest.mark.parametrize("action_dim", [1, 2, 6])
def test_stacked_heads_match_the_separate_products_up_to_rounding(action_dim: int) -> None:
    # The shared trunk runs its three heads as one GEMM: the same Q and gradients, up to float32 summation order
    policy = make_policy(5, action_dim, net_arch=[64, 64])
    net = policy.naf_net
    obs, actions = th.randn(128, 5), th.rand(128, action_dim) * 2 - 1
    results = []
    for evaluate in (lambda: net.evaluate(obs, actions).q_values, lambda: separate_heads_evaluate(net, obs, actions)):
        net.zero_grad()
        q_values = evaluate()
        q_values.square().mean().backward()
        results.append((q_values.detach(), [param.grad.clone() for param in net.parameters()]))
    th.testing.assert_close(results[0][0], results[1][0], rtol=1e-5, atol=1e-6)
    for stacked, separate in zip(results[0][1], results[1][1], strict=True):
        th.testing.assert_close(stacked, separate, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("action_dim", [1, 2, 6])
def test_quadratic_form_without_l_matches_the_product_with_l(action_dim: int) -> None:
    # evaluate() sums L^T (u - mu) from L's entries (index_add_) instead of building L for a batched product
    net = make_policy(5, action_dim, net_arch=[32, 32]).naf_net
    obs, actions = th.randn(256, 5), th.rand(256, action_dim) * 2 - 1
    results = []
    for advantages in (
        lambda: net.evaluate(obs, actions).advantages,
        lambda: through_l(net, obs, actions),
    ):
        net.zero_grad()
        value = advantages()
        value.sum().backward()
        results.append((value.detach(), [param.grad.clone() for param in net.parameters() if param.grad is not None]))
    th.testing.assert_close(results[0][0], results[1][0], rtol=1e-6, atol=1e-7)
    for ours, theirs in zip(results[0][1], results[1][1], strict=True):
        th.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-7)


def through_l(net: NAFNetwork, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """A(x, u) = -1/2 ||L^T (u - mu)||^2 with L built and multiplied, from the same stacked heads as evaluate()."""
    _, mu_raw, diagonal, lower = net._heads(net._latent(obs))
    chol, _ = net._cholesky_from_entries(diagonal, lower)
    projected = th.bmm((actions - th.tanh(mu_raw)).unsqueeze(1), chol).squeeze(1)
    return -0.5 * projected.square().sum(dim=1, keepdim=True)
