r"""Closed forms of a binary collision shared by the laws (private: the laws' methods are the public API).

Every linear law of ``granular`` (:class:`LinearSpringDashpot`, :class:`GallasSokolowski`) makes the
overlap :math:`\delta` of a head-on collision a damped oscillator,

.. math:: \ddot\delta + 2\beta\,\dot\delta + \omega_0^2\,\delta = 0,
          \qquad \delta(0) = 0,\ \dot\delta(0) = v_0,

with :math:`\omega = \sqrt{\omega_0^2 - \beta^2}`. The restitution coefficient is
:math:`e = -\dot\delta(t_{end})/v_0`:

* **unclipped force** (the dashpot may pull at the end): the contact ends when :math:`\delta = 0`,
  at :math:`t_c = \pi/\omega`, and :math:`e = \exp(-\beta\pi/\omega)` (0 if overdamped: the
  overlap never returns to zero);
* **clipped force** (``limit_damping=True``, :math:`f_n \ge 0`): the force vanishes, and the bodies
  fly apart, when :math:`\ddot\delta = 0`. With :math:`\tan\theta = \omega/\beta` that is at
  :math:`\omega t_f = 2\theta`, and there :math:`\dot\delta = -v_0 e^{-\beta t_f}`, so

  .. math:: e = \exp\!\left(-\frac{2\beta}{\omega}\arctan\frac{\omega}{\beta}\right)
            \quad(\beta < \omega_0), \qquad
            e = \exp\!\left(-\frac{2\beta}{\Omega}\operatorname{artanh}\frac{\Omega}{\beta}\right),
            \ \Omega = \sqrt{\beta^2-\omega_0^2}\quad(\beta > \omega_0),

  :math:`e^{-2}` at critical damping (Schwager & Pöschel, Granular Matter 9, 465 (2007), in one
  formula). It is larger than the unclipped value: clipping removes the dashpot's final pull.
"""

from __future__ import annotations

import math

from ..errors import GranularError


def restitution(omega0: float, beta: float, clipped: bool) -> float:
    """:math:`e(\\omega_0, \\beta)` of the damped oscillator, force clipped at zero or not (module doc)."""
    if beta <= 0.0:
        return 1.0
    if not clipped:
        w2 = omega0 * omega0 - beta * beta
        return math.exp(-beta * math.pi / math.sqrt(w2)) if w2 > 0 else 0.0
    w2 = omega0 * omega0 - beta * beta
    if w2 > 1e-14 * omega0 * omega0:
        w = math.sqrt(w2)
        return math.exp(-2.0 * beta / w * math.atan(w / beta))
    if w2 < -1e-14 * omega0 * omega0:
        big = math.sqrt(-w2)
        return math.exp(-2.0 * beta / big * math.atanh(big / beta))
    return math.exp(-2.0)                                     # critical damping


def beta_for(e: float, omega0: float, clipped: bool, owner: str) -> float:
    """The damping rate :math:`\\beta` that gives restitution ``e`` (the inverse of :func:`restitution`).

    Unclipped: :math:`\\beta = -\\omega_0 \\ln e / \\sqrt{\\pi^2 + \\ln^2 e}` (``e = 0``: critical damping,
    :math:`\\beta = \\omega_0`). Clipped: solved numerically (``e`` must then exceed 0; any ``e`` in
    ``(0, 1]`` is reachable, values below :math:`e^{-2}` need an overdamped contact).
    """
    e = check_restitution(owner, e)
    if e == 1.0:
        return 0.0
    if not clipped:
        if e == 0.0:
            return omega0
        ln = math.log(e)
        return -omega0 * ln / math.sqrt(math.pi ** 2 + ln * ln)
    if e == 0.0:
        raise GranularError(f"{owner}: restitution = 0 cannot be reached with limit_damping=True (the clipped "
                            "force lets the bodies part at the speed they have when it vanishes, e > 0 for any "
                            "damping); pass e > 0, e.g. 0.05, or limit_damping=False")
    from scipy.optimize import brentq

    lo, hi = 0.0, omega0
    while restitution(omega0, hi, True) > e:
        hi *= 4.0
        if hi > 1e12 * omega0:            # pragma: no cover - e far below any representable value
            raise GranularError(f"{owner}: restitution = {e!r} is too small to reach; pass e >= 1e-6")
    return brentq(lambda b: restitution(omega0, b, True) - e, lo, hi, xtol=1e-15 * omega0, rtol=1e-14)


def check_restitution(owner: str, e) -> float:
    """``e`` as a float in [0, 1], or a :class:`GranularError` naming the rule and a fix."""
    try:
        value = float(e)
    except (TypeError, ValueError):
        raise GranularError(f"{owner}: restitution must be a number in [0, 1], got {e!r}; pass e.g. 0.8") from None
    if isinstance(e, bool) or not 0.0 <= value <= 1.0:
        raise GranularError(f"{owner}: restitution must be in [0, 1] (1 elastic, 0 perfectly plastic), got {e!r}; "
                            "pass e.g. 0.8 (glass beads ~0.9, sand ~0.6)")
    return value


# ------------------------------------------------------------------------------------- Hertz (numerical)
def hertz_restitution(q: float, clipped: bool) -> float:
    r"""Restitution of the Hertz law's collision in dimensionless form (no closed form exists).

    With :math:`a = k_n\sqrt{R^*}/m^*`, :math:`b = \gamma_n\sqrt{R^*}` the overlap obeys
    :math:`\ddot\delta = -a\delta^{3/2} - b\delta^{1/2}\dot\delta`; in units of
    :math:`X = (v_0^2/a)^{2/5}` and :math:`T = X/v_0` this is
    :math:`x'' = -x^{3/2} - q\,x^{1/2}x'`, :math:`x(0) = 0`, :math:`x'(0) = 1`, with the single
    parameter :math:`q = b\,v_0^{1/5}a^{-3/5}`: *e* depends on the impact speed through
    :math:`v_0^{1/5}` (faster impacts are more dissipative). Integrated with an adaptive
    Runge-Kutta method to a relative accuracy of about 1e-9; the contact ends when the overlap returns
    to zero, or with ``clipped`` when the force :math:`\propto x^{1/2}(x + q x')` reaches zero.
    """
    if q <= 0.0:
        return 1.0
    from scipy.integrate import solve_ivp

    def rhs(_t, y):
        x = max(y[0], 0.0)
        return [y[1], -x * math.sqrt(x) - q * math.sqrt(x) * y[1]]

    def separated(_t, y):
        return y[0]

    def force_zero(_t, y):
        return y[0] + q * y[1]

    separated.terminal, separated.direction = True, -1
    force_zero.terminal, force_zero.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 1e3), [0.0, 1.0], method="RK45", rtol=1e-10, atol=1e-12, max_step=0.05,
                    events=[force_zero if clipped else separated])
    if sol.status != 1 or not sol.t_events[0].size:
        return 0.0                        # the overlap never returned to zero (overdamped)
    return max(0.0, float(-sol.y_events[0][0][1]))


def hertz_q_for(e: float, clipped: bool, owner: str) -> float:
    """The dimensionless damping :math:`q` of :func:`hertz_restitution` that gives ``e`` (bisection)."""
    e = check_restitution(owner, e)
    if e == 1.0:
        return 0.0
    if e == 0.0:
        raise GranularError(f"{owner}: restitution = 0 is not reached by the Hertz law at any finite damping; "
                            "pass e > 0, e.g. 0.05")
    from scipy.optimize import brentq

    hi = 1.0
    while hertz_restitution(hi, clipped) > e:
        hi *= 4.0
        if hi > 1e8:                      # pragma: no cover
            raise GranularError(f"{owner}: restitution = {e!r} is too small to reach; pass e >= 1e-4")
    return brentq(lambda q: hertz_restitution(q, clipped) - e, 0.0, hi, xtol=1e-12, rtol=1e-10)
