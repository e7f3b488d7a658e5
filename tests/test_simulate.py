"""Tests of nlrdm.simulation and study.rigs.newmark: against analytic solutions, solve_ivp, finer steps."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from nlrdm.errors import IntegrationError, OptionError
from nlrdm.model.terms import encode, parse_term
from nlrdm.simulation.rk4 import simulate_equation, simulate_equations_batch, simulate_modal
from study.rigs.newmark import Springs, _small_solve, _spring_solve, integrate_physical

FS = 256.0
DT = 1.0 / FS


def sdof_sine_from_rest(t, m, c, k, f0, omega):
    """Exact response of m p'' + c p' + k p = f0 sin(omega t), p(0) = p'(0) = 0."""
    wn, zeta = np.sqrt(k / m), c / (2.0 * np.sqrt(k * m))
    wd = wn * np.sqrt(1.0 - zeta**2)
    a, b = np.linalg.solve([[k - m * omega**2, -c * omega], [c * omega, k - m * omega**2]],
                           [f0, 0.0])
    c1 = -b
    c2 = (zeta * wn * c1 - a * omega) / wd
    decay = np.exp(-zeta * wn * t) * (c1 * np.cos(wd * t) + c2 * np.sin(wd * t))
    return a * np.sin(omega * t) + b * np.cos(omega * t) + decay


def mdof_sine_exact(t, M, C, K, f0, omega):
    """Exact response of M x'' + C x' + K x = f0 sin(omega t) from rest (particular + expm)."""
    n = M.shape[0]
    amp = np.linalg.solve(K - omega**2 * M + 1j * omega * C, f0)  # x_p = Im(amp e^{i w t})
    xp = np.imag(np.outer(np.exp(1j * omega * t), amp))
    z0 = -np.concatenate([np.imag(amp), np.real(amp) * omega])  # minus x_p(0), v_p(0)
    minv = np.linalg.inv(M)
    state = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ K, -minv @ C]])
    step = expm(state * (t[1] - t[0]))
    z = np.empty((t.size, 2 * n))
    z[0] = z0
    for i in range(1, t.size):
        z[i] = step @ z[i - 1]
    return xp + z[:, :n]


def foh_exact(M, C, K, force, dt):
    """Exact response from rest of a linear system to a force linear between samples (expm)."""
    n = M.shape[0]
    minv = np.linalg.inv(M)
    block = np.zeros((4 * n, 4 * n))
    block[:n, n:2 * n] = np.eye(n) * dt
    block[n:2 * n, :n], block[n:2 * n, n:2 * n] = -minv @ K * dt, -minv @ C * dt
    block[n:2 * n, 2 * n:3 * n] = minv * dt
    block[2 * n:3 * n, 3 * n:] = np.eye(n)
    phi = expm(block)
    z = np.zeros((force.shape[0], 2 * n))
    for i in range(1, force.shape[0]):
        z[i] = (phi[:2 * n, :2 * n] @ z[i - 1] + phi[:2 * n, 2 * n:3 * n] @ force[i - 1]
                + phi[:2 * n, 3 * n:] @ (force[i] - force[i - 1]))
    return z[:, :n]


def chain(n, k_spring, mass=1.0):
    """Fixed-free spring-mass chain: mass (n, n), stiffness (n, n)."""
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += k_spring
        if i + 1 < n:
            K[i:i + 2, i:i + 2] += k_spring * np.array([[0.0, -1.0], [-1.0, 1.0]])
    K[n - 1, n - 1] = k_spring
    return mass * np.eye(n), K


# --- integrate_physical -------------------------------------------------------------------------


def test_newmark_sdof_sine_matches_analytic():
    # fine output step: the linear interpolation of the sine force errs by (omega dt)^2 / 12
    m, c, k, omega, dt = 2.0, 0.8, 2.0 * (2 * np.pi * 12.0) ** 2, 2 * np.pi * 10.0, 1 / 4096
    t = np.arange(int(2 / dt)) * dt
    force = 5.0 * np.sin(omega * t)[:, None]
    resp = integrate_physical([[m]], [[c]], [[k]], force, dt, substeps=2)
    exact = sdof_sine_from_rest(t, m, c, k, 5.0, omega)
    # the period lengthens by (omega h)^2 / 12 = 1.4e-5: about 1e-3 phase error over 2 s
    np.testing.assert_allclose(resp.x[:, 0], exact, atol=2e-3 * np.max(np.abs(exact)))
    acc = (force[:, 0] - c * resp.v[:, 0] - k * resp.x[:, 0]) / m
    np.testing.assert_allclose(resp.a[:, 0], acc, rtol=1e-9, atol=1e-9 * np.max(np.abs(acc)))


def test_newmark_mdof_with_stiff_khz_mode_stable_and_matches_exact():
    M, K = chain(4, (2 * np.pi * 8.0) ** 2)
    K[3, 3] += (2 * np.pi * 5000.0) ** 2  # a kHz mode, 20 times the sampling rate
    C = 1e-6 * K + 0.05 * M  # the kHz mode is lightly damped too (zeta = 1.6 %)
    t = np.arange(int(4 * FS)) * DT
    f0 = np.array([0.0, 1.0, 0.0, 0.0])
    omega = 2 * np.pi * 3.0
    force = np.outer(np.sin(omega * t), f0)
    exact = foh_exact(M, C, K, force, DT)
    scale = np.max(np.abs(exact))
    # one step per sample: stable, and the 14 Hz mode's period error (omega h)^2 / 12 ~ 2e-3
    # accumulates over its 56 lightly damped cycles to a few percent
    coarse = integrate_physical(M, C, K, force, DT, substeps=1)
    np.testing.assert_allclose(coarse.x, exact, atol=0.05 * scale)
    fine = integrate_physical(M, C, K, force, DT, substeps=8)
    np.testing.assert_allclose(fine.x, exact, atol=1e-3 * scale)
    analytic = mdof_sine_exact(t, M, C, K, f0, omega)  # the true sine, not its interpolant
    np.testing.assert_allclose(fine.x, analytic, atol=3e-3 * scale)


def test_newmark_conserves_energy_of_undamped_chain_with_khz_modes():
    # average acceleration conserves the energy of a linear undamped system exactly: the
    # invariant behind its unconditional stability
    M, K = chain(60, (2 * np.pi * 2000.0) ** 2)
    top = np.sqrt(np.max(np.linalg.eigvalsh(K))) / (2 * np.pi)
    assert top > 10 * FS  # modes far above the sampling rate
    x0 = np.random.default_rng(1).normal(size=60) * 1e-3
    resp = integrate_physical(M, np.zeros((60, 60)), K, np.zeros((int(FS), 60)), DT, x0=x0)
    energy = 0.5 * np.einsum("ti,ij,tj->t", resp.v, M, resp.v) + 0.5 * np.einsum(
        "ti,ij,tj->t", resp.x, K, resp.x)
    np.testing.assert_allclose(energy, energy[0], rtol=1e-9)


def test_newmark_is_second_order_step_halving():
    M, K = chain(3, (2 * np.pi * 6.0) ** 2)
    C = 0.01 * K
    t = np.arange(int(2 * FS)) * DT
    f0 = np.array([1.0, 0.0, -0.5])
    force = np.outer(np.sin(2 * np.pi * 4.0 * t), f0)
    exact = foh_exact(M, C, K, force, DT)
    errors = [np.max(np.abs(integrate_physical(M, C, K, force, DT, substeps=s).x - exact))
              for s in (2, 4)]
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.15)


def duffing_chain():
    M, K = chain(2, (2 * np.pi * 5.0) ** 2)
    C = 0.01 * K
    springs = Springs(np.array([[1.0, 0.0], [-1.0, 1.0]]),
                      np.array([[0.0, 0.0, 300.0, 4e5], [0.0, 50.0, 0.0, 1e5]]))
    return M, C, K, springs


def test_newmark_nonlinear_springs_converge_to_ten_times_finer_step():
    M, C, K, springs = duffing_chain()
    t = np.arange(int(3 * FS)) * DT
    force = np.outer(20.0 * np.sin(2 * np.pi * 6.0 * t), [1.0, 0.5])
    coarse, fine = (integrate_physical(M, C, K, force, DT, springs=springs, substeps=s)
                    for s in (4, 40))
    reference = _physical_reference(M, C, K, springs, force, t)
    err_coarse = np.max(np.abs(coarse.x - reference))
    err_fine = np.max(np.abs(fine.x - reference))
    assert np.max(np.abs(reference)) > 0.01  # the cubic springs are strongly exercised
    assert err_fine < 1e-3 * np.max(np.abs(reference))
    assert err_coarse / err_fine == pytest.approx(100.0, rel=0.3)


def _physical_reference(M, C, K, springs, force, t):
    minv = np.linalg.inv(M)
    return ivp_reference(lambda x, v, f: minv @ (f - C @ v - K @ x - springs.force(x)), t, force,
                         np.zeros(2))


def test_newmark_small_solve_matches_lapack_where_pivoting_is_needed():
    # independent reference: numpy's LAPACK solve; the first matrix has a zero leading pivot
    rng = np.random.default_rng(4)
    for jac in (np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]]),
                rng.normal(size=(2, 2)), rng.normal(size=(5, 5))):
        rhs = rng.normal(size=jac.shape[0])
        out = np.empty_like(rhs)
        _small_solve(jac.copy(), rhs.copy(), out)
        np.testing.assert_allclose(out, np.linalg.solve(jac, rhs), rtol=1e-12, atol=1e-14)


def test_newmark_spring_newton_solves_its_equation_to_round_off():
    # independent check: the returned d satisfies d + s g(d) = b, and g is g(d)
    coeffs = np.array([[0.0, 1.0e3, 2.0e5, 5.0e7], [0.0, 2.0e3, -1.0e5, 3.0e7]])
    s = np.array([[2e-4, 5e-5], [5e-5, 1e-4]])
    b, d = np.array([3e-3, -2e-3]), np.zeros(2)
    g, work = np.empty(2), np.empty((5, 2))
    assert _spring_solve(s, coeffs, b, d, g, work)
    polynomial = coeffs[:, 0] + d * (coeffs[:, 1] + d * (coeffs[:, 2] + d * coeffs[:, 3]))
    np.testing.assert_allclose(g, polynomial, rtol=1e-14)
    np.testing.assert_allclose(d + s @ g, b, rtol=0.0, atol=1e-15)


def test_newmark_spring_force_enters_acceleration():
    M, C, K, springs = duffing_chain()
    t = np.arange(int(1 * FS)) * DT
    force = np.outer(20.0 * np.sin(2 * np.pi * 6.0 * t), [1.0, 0.5])
    r = integrate_physical(M, C, K, force, DT, springs=springs, x0=[0.01, 0.0], substeps=2)
    residual = M @ r.a.T + C @ r.v.T + K @ r.x.T + springs.force(r.x).T - force.T
    assert np.max(np.abs(residual)) < 1e-7 * np.max(np.abs(force))


def test_newmark_divergence_raises_with_time():
    M, C, K, _ = duffing_chain()
    softening = Springs(np.array([[1.0, 0.0]]), np.array([[0.0, 0.0, 0.0, -4e6]]))
    t = np.arange(int(2 * FS)) * DT
    force = np.outer(np.linspace(0.0, 400.0, t.size) * np.sin(2 * np.pi * 5.0 * t), [1.0, 0.0])
    with pytest.raises(IntegrationError, match="t = ") as info:
        integrate_physical(M, C, K, force, DT, springs=softening)
    assert 0.0 < info.value.time <= t[-1]


def test_newmark_bad_shapes_raise():
    with pytest.raises(OptionError, match="force"):
        integrate_physical(np.eye(2), np.eye(2), np.eye(2), np.zeros((5, 3)), DT)
    with pytest.raises(OptionError, match="substeps"):
        integrate_physical(np.eye(2), np.eye(2), np.eye(2), np.zeros((5, 2)), DT, substeps=0)


# --- modal equations ----------------------------------------------------------------------------

DUFFING = encode([parse_term("p1^3")])


def test_rk4_linear_sdof_matches_analytic():
    m, c, k, omega, dt = 1.5, 0.6, 1.5 * (2 * np.pi * 9.0) ** 2, 2 * np.pi * 7.0, 1 / 4096
    t = np.arange(int(2 / dt)) * dt
    resp = simulate_modal([m], [c], [k], DUFFING, [[0.0]], 4.0 * np.sin(omega * t)[:, None], dt,
                          substeps=1)
    exact = sdof_sine_from_rest(t, m, c, k, 4.0, omega)
    # the force is linear between samples: its error (omega dt)^2 / 12, not RK4's, dominates
    np.testing.assert_allclose(resp.p[:, 0], exact, atol=5e-5 * np.max(np.abs(exact)))


def ivp_reference(accel, t, force, x0):
    """solve_ivp (DOP853, rtol=1e-10), one call per sample interval so the force is smooth in it.

    ``accel(x, v, f)`` gives the acceleration; ``force`` (N, ...) is linear between samples.
    """
    n = np.size(x0)
    z = np.zeros((t.size, 2 * n))
    z[0, :n] = x0
    for i in range(t.size - 1):
        slope, f0, t0 = (force[i + 1] - force[i]) / (t[i + 1] - t[i]), force[i], t[i]

        def rhs(time, y, slope=slope, f0=f0, t0=t0):
            return np.concatenate([y[n:], np.atleast_1d(accel(y[:n], y[n:],
                                                              f0 + slope * (time - t0)))])

        z[i + 1] = solve_ivp(rhs, (t[i], t[i + 1]), z[i], rtol=1e-10, atol=1e-14,
                             method="DOP853").y[:, -1]
    return z[:, :n]


def duffing_ivp(t, force, m, c, k, a3):
    return ivp_reference(lambda x, v, f: (f - c * v - k * x - a3 * x**3) / m, t, force, [0.0])[:, 0]


def duffing_case():
    t = np.arange(int(3 * FS)) * DT
    force = 30.0 * np.sin(2 * np.pi * 8.0 * t) * np.minimum(t, 1.0)
    return t, force, (1.0, 0.5, (2 * np.pi * 6.0) ** 2, 4e5)


def test_rk4_duffing_matches_solve_ivp_tight():
    t, force, (m, c, k, a3) = duffing_case()
    ref = duffing_ivp(t, force, m, c, k, a3)
    resp = simulate_modal([m], [c], [k], DUFFING, [[a3]], force[:, None], DT, substeps=16)
    assert a3 * np.max(np.abs(ref)) ** 2 > 2.0 * k  # the cubic term dominates at the peak
    np.testing.assert_allclose(resp.p[:, 0], ref, atol=1e-7 * np.max(np.abs(ref)))


def test_rk4_is_fourth_order_step_halving():
    t, force, (m, c, k, a3) = duffing_case()
    ref = duffing_ivp(t, force, m, c, k, a3)
    errors = [np.max(np.abs(simulate_modal([m], [c], [k], DUFFING, [[a3]], force[:, None], DT,
                                           substeps=s).p[:, 0] - ref)) for s in (4, 8)]
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.3)


COUPLED = encode([parse_term(n) for n in ("p1^3", "p1*p2^2", "p1^2*p2", "p2^3")])
COUPLED_COEFFS = np.array([[3e5, 2e5, 0.0, 0.0], [0.0, 0.0, 1e5, 5e5]])
MASS, DAMP, STIFF = np.array([1.0, 1.2]), np.array([0.4, 0.6]), np.array([1.0, 1.2]) * (
    2 * np.pi * np.array([6.0, 9.0])) ** 2


def coupled_response(dt=DT):
    t = np.arange(int(3 / dt)) * dt
    burst = 25.0 * np.sin(2 * np.pi * 7.0 * t) * np.clip(2.0 - t, 0.0, 1.0)
    force = np.outer(burst, [1.0, 0.4])
    return force, simulate_modal(MASS, DAMP, STIFF, COUPLED, COUPLED_COEFFS, force, dt,
                                 substeps=8)


def _single_error(mode, dt):
    force, coupled = coupled_response(dt)
    r = mode - 1
    single = simulate_equation(MASS[r], DAMP[r], STIFF[r], COUPLED, COUPLED_COEFFS[r], mode,
                               force[:, r], coupled.p, coupled.v, dt, substeps=8)
    return np.max(np.abs(single.p - coupled.p[:, r])) / np.max(np.abs(coupled.p[:, r]))


def test_single_equation_with_measured_inputs_reproduces_coupled_model_to_dt_squared():
    # the other mode enters linearly interpolated between samples: an O(dt^2) input error
    assert _single_error(1, DT) < 1e-3
    coarse, fine = _single_error(2, DT), _single_error(2, DT / 2)
    assert fine < 2e-3
    assert coarse / fine == pytest.approx(4.0, rel=0.25)


def test_single_equation_ignores_own_column_except_initial_value():
    force, coupled = coupled_response()
    base = simulate_equation(MASS[0], DAMP[0], STIFF[0], COUPLED, COUPLED_COEFFS[0], 1,
                             force[:, 0], coupled.p, coupled.v, DT)
    p, v = coupled.p.copy(), coupled.v.copy()
    p[1:, 0], v[1:, 0] = 1e3, -1e3
    other = simulate_equation(MASS[0], DAMP[0], STIFF[0], COUPLED, COUPLED_COEFFS[0], 1,
                              force[:, 0], p, v, DT)
    np.testing.assert_array_equal(base.p, other.p)


def test_batch_equals_single_simulations_and_flags_divergence():
    force, coupled = coupled_response()
    coeffs = np.array([COUPLED_COEFFS[0], [3e5, 0.0, 0.0, 0.0], [-3e7, 0.0, 0.0, 0.0]])
    c, k = np.array([0.4, 0.5, 0.4]), np.array([STIFF[0], 1.1 * STIFF[0], STIFF[0]])
    batch = simulate_equations_batch(MASS[0], c, k, COUPLED, coeffs, 1, force[:, 0], coupled.p,
                                     coupled.v, DT)
    assert batch.diverged.tolist() == [False, False, True]
    assert np.all(np.isfinite(batch.p))
    assert 0.0 < batch.diverged_time[2] < 3.0 and np.isinf(batch.diverged_time[0])
    for i in range(2):
        single = simulate_equation(MASS[0], c[i], k[i], COUPLED, coeffs[i], 1, force[:, 0],
                                   coupled.p, coupled.v, DT)
        np.testing.assert_allclose(batch.p[i], single.p, rtol=1e-12, atol=1e-15)
    with pytest.raises(IntegrationError) as info:
        simulate_equation(MASS[0], c[2], k[2], COUPLED, coeffs[2], 1, force[:, 0], coupled.p,
                          coupled.v, DT, names=["p1^3", "p1*p2^2", "p1^2*p2", "p2^3"])
    assert info.value.time == pytest.approx(batch.diverged_time[2], rel=1e-12)


@pytest.mark.parametrize("names", [("p1^3", "p1*p2^2", "v1^3", "p1*v1*p2"),
                                   ("p1^3", "sign(v1)", "v1*|v1|", "p2^3")],
                         ids=["powers of the simulated mode", "other factors (general kernel)"])
def test_batch_of_more_models_than_a_group_equals_the_loop_on_both_kernels(names):
    force, coupled = coupled_response()
    code = encode([parse_term(n) for n in names])
    rng = np.random.default_rng(1)
    scale = np.array([3e5, 2e5, 1e-2, 1e3])
    coeffs = scale * rng.uniform(0.0, 1.0, (11, 4)) * (rng.uniform(size=(11, 4)) > 0.3)
    coeffs[10, 0] = -3e7  # a softening cubic: diverges
    c, k = np.full(11, 0.4), STIFF[0] * rng.uniform(0.9, 1.1, 11)
    batch = simulate_equations_batch(MASS[0], c, k, code, coeffs, 1, force[:, 0], coupled.p,
                                     coupled.v, DT, substeps=3)
    for i in range(11):
        try:
            single = simulate_equation(MASS[0], c[i], k[i], code, coeffs[i], 1, force[:, 0],
                                       coupled.p, coupled.v, DT, substeps=3)
        except IntegrationError as error:
            assert batch.diverged[i] and batch.diverged_time[i] == pytest.approx(error.time,
                                                                                 rel=1e-12)
            continue
        assert not batch.diverged[i]
        np.testing.assert_allclose(batch.p[i], single.p, rtol=1e-12, atol=1e-15)
    assert batch.diverged[10] and np.all(np.isfinite(batch.p))


def test_coupled_divergence_names_the_driving_term():
    t = np.arange(int(2 * FS)) * DT
    force = 40.0 * np.sin(2 * np.pi * 5.0 * t)[:, None]
    with pytest.raises(IntegrationError, match="p1\\^3") as info:
        simulate_modal([1.0], [0.1], [(2 * np.pi * 6.0) ** 2], DUFFING, [[-5e6]], force, DT,
                       names=["p1^3"])
    assert info.value.terms == ("p1^3",)
    assert 0.0 < info.value.time < 2.0 and info.value.amplitude > 1e6


def test_modal_bad_inputs_raise():
    force = np.zeros((10, 1))
    with pytest.raises(OptionError, match="coeffs"):
        simulate_modal([1.0], [0.1], [1.0], DUFFING, [[1.0, 2.0]], force, DT)
    with pytest.raises(OptionError, match="mass"):
        simulate_modal([0.0], [0.1], [1.0], DUFFING, [[1.0]], force, DT)
    with pytest.raises(OptionError, match="mode 3"):
        simulate_equation(1.0, 0.1, 1.0, DUFFING, [1.0], 3, force[:, 0], np.zeros((10, 2)),
                          np.zeros((10, 2)), DT)
    with pytest.raises(OptionError, match="uses mode 2"):
        simulate_modal([1.0], [0.1], [1.0], COUPLED, np.ones((1, 4)), force, DT)
    with pytest.raises(OptionError, match="uses mode 2"):
        simulate_equations_batch(1.0, 0.1, 1.0, COUPLED, np.ones((3, 4)), 1, force[:, 0],
                                 np.zeros((10, 1)), np.zeros((10, 1)), DT)


# --- history-dependent terms: a Jenkins element (spring in series with a Coulomb slider) --------

JENKINS = {"m": 1.0, "k": (2 * np.pi * 10.0) ** 2, "c": 2 * 0.05 * 2 * np.pi * 10.0,
           "kj": 0.5 * (2 * np.pi * 10.0) ** 2, "d": 0.01}


def jenkins_fine_step(force, dt, refine, m, c, k, kj, d):
    """Plain-Python reference: symplectic Euler, ``refine`` steps per sample, the slider moved when
    the spring stretch ``p - z`` would exceed ``d``; the force linear between samples."""
    h, p, v, z = dt / refine, 0.0, 0.0, 0.0
    out = np.zeros(force.size)
    for n in range(force.size - 1):
        for j in range(refine):
            stretch = min(max(p - z, -d), d)
            v += h * (force[n] + (force[n + 1] - force[n]) * j / refine - c * v - k * p
                      - kj * stretch) / m
            p += h * v
            z = p - min(max(p - z, -d), d)
        out[n + 1] = p
    return out


def jenkins_case():
    t = np.arange(int(2.5 / 1e-3)) * 1e-3
    return t, 80.0 * np.sin(2 * np.pi * 10.0 * t)


def test_jenkins_sdof_rk4_matches_fine_step_reference():
    t, force = jenkins_case()
    ref = jenkins_fine_step(force, 1e-3, 200, **JENKINS)
    code, zeros = encode([parse_term("slip(p1,0.01)")]), np.zeros((t.size, 1))
    m, c, k, kj = (JENKINS[x] for x in ("m", "c", "k", "kj"))
    single = simulate_equation(m, c, k, code, [kj], 1, force, zeros, zeros, 1e-3, substeps=8).p
    coupled = simulate_modal([m], [c], [k], code, [[kj]], force[:, None], 1e-3, substeps=8).p[:, 0]
    batch = simulate_equations_batch(m, [c, c], [k, k], code, [[kj], [0.0]], 1, force, zeros,
                                     zeros, 1e-3, substeps=8).p[0]
    assert np.max(np.abs(ref)) > 2.5 * JENKINS["d"]  # the slider slips every cycle
    for p in (single, coupled, batch):
        np.testing.assert_allclose(p, ref, atol=5e-4 * np.max(np.abs(ref)))


def test_jenkins_sdof_energy_per_cycle_equals_analytic_loop_area():
    t, force = jenkins_case()
    m, c, k, kj, d = (JENKINS[x] for x in ("m", "c", "k", "kj", "d"))
    code, zeros = encode([parse_term("slip(p1,0.01)")]), np.zeros((t.size, 1))
    r = simulate_equation(m, c, k, code, [kj], 1, force, zeros, zeros, 1e-3, substeps=8)
    joint = force - m * r.a - c * r.v - k * r.p  # the joint's force, from the outputs alone
    cycle = np.arange(2000, 2101)  # one steady period of 10 Hz at 1 kHz
    amplitude = 0.5 * np.ptp(r.p[cycle])
    dissipated = np.trapezoid(joint[cycle] * r.v[cycle], t[cycle])
    assert amplitude > 2.5 * d
    # the area of a Jenkins loop under a displacement of amplitude X: 4 k d (X - d)
    assert dissipated == pytest.approx(4.0 * kj * d * (amplitude - d), rel=2e-3)
