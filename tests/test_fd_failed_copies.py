"""The propagation's finite differences when a perturbed copy fails (non-finite): the one-sided difference
with the other copy, zero where both failed, the central difference untouched elsewhere."""
import numpy as np

from mdo.transcription.differences import differences


def test_a_failed_copy_gives_the_one_sided_difference_with_the_other():
    # y = (x0^2, 3 x1) at x = (1, 2), h = 0.1: central (2, 3); forward in x0 (2.1), backward in x0 (1.9)
    y0 = np.array([1.0, 6.0])
    h = np.array([0.1, 0.1, 0.1])
    yp = np.array([[1.21, 6.0], [1.0, 6.3], [np.nan, np.nan]])  # column 2: both copies fail
    ym = np.array([[0.81, 6.0], [1.0, 5.7], [np.nan, 6.0]])
    side = np.zeros(3)
    J = differences(y0, yp, ym, h, side)
    np.testing.assert_allclose(J[0], [2.0, 0.0])  # central where both copies are finite
    np.testing.assert_allclose(J[1], [0.0, 3.0])
    np.testing.assert_array_equal(J[2], [0.0, 0.0])
    yp[0] = [np.inf, 6.0]  # the forward copy fails: the backward difference
    np.testing.assert_allclose(differences(y0, yp, ym, h, side)[0], [1.9, 0.0])
    yp[0], ym[0] = [1.21, 6.0], [1.0, np.nan]  # the backward copy fails: the forward difference
    np.testing.assert_allclose(differences(y0, yp, ym, h, side)[0], [2.1, 0.0])


def test_every_copy_finite_is_the_central_difference_bit_for_bit():
    rng = np.random.default_rng(0)
    y0, yp, ym = rng.normal(size=4), rng.normal(size=(3, 4)), rng.normal(size=(3, 4))
    h = np.full(3, 1e-3)
    J = differences(y0, yp, ym, h, np.zeros(3))
    assert np.array_equal(J, (yp - ym) / (2.0 * h[:, None]))
