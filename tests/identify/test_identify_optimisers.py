"""The multi-start optimiser drivers on small analytic problems (no ODE: cheap to compile)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwheel.identify import optimisers as opt

T = np.linspace(0.0, 2.0, 30)
TRUE = np.array([2.0, 1.5, 0.3])


def _model(p):
    return p[0] * jnp.exp(-p[1] * T) + p[2]


DATA = np.asarray(_model(jnp.asarray(TRUE)))


@jax.jit
def _linearise(thetas):
    res = lambda p: _model(p) - DATA
    return jax.vmap(res)(thetas), jax.vmap(jax.jacfwd(res))(thetas)


def _value_and_grad(thetas):
    r, J = _linearise(thetas)
    return 0.5 * jnp.sum(r * r, axis=1), jnp.einsum("snp,sn->sp", J, r)


STARTS = np.array([[1.0, 1.0, 0.0], [3.0, 2.5, 0.5], [2.5, 1.0, 0.1]])


@pytest.mark.parametrize("method", ["lm", "gauss-newton"])
def test_least_squares_recovers_an_exponential_and_stops_early(method):
    path = opt.least_squares(_linearise, STARTS, method=method, steps=50, rtol=1e-10, atol=1e-10)
    assert path.thetas.shape == (3, 51, 3) and path.losses.shape == (3, 51)
    np.testing.assert_allclose(path.thetas[:, -1], np.broadcast_to(TRUE, (3, 3)), rtol=1e-8)
    assert np.all(path.iterations < 50) and path.evaluations == path.trials.shape[1] < 50
    np.testing.assert_array_equal(path.trials[:, 0], STARTS)  # the first evaluation is at the starts
    # accepted iterates never increase the loss; the residuals and Jacobian are the last accepted ones
    assert np.all(np.diff(path.losses, axis=1) <= 1e-15)
    r, J = _linearise(jnp.asarray(path.thetas[:, -1]))
    np.testing.assert_allclose(path.residuals, r, atol=1e-12)
    np.testing.assert_allclose(path.jacobian, J, rtol=1e-12)


def test_lm_rejects_steps_that_increase_the_loss():
    """From a far start the trust region must reject some trial points: the accepted iterates
    are a subset of the trials, and their loss is the running minimum over the accepted ones."""
    path = opt.least_squares(_linearise, np.array([[10.0, 0.05, -3.0]]), method="lm", steps=60, rtol=1e-10, atol=1e-10)
    trial_loss = np.asarray(_value_and_grad(jnp.asarray(path.trials[0]))[0])
    assert np.any(np.diff(trial_loss) > 0)  # some trials were worse ...
    assert np.all(np.diff(path.losses[0]) <= 1e-15)  # ... and were not accepted
    np.testing.assert_allclose(path.thetas[0, -1], TRUE, rtol=1e-8)


def test_adam_descends():
    path = opt.adam(_value_and_grad, STARTS, steps=300, learning_rate=0.05)
    assert path.thetas.shape == (3, 301, 3) and path.evaluations == 301
    assert np.all(path.losses[:, -1] < 1e-3 * path.losses[:, 0])
    np.testing.assert_array_equal(path.iterations, 300)


def test_lbfgs_converges_and_logs_every_line_search_trial():
    path = opt.lbfgs(_value_and_grad, STARTS, steps=100, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(path.thetas[:, -1], np.broadcast_to(TRUE, (3, 3)), rtol=1e-6)
    assert np.all(path.iterations < 100)
    # every evaluation (line-search trials included) is logged, all starts at once
    assert path.trials.shape == (3, path.evaluations, 3) and path.evaluations > path.iterations.max()
    np.testing.assert_array_equal(path.trials[:, 0], STARTS)
    np.testing.assert_allclose(path.losses[:, 0], np.asarray(_value_and_grad(jnp.asarray(STARTS))[0]))


def test_lbfgs_compiles_its_update_once_per_shape():
    before = opt._lbfgs_step.cache_info()
    opt.lbfgs(_value_and_grad, STARTS, steps=2)
    opt.lbfgs(_value_and_grad, STARTS + 0.1, steps=3)
    after = opt._lbfgs_step.cache_info()
    assert after.currsize - before.currsize <= 1 and after.hits - before.hits >= 1


def test_unknown_least_squares_method():
    with pytest.raises(ValueError, match="method = 'newton'"):
        opt.least_squares(_linearise, STARTS, method="newton")
