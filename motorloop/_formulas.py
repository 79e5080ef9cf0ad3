"""Numeric code printed from the SymPy derivation by derivation/bridge.py.

Do not edit: run `make generate`. Each function takes the math namespace `m`
(bridge.numpy_namespace() or bridge.casadi_namespace())."""

# fmt: off
SOURCE_HASH = "e0171e71f726d217963f5c5e1d08df0c313709a8399d9936bb32da6caf63daed"


def motor_k0(R, L, Ke, Kn, J, b, *, m):
    """Static gain k0 in (rad/s)/V (question 2.1)."""
    return Kn/(Ke*Kn + R*b)


def motor_a(R, L, Ke, Kn, J, b, *, m):
    """First-order pole a in rad/s (question 2.1)."""
    return (Ke*Kn + R*b)/(J*R)


def motor_full_num(R, L, Ke, Kn, J, b, *, m):
    """Full-model numerator."""
    return Kn


def motor_full_den2(R, L, Ke, Kn, J, b, *, m):
    """Full-model s^2 coefficient."""
    return J*L


def motor_full_den1(R, L, Ke, Kn, J, b, *, m):
    """Full-model s^1 coefficient."""
    return J*R + L*b


def motor_full_den0(R, L, Ke, Kn, J, b, *, m):
    """Full-model s^0 coefficient."""
    return Ke*Kn + R*b


def step_response(k0, a, t, *, m):
    """Unit-step response of G in rad/s (question 3.1)."""
    return k0*(1 - m.exp(-a*t))


def plant_magnitude(k0, a, w, *, m):
    """|G(jw)|."""
    return a*k0/m.sqrt(a**2 + w**2)


def loop_magnitude(k0, a, k1, z, w, *, m):
    """|L(jw)|."""
    _c0 = w**2
    return a*k0*k1*m.sqrt(_c0 + z**2)/(w*z*m.sqrt(_c0 + a**2))


def loop_phase(k0, a, k1, z, w, tau, *, m):
    """arg L(jw) in rad, unwrapped, with dead time tau."""
    return -tau*w - m.atan(w/a) + m.atan(w/z) - 1/2*m.pi


def loop_phase_slope(k0, a, k1, z, w, tau, *, m):
    """d arg L / dw in s, for Newton on the phase crossover."""
    _c0 = w**2
    return -tau + 1/(z*(_c0/z**2 + 1)) - 1/(a*(_c0/a**2 + 1))


def loop_crossover(k0, a, k1, z, *, m):
    """The unique gain crossover in rad/s."""
    _c0 = m.fabs(a)
    _c1 = a**2
    _c2 = k0**2*k1**2
    _c3 = _c2 - z**2
    _c4 = m.fabs(_c3)
    _c5 = 4*_c2*z**4
    _c6 = _c0*m.sqrt(_c1*_c3**2 + _c5) + _c1*_c4
    return (1/2)*m.sqrt(2)*_c0*m.sqrt(_c5 + _c6*(_c3 + _c4))/(m.sqrt(_c6)*z)


def loop_phase_margin(k0, a, k1, z, tau, *, m):
    """Phase margin in rad at the crossover, with dead time tau."""
    omega = loop_crossover(k0, a, k1, z, m=m)
    return -omega*tau - m.atan(omega/a) + m.atan(omega/z) + (1/2)*m.pi


def loop_hf_gain_db(k0, a, k1, z, hf_factor, *, m):
    """20 log10 |L(j hf_factor a)| in dB (requisite iv)."""
    _c0 = hf_factor**2
    return 20*m.log(k0*k1*m.sqrt(_c0*a**2 + z**2)/(hf_factor*z*m.sqrt(_c0 + 1)*m.fabs(a)))/m.log(10)


def loop_delay_margin(k0, a, k1, z, tau, *, m):
    """Extra delay in s that the loop tolerates (question 4.3)."""
    omega = loop_crossover(k0, a, k1, z, m=m)
    return -(omega*tau + m.atan(omega/a) - m.atan(omega/z) - 1/2*m.pi)/omega


def motor_full_step_response(k0, p1, p2, t, *, m):
    """Full-model unit-step response in rad/s from its distinct poles p1, p2 (complex allowed with NumPy)."""
    _c0 = 1/(p1 - p2)
    return k0*(-_c0*p1*m.exp(p2*t) + _c0*p2*m.exp(p1*t) + 1)


def pi_optimum_quartic4(pm, hf_ratio, hf_factor, *, m):
    """Omega^4 coefficient of the normalised PM+HF optimum's quartic."""
    return m.cos(pm)**2/m.sin(pm)**2


def pi_optimum_quartic3(pm, hf_ratio, hf_factor, *, m):
    """Omega^3 coefficient of the normalised PM+HF optimum's quartic."""
    return 2*m.cos(pm)/m.sin(pm)


def pi_optimum_quartic2(pm, hf_ratio, hf_factor, *, m):
    """Omega^2 coefficient of the normalised PM+HF optimum's quartic."""
    return hf_factor**2 + 1


def pi_optimum_quartic1(pm, hf_ratio, hf_factor, *, m):
    """Omega^1 coefficient of the normalised PM+HF optimum's quartic."""
    return -2*hf_factor**2*m.cos(pm)/m.sin(pm)


def pi_optimum_quartic0(pm, hf_ratio, hf_factor, *, m):
    """Omega^0 coefficient of the normalised PM+HF optimum's quartic."""
    _c0 = hf_factor**2
    _c1 = hf_ratio**2
    _c2 = _c0*_c1
    _c3 = m.sin(pm)**(-2)
    _c4 = m.cos(pm)**2
    _c5 = _c3*_c4
    return _c0*(-_c1*_c5 - _c1 - _c2*_c5 - _c2 + _c3*_c4)


def pi_optimum_zero(w, pm, *, m):
    """Normalised zero z/a giving phase margin pm at normalised crossover w/a."""
    _c0 = m.cos(pm)/m.sin(pm)
    return w*(_c0*w + 1)/(-_c0 + w)


def pi_step_energy(k0, a, k1, z, *, m):
    """int (u - u_inf)^2 dt in V^2 s for a unit reference step, delay-free loop."""
    _c0 = k0*k1
    return (1/2)*(_c0*a*(_c0 - z)**2 + z**2*(-_c0 + a)**2)/(a**2*k0**3*k1*z*(_c0 + z))


def lag_phase(a, w, *, m):
    """arg a/(jw + a) in rad: the phase of an extra real pole at -a."""
    return -m.atan(w/a)


def pi_cf_gain_at_crossover(w, z, *, m):
    """Normalised gain k0 k1/a that puts the crossover at w/a, for the zero z/a."""
    _c0 = w**2
    return w*z*m.sqrt(_c0 + 1)/m.sqrt(_c0 + z**2)


def pi_cf_zero_at_phase(w, pm, tau, *, m):
    """Largest z/a meeting phase pm at crossover w/a with normalised delay tau."""
    _c0 = pm + tau*w + m.atan(w)
    return -w*m.sin(_c0)/m.cos(_c0)


def pi_cf_phase_gain_slope(w, pm, tau, *, m):
    """d log(k0 k1/a)/d(w/a) along pi_cf_zero_at_phase (one phase spec binding)."""
    _c0 = m.fabs(w)
    _c1 = w**2
    _c2 = _c1 + 1
    _c3 = m.sqrt(_c2)
    _c4 = 1/_c3
    _c5 = pm + tau*w + m.atan(w)
    _c6 = m.cos(_c5)
    _c7 = m.sin(_c5)
    _c8 = tau + 1/_c2
    _c9 = 1/_c0
    _c10 = _c3*_c9
    _c11 = _c1*_c10*_c8
    _c12 = _c7/_c6
    _c13 = _c7**2/_c6**2
    _c14 = _c13 + 1
    _c15 = _c8*w
    return _c0*_c4*_c6*(-_c0*_c12*_c3*(_c12*_c15 + _c14 + _c15*_c7**3/_c6**3)/(_c14*w) + 2*_c10*_c12*w + _c11*_c13 + _c11 + _c12*_c4*_c9*w**3)/(_c1*_c7)


def pi_cf_hf_a(w, hf_ratio, hf_factor, *, m):
    """A of the HF barrier A (z/a)^2 <= B at crossover w/a."""
    _c0 = hf_ratio**2
    return -_c0*hf_factor**4 - _c0*hf_factor**2 + w**4 + w**2


def pi_cf_hf_b(w, hf_ratio, hf_factor, *, m):
    """B of the HF barrier A (z/a)^2 <= B at crossover w/a."""
    _c0 = hf_factor**2
    _c1 = w**2
    _c2 = hf_ratio**2
    return _c0*_c1*(_c0*_c2 - _c1 + _c2 - 1)


def pi_cf_hf_gain_slope(w, hf_ratio, hf_factor, *, m):
    """d log(k0 k1/a)/d(w/a) along the HF barrier (only it binding)."""
    _c0 = w**2
    _c1 = m.sqrt(_c0 + 1)
    _c2 = 1/_c1
    _c3 = hf_factor**2
    _c4 = hf_ratio**2
    _c5 = _c3*_c4
    _c6 = -_c0 + _c5
    _c7 = _c4 - 1
    _c8 = _c6 + _c7
    _c9 = _c4*hf_factor**4 + _c6 - w**4
    _c10 = 1/_c9
    _c11 = 2*_c0
    _c12 = _c0*_c8*(_c11 + 1)
    _c13 = -_c11 + _c5 + _c7
    _c14 = _c10*_c3
    return _c2*(_c0*_c2 + _c1 - _c1*(-_c12*_c3/_c9**2 - _c13*_c14 + 1)/(-_c14*_c8 + 1) + _c1*(_c10*_c12 + _c13)/_c8)/w


def pi_cf_pm_delay_crossover(pm, tau, tau_stab, *, m):
    """The w/a where the PM (delay tau) and the delay spec (delay tau_stab) bind together."""
    return -pm/(tau - tau_stab)

__all__ = ['lag_phase', 'loop_crossover', 'loop_delay_margin', 'loop_hf_gain_db', 'loop_magnitude', 'loop_phase', 'loop_phase_margin', 'loop_phase_slope', 'motor_a', 'motor_full_den0', 'motor_full_den1', 'motor_full_den2', 'motor_full_num', 'motor_full_step_response', 'motor_k0', 'pi_cf_gain_at_crossover', 'pi_cf_hf_a', 'pi_cf_hf_b', 'pi_cf_hf_gain_slope', 'pi_cf_phase_gain_slope', 'pi_cf_pm_delay_crossover', 'pi_cf_zero_at_phase', 'pi_optimum_quartic0', 'pi_optimum_quartic1', 'pi_optimum_quartic2', 'pi_optimum_quartic3', 'pi_optimum_quartic4', 'pi_optimum_zero', 'pi_step_energy', 'plant_magnitude', 'step_response']
