"""Real powers, saturation and exact discretisation against analytic cases."""

import math

import numpy as np
import pytest

from quad_gpebo_control.numerics import (RealPower, even_power, expm, foh_discretise, odd_power, sat,
                                         scalar_foh_weights)


@pytest.mark.parametrize("v, root", [(-8.0, -2.0), (-27.0, -3.0), (-0.125, -0.5), (0.0, 0.0), (0.125, 0.5),
                                     (8.0, 2.0)])
def test_odd_power_is_the_real_odd_root(v, root):
    # (-8)^(1/3) = -2 over the reals; numpy's ** would give nan
    assert odd_power(v, 1 / 3) == pytest.approx(root, rel=1e-14, abs=0.0)
    assert odd_power(np.array([v]), 1 / 3)[0] == pytest.approx(root, rel=1e-14, abs=0.0)
    assert odd_power(v, 3 / 5) == pytest.approx(math.copysign(abs(root) ** 1.8, v), rel=1e-14)  # (v^(1/5))^3


def test_even_power_is_never_negative():
    # (-32)^(2/5) = ((-32)^(1/5))^2 = (-2)^2
    assert even_power(-32.0, 2 / 5) == pytest.approx(4.0)
    assert even_power(np.array([-32.0]), 2 / 5)[0] == pytest.approx(4.0)


def test_real_power_picks_parity_from_the_reduced_ratio():
    assert RealPower(15, 13).is_odd and RealPower(15, 13)(-1.0) == -1.0
    assert not RealPower(2, 5).is_odd and RealPower(2, 5)(-1.0) == 1.0
    assert RealPower(6, 3).exponent == 2.0 and not RealPower(6, 3).is_odd
    with pytest.raises(ValueError, match="even denominator"):
        RealPower(1, 2)


def test_sat_is_sign_outside_and_linear_inside():
    assert sat(0.5, 0.2) == 1.0 and sat(-0.5, 0.2) == -1.0
    assert sat(0.1, 0.2) == pytest.approx(0.5)
    assert np.allclose(sat(np.array([-1.0, 0.1, 1.0]), 0.2), [-1.0, 0.5, 1.0])


def test_foh_step_is_exact_for_a_first_order_filter_with_a_ramp_input():
    lam, h, u0, u1, x0 = 500.0, 1e-3, 2.0, 5.0, 0.3
    phi, c0, c1 = scalar_foh_weights(lam, h)
    # x' = -lam x + u(t), u linear from u0 to u1: closed form
    slope = (u1 - u0) / h
    exact = (x0 * math.exp(-lam * h) + (u0 / lam - slope / lam ** 2) * (1 - math.exp(-lam * h))
             + slope * h / lam)
    assert phi * x0 + c0 * u0 + c1 * u1 == pytest.approx(exact, rel=1e-12)


def test_foh_of_a_double_integrator_with_held_input():
    phi, g0, g1 = foh_discretise(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), 0.1)
    gamma = (g0 + g1)[:, 0]
    assert np.allclose(phi, [[1.0, 0.1], [0.0, 1.0]])
    assert np.allclose(gamma, [0.1 ** 2 / 2, 0.1])


@pytest.mark.parametrize("x", [-2000.0 * 1e-3, -0.5, -1e-3, 0.0, 0.7, 3.0])
def test_expm_of_a_scalar_is_the_correctly_rounded_exponential(x):
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec = 50
        exact = float(Decimal(x).exp())
    assert expm(np.array([[x]]))[0, 0] == exact


def test_expm_of_a_rotation_generator_and_of_a_nilpotent_matrix():
    t = 0.3
    assert np.allclose(expm(np.array([[0.0, -t], [t, 0.0]])),
                       [[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]], rtol=0, atol=1e-16)
    # N^3 = 0: e^N = I + N + N^2/2 exactly
    n = np.array([[0.0, 2.0, 3.0], [0.0, 0.0, 4.0], [0.0, 0.0, 0.0]])
    assert np.array_equal(expm(n), np.eye(3) + n + n @ n / 2)


def test_expm_refuses_what_it_cannot_exponentiate():
    with pytest.raises(ValueError, match="finite square"):
        expm(np.ones((2, 3)))
    with pytest.raises(ValueError, match="finite square"):
        expm(np.array([[math.nan]]))
