"""Overhead-crane plant (trolley + pendulum payload) for simulation and FMU export.

Pure numpy/scipy: this module has no FMI imports; ``fmu_src/CranePlant.py``
wraps it as an FMI 2.0 co-simulation FMU.

Conventions (SI units, x forward in the direction of travel):

* The trolley is kinematically driven by its acceleration ``a`` (m/s^2),
  held constant over each step (zero-order hold)::

      x' = v,  v' = a

* Linear pendulum (small angles), ``w = sqrt(g/L)``, ``c = damping`` (1/s)::

      theta'' = -(g/L) theta - c theta' + a/L
      x_payload = x - L theta,   v_payload = v - L theta'

* Nonlinear pendulum::

      theta'' = -(g/L) sin(theta) - c theta' + (a/L) cos(theta)
      x_payload = x - L sin(theta),   v_payload = v - L theta' cos(theta)

``theta`` is the rope angle from the vertical, positive when the payload
lags behind the trolley (a positive trolley acceleration from rest gives a
positive theta).  ``damping`` is a plain viscous coefficient on the angular
rate (default 0); it is *not* a damping ratio (the ratio would be c/(2w)).

The linear plant is advanced exactly for any step ``h`` with the matrix
exponential of the augmented 5x5 system ``z = [x, v, theta, theta', a]``,
``z' = M z`` (``a' = 0``), cached per distinct ``h``.  The nonlinear plant is
integrated with ``solve_ivp`` (DOP853, rtol 1e-12, atol 1e-14).

Per-step cost (the plant FMU steps this once per communication step): the state
is kept as four Python floats and the linear step is the 4x5 product with the
cached rows of ``expm(M h)`` written out in plain float arithmetic (numpy call
overhead on a 5-vector is several times the arithmetic); the outputs are
computed once per step, not on every read.

``expm`` here is :func:`matrix_exponential` (a Padé approximant on numpy's
matmul and solve for the usual small ``||M h||``, scipy's expm beyond), not
``scipy.linalg.expm`` alone: scipy's LAPACK solve even on a 5x5 matrix wakes
the OpenBLAS worker threads, which then spin for ~60 ms of CPU -- at the first
step of every run, so on a loaded machine they took the core from the
co-simulation while it cruised.  The two agree to ~1e-16 there.
"""
from __future__ import annotations

import math
from typing import Dict

import numpy as np
from scipy.integrate import solve_ivp

from cranebrake.schema import check, require_finite

__all__ = ["CranePlantModel", "OUTPUT_NAMES", "linear_system_matrix", "matrix_exponential"]

#: Output names, in the order returned by :meth:`CranePlantModel.output_vector`.
OUTPUT_NAMES = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")

_RTOL = 1e-12
_ATOL = 1e-14
_MAX_CACHE = 64


# Padé coefficients b_0..b_m and the 1-norm bounds theta_m of Higham (2005), "The scaling and
# squaring method for the matrix exponential revisited", Table 2.3 / eq. (2.3)-(2.4).
_PADE = {
    3: (120.0, 60.0, 12.0, 1.0),
    5: (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0),
    7: (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0),
    9: (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0, 110880.0,
        3960.0, 90.0, 1.0),
    13: (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
         129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
         40840800.0, 960960.0, 16380.0, 182.0, 1.0),
}
_THETA = {3: 1.495585217958292e-2, 5: 2.539398330063230e-1, 7: 9.504178996162932e-1,
          9: 2.097847961257068e0, 13: 5.371920351148152e0}


def matrix_exponential(A) -> np.ndarray:
    """``exp(A)`` of a small square matrix.

    For ``||A||_1 <= 5.37`` (e.g. the plant's ``M h`` for h = 1 ms and L >= ~2 mm, or h = 10 ms
    and L >= ~20 mm) a diagonal Padé approximant of degree 3/5/7/9/13 chosen from the 1-norm, no
    scaling (Higham 2005; backward error at unit roundoff), on numpy's matmul and solve: unlike
    ``scipy.linalg.expm`` it does not wake OpenBLAS's worker threads (see the module docstring).
    Larger norms would need scaling and squaring, where scipy's Al-Mohy & Higham (2009) algorithm
    is the more accurate one: those go to ``scipy.linalg.expm``."""
    A = np.asarray(A, dtype=float)
    norm = float(np.max(np.sum(np.abs(A), axis=0))) if A.size else 0.0
    if not norm <= _THETA[13]:      # large, or not finite
        from scipy.linalg import expm

        return expm(A)
    ident = np.eye(A.shape[0])
    A2 = A @ A
    for m in (3, 5, 7, 9):
        if norm <= _THETA[m]:
            b = _PADE[m]
            power, u, v = ident, b[1] * ident, b[0] * ident
            for k in range(2, m + 1, 2):
                power = power @ A2
                u = u + b[k + 1] * power
                v = v + b[k] * power
            u = A @ u
            return np.linalg.solve(v - u, v + u)
    A4 = A2 @ A2
    A6 = A4 @ A2
    b = _PADE[13]
    u = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * ident)
    v = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * ident
    return np.linalg.solve(v - u, v + u)


def linear_system_matrix(L: float, g: float, damping: float = 0.0) -> np.ndarray:
    """Augmented 5x5 matrix ``M`` with ``z' = M z``, ``z = [x, v, theta, theta', a]``."""
    M = np.zeros((5, 5))
    M[0, 1] = 1.0
    M[1, 4] = 1.0
    M[2, 3] = 1.0
    M[3, 2] = -g / L
    M[3, 3] = -damping
    M[3, 4] = 1.0 / L
    return M


class CranePlantModel:
    """Trolley + pendulum state ``(x, v, theta, theta')`` advanced in ZOH steps.

    Parameters are validated on construction through the schema
    (cranebrake/schema.py; ``ValueError`` naming the offending value): L and g
    in [1e-3, 1e3], damping >= 0, theta0 within ±π/2, all finite.
    """

    def __init__(
        self,
        L: float = 0.5,
        g: float = 9.81,
        x0: float = 0.0,
        v0: float = 0.0,
        theta0: float = 0.0,
        dtheta0: float = 0.0,
        nonlinear: bool = False,
        damping: float = 0.0,
    ):
        self.L = check("length", L, "L")            # ranges: cranebrake/schema.py
        self.g = check("gravity", g, "g")
        self.damping = check("damping", damping)
        self.nonlinear = bool(nonlinear)
        state = [check(n, v) for n, v in (("x0", x0), ("v0", v0), ("theta0", theta0), ("dtheta0", dtheta0))]
        self._set_state(*state)
        self.time = 0.0
        self._M = linear_system_matrix(self.L, self.g, self.damping)
        self._phi_cache: Dict[float, np.ndarray] = {}
        self._rows_h: float | None = None   # step size of self._rows
        self._rows: tuple = ()              # rows 0..3 of expm(M h) as 20 floats

    def _set_state(self, x: float, v: float, th: float, om: float) -> None:
        """Store the state (Python floats) and the outputs derived from it."""
        self._x, self._v, self._th, self._om = x, v, th, om
        if self.nonlinear:
            self._xp = x - self.L * math.sin(th)
            self._vp = v - self.L * om * math.cos(th)
        else:
            self._xp = x - self.L * th
            self._vp = v - self.L * om

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> np.ndarray:
        """Copy of ``[x, v, theta, theta']``."""
        return np.array([self._x, self._v, self._th, self._om])

    @property
    def omega(self) -> float:
        """Undamped natural frequency ``sqrt(g/L)`` in rad/s."""
        return math.sqrt(self.g / self.L)

    @property
    def x_trolley(self) -> float:
        return self._x

    @property
    def v_trolley(self) -> float:
        return self._v

    @property
    def theta(self) -> float:
        return self._th

    @property
    def dtheta(self) -> float:
        return self._om

    @property
    def x_payload(self) -> float:
        return self._xp

    @property
    def v_payload(self) -> float:
        return self._vp

    def output_values(self) -> tuple:
        """All outputs as a tuple in the order of :data:`OUTPUT_NAMES`."""
        return self._x, self._v, self._th, self._om, self._xp, self._vp

    def outputs(self) -> Dict[str, float]:
        """All outputs as a dict keyed by :data:`OUTPUT_NAMES`."""
        return dict(zip(OUTPUT_NAMES, self.output_values()))

    def output_vector(self) -> np.ndarray:
        return np.array(self.output_values())

    # ---------------------------------------------------------------- dynamics
    def transition_matrix(self, h: float) -> np.ndarray:
        """Cached ``expm(M h)`` (5x5) of the augmented linear system."""
        phi = self._phi_cache.get(h)
        if phi is None:
            if len(self._phi_cache) >= _MAX_CACHE:
                self._phi_cache.clear()
            phi = matrix_exponential(self._M * h)
            self._phi_cache[h] = phi
        return phi

    def _rhs(self, _t, s, a):
        _, v, th, om = s
        g_l = self.g / self.L
        return [
            v,
            a,
            om,
            -g_l * math.sin(th) - self.damping * om + (a / self.L) * math.cos(th),
        ]

    def advance(self, a_trolley: float, h: float) -> None:
        """Advance by ``h`` seconds with the trolley acceleration held at ``a_trolley``
        (what :meth:`step` does, without returning the state).

        On invalid input (non-finite acceleration, ``h <= 0`` or non-finite) a
        ``ValueError`` is raised and the state is left unchanged.
        """
        a, h = a_trolley, h
        if not (a.__class__ is float and math.isfinite(a)):
            a = require_finite("a_trolley", a)
        if not (h.__class__ is float and math.isfinite(h)):
            h = require_finite("h", h)
        if h <= 0.0:
            raise ValueError(f"h must be > 0 (step size in s), got {h!r}")
        if self.nonlinear:
            sol = solve_ivp(
                self._rhs,
                (0.0, h),
                np.array([self._x, self._v, self._th, self._om]),
                method="DOP853",
                rtol=_RTOL,
                atol=_ATOL,
                args=(a,),
            )
            if not sol.success:
                raise RuntimeError(f"nonlinear plant integration failed: {sol.message}")
            x, v, th, om = (float(c) for c in sol.y[:, -1])
        else:
            if h != self._rows_h:
                self._rows = tuple(float(c) for c in self.transition_matrix(h)[:4].ravel())
                self._rows_h = h
            (p00, p01, p02, p03, p04, p10, p11, p12, p13, p14,
             p20, p21, p22, p23, p24, p30, p31, p32, p33, p34) = self._rows
            x0, v0, th0, om0 = self._x, self._v, self._th, self._om
            x = p00 * x0 + p01 * v0 + p02 * th0 + p03 * om0 + p04 * a
            v = p10 * x0 + p11 * v0 + p12 * th0 + p13 * om0 + p14 * a
            th = p20 * x0 + p21 * v0 + p22 * th0 + p23 * om0 + p24 * a
            om = p30 * x0 + p31 * v0 + p32 * th0 + p33 * om0 + p34 * a
        if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(th) and math.isfinite(om)):
            raise RuntimeError(f"plant state became non-finite: {np.array([x, v, th, om])!r}")
        self._set_state(x, v, th, om)
        self.time += h

    def step(self, a_trolley: float, h: float) -> np.ndarray:
        """Advance by ``h`` seconds with the trolley acceleration held at ``a_trolley``.

        Returns the new state ``[x, v, theta, theta']`` (a copy).  On invalid
        input (non-finite acceleration, ``h <= 0`` or non-finite) a
        ``ValueError`` is raised and the state is left unchanged.
        """
        self.advance(a_trolley, h)
        return self.state

    def __repr__(self) -> str:
        kind = "nonlinear" if self.nonlinear else "linear"
        return (
            f"CranePlantModel({kind}, L={self.L}, g={self.g}, damping={self.damping}, "
            f"state={[self._x, self._v, self._th, self._om]})"
        )
