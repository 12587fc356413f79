"""ForwardJet: vectorized forward-mode derivatives against Drake's AutoDiffXd."""

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from systems.trajopt.catalog import nonlinear3d_transfer
from systems.trajopt.forward_jet import ForwardJet, autodiff_wrapper, block_pattern
from systems.trajopt.multiple_shooting import rk4_flow


def test_forward_jets_match_autodiff_through_rk4():
    """The vectorized forward mode against Drake's AutoDiffXd on the 3-state system."""
    problem = nonlinear3d_transfer()
    rng = np.random.default_rng(3)
    x, u, h = rng.normal(size=3), rng.normal(size=1), 0.4
    ad = InitializeAutoDiff(np.concatenate([x, u, [h]])).reshape(-1)
    end_ad, _ = rk4_flow(problem, ad[:3], ad[3:4], ad[4], 3, False)
    eye = np.eye(5)
    jets = [ForwardJet(np.array([v]), eye[i][None, :]) for i, v in enumerate([*x, *u, h])]
    end_jet, _ = rk4_flow(problem, np.array(jets[:3], dtype=object),
                          np.array(jets[3:4], dtype=object), jets[4], 3, False)
    np.testing.assert_allclose(np.vstack([j.gradient for j in end_jet]),
                               ExtractGradient(end_ad), rtol=1e-12, atol=1e-12)


def test_autodiff_wrapper_chains_the_jacobian():
    def evaluate(z):  # values z0 * z1, sin z1 and their Jacobian
        return (np.array([z[0] * z[1], np.sin(z[1])]),
                np.array([[z[1], z[0]], [0.0, np.cos(z[1])]]))

    wrapped = autodiff_wrapper(evaluate)
    z = np.array([2.0, 0.5])
    np.testing.assert_allclose(wrapped(z), [1.0, np.sin(0.5)])
    ad = wrapped(InitializeAutoDiff(z).reshape(-1))
    np.testing.assert_allclose(ExtractGradient(ad), [[0.5, 2.0], [0.0, np.cos(0.5)]])


def test_block_pattern_lists_each_segment_block():
    rows, columns = np.array([[0], [1]]), np.array([[0, 1], [2, 3]])
    assert block_pattern(rows, columns) == [(0, 0), (0, 1), (1, 2), (1, 3)]
