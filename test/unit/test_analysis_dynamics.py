"""The batch inverse dynamics and the block-wise residual statistics of the analysis give what the
per-sample model calls and the whole-array statistics give."""

import erd_models
import numpy as np
import pytest

from robot_dynamics import load_model
from robot_dynamics.analysis import metrics
from robot_dynamics.analysis.dynamics import InverseDynamicsBatch, inverse_dynamics_batch


def panda():
    return erd_models.load_panda()


@pytest.mark.parametrize('model', ['planar_2r', 'panda'])
def test_batch_equals_the_model_inverse_dynamics(model):
    m = panda() if model == 'panda' else load_model('planar_2r')
    if model == 'planar_2r':      # give it joint friction, which the batch adds itself
        m.model.damping[:] = [0.4, 0.2]
        m.model.friction[:] = [0.3, 0.1]
        m = m.copy()
    rng = np.random.default_rng(5)
    q, qd, qdd = rng.normal(size=(3, 300, m.dof))
    rigid, friction = inverse_dynamics_batch(m, q, qd, qdd)
    ref = np.array([m.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])
    np.testing.assert_allclose(rigid + friction, ref, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(friction, m.damping * qd + m.friction * np.sign(qd), rtol=1e-15)
    with pytest.raises(ValueError, match='expected'):
        InverseDynamicsBatch(m)(q[:, :1], qd, qdd)


def test_blockwise_statistics_equal_the_whole():
    rng = np.random.default_rng(8)
    tm = rng.normal(size=(5000, 3)) * [3.0, 1.0, 0.2]
    f = 0.05 * rng.normal(size=(5000, 3))
    tau = 0.93 * (tm - f) + f + 0.01 * rng.normal(size=(5000, 3))
    tau[-1] = np.nan                       # a shifted torque leaves the last row empty
    whole = metrics.residual_stats(tau, tm, f)
    acc = metrics.ResidualStats(3, rows=5000)
    for s in range(0, 5000, 700):
        sl = slice(s, s + 700)
        acc.add(tau[sl] - tm[sl], tau[sl], tm[sl], f[sl])
    blocks = acc.result()
    for key in ('rms', 'mean', 'max', 'median_abs', 'relative_rms'):
        np.testing.assert_allclose(blocks[key], whole[key], rtol=1e-12)
    for key in ('overall_rms', 'overall_relative_rms', 'mass_scale', 'samples'):
        assert blocks[key] == pytest.approx(whole[key], rel=1e-12)
    assert whole['samples'] == 4999 and whole['mass_scale'] == pytest.approx(0.93, abs=2e-3)
