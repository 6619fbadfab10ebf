"""A straightforward SciPy implementation of smarod's rod model, written the way a MATLAB
user would write it with `fsolve` + `ode45`: `scipy.optimize.fsolve` around
`scipy.integrate.solve_ivp`, one Python call per right-hand side.

It is the same model as crates/cosserat (docs: DESIGN.md, "The rod model"), written
independently from the equations, so it serves two purposes:

* the baseline of bench/python_vs_scipy.py (how much faster is `smarod`?), and
* an independent cross-check of the Rust solver (tests/test_scipy_reference.py).

Model (SI units, base frame, +Z along the undeformed backbone):

    p' = R e3,  R' = R û,  u = K⁻¹ (Rᵀ m + M_t),  K = diag(EI, EI, GJ)
    n(s) = (w + ρ A (L − s)) g ĝ                     (closed form, no shooting)
    m' = −p' × n,  m(L) = 0                           (shoot on m(0))
    M_t = Σ T_i L0 (−sin θ_i, cos θ_i, 0)             (section frame)
    T_i = F_i exp(−μ φ),  φ = arccos(e3 · R(L) e3)    (capstan friction, pull-in)

Inverse kinematics shoots on (m(0), Mx, My) with the tip XY error as two more residuals,
then allocates the tendon tensions for (Mx, My) in the 120° sector that contains it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

G_M_PER_S2 = 9.81


@dataclass
class Rod:
    """Paper parameters (Table 2 of the seed paper), SI units."""

    length_m: float = 0.120
    radius_m: float = 0.4e-3
    youngs_modulus_pa: float = 77.59e9
    poisson_ratio: float = 0.33
    density_kg_per_m3: float = 9.35e4
    tendon_offset_m: float = 8e-3
    tendon_angles_rad: tuple[float, float, float] = field(
        default_factory=lambda: (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)
    )
    tip_mass_offset_kg: float = 0.0

    @property
    def area_m2(self) -> float:
        return math.pi * self.radius_m**2

    @property
    def stiffness(self) -> np.ndarray:
        """diag(EI, EI, GJ) in N·m²."""
        second_moment = math.pi * self.radius_m**4 / 4.0
        shear_modulus = self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))
        return np.array(
            [
                self.youngs_modulus_pa * second_moment,
                self.youngs_modulus_pa * second_moment,
                shear_modulus * 2.0 * second_moment,
            ]
        )

    def moment_arms(self) -> np.ndarray:
        """(3, 2): the section-frame (Mx, My) per newton of each tendon."""
        th = np.asarray(self.tendon_angles_rad)
        return self.tendon_offset_m * np.stack([-np.sin(th), np.cos(th)], axis=1)


@dataclass
class Shape:
    tip_m: np.ndarray  # (3,)
    rotation: np.ndarray  # (3, 3)
    backbone_m: np.ndarray  # (K, 3)
    base_moment_nm: np.ndarray  # (3,)
    bend_angle_rad: float
    residual: float


def _hat(u: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def _integrate(rod: Rod, m0, moment_t, load_kg, gravity, rtol, atol, samples=None):
    """Integrate p, R, m from the base to the tip for a given base moment m(0)."""
    length = rod.length_m
    k_inv = 1.0 / rod.stiffness
    weight_per_m = rod.density_kg_per_m3 * rod.area_m2
    g_vec = G_M_PER_S2 * np.asarray(gravity, dtype=float)
    mass_kg = load_kg + rod.tip_mass_offset_kg

    def rhs(s, y):
        rot = y[3:12].reshape(3, 3)
        m = y[12:15]
        n = (mass_kg + weight_per_m * (length - s)) * g_vec
        u = k_inv * (rot.T @ m + moment_t)
        dp = rot[:, 2]
        drot = rot @ _hat(u)
        dm = -np.cross(dp, n)
        return np.concatenate([dp, drot.ravel(), dm])

    y0 = np.concatenate([np.zeros(3), np.eye(3).ravel(), np.asarray(m0, dtype=float)])
    t_eval = None if samples is None else np.linspace(0.0, length, samples)
    sol = solve_ivp(rhs, (0.0, length), y0, method="RK45", rtol=rtol, atol=atol, t_eval=t_eval)
    return sol


def _fsolve(residual, x0, accept=1e-8):
    """fsolve, judged like MATLAB's exit flag: its answer stands if the residual is small,
    even when it stopped because the integrator's noise left it no further progress."""
    x, info, ier, msg = fsolve(residual, x0, full_output=True, xtol=1e-10)
    if ier != 1 and np.max(np.abs(info["fvec"])) > accept:
        raise RuntimeError(f"fsolve did not converge: {msg}")
    return x


def _tendon_moment(rod: Rod, tensions_n) -> np.ndarray:
    mxy = np.asarray(tensions_n, dtype=float) @ rod.moment_arms()
    return np.array([mxy[0], mxy[1], 0.0])


def _bend_angle(rot_tip: np.ndarray) -> float:
    return math.acos(min(1.0, max(-1.0, rot_tip[2, 2])))


def forward(
    rod: Rod,
    tensions_n,
    load_kg: float = 0.0,
    gravity=(0.0, 0.0, 1.0),
    mu: float = 0.0,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    samples: int = 21,
) -> Shape:
    """Shape from measured (load-cell) tensions: shoot on m(0) (and φ when μ > 0)."""
    tensions_n = np.asarray(tensions_n, dtype=float)
    scale = rod.stiffness[0] / rod.length_m  # moments around 1 N·m² / 0.12 m: keep fsolve well scaled

    def unpack(x):
        phi = x[3] if mu > 0.0 else 0.0
        return x[:3] * scale, phi

    def residual(x):
        m0, phi = unpack(x)
        moment_t = _tendon_moment(rod, tensions_n * math.exp(-mu * phi))
        sol = _integrate(rod, m0, moment_t, load_kg, gravity, rtol, atol)
        end = sol.y[:, -1]
        res = list(end[12:15] / scale)
        if mu > 0.0:
            res.append(phi - _bend_angle(end[3:12].reshape(3, 3)))
        return res

    x0 = np.zeros(4 if mu > 0.0 else 3)
    x = _fsolve(residual, x0)
    m0, phi = unpack(x)
    moment_t = _tendon_moment(rod, tensions_n * math.exp(-mu * phi))
    sol = _integrate(rod, m0, moment_t, load_kg, gravity, rtol, atol, samples=samples)
    end = sol.y[:, -1]
    rot = end[3:12].reshape(3, 3)
    return Shape(
        tip_m=end[:3].copy(),
        rotation=rot.copy(),
        backbone_m=sol.y[:3, :].T.copy(),
        base_moment_nm=m0,
        bend_angle_rad=_bend_angle(rot),
        residual=float(np.linalg.norm(end[12:15])),
    )


def allocate(rod: Rod, moment_nm, pretension_n: float = 0.0) -> np.ndarray:
    """Non-negative tensions of the two tendons bounding the sector that holds (Mx, My)."""
    arms = rod.moment_arms()
    moment_nm = np.asarray(moment_nm, dtype=float)
    best = None
    for i, j in ((0, 1), (1, 2), (2, 0)):
        pair = np.stack([arms[i], arms[j]], axis=1)
        ti, tj = np.linalg.solve(pair, moment_nm)
        if ti >= -1e-12 and tj >= -1e-12:
            best = np.zeros(3)
            best[i], best[j] = max(ti, 0.0), max(tj, 0.0)
            break
    if best is None:  # numerically on a boundary: take the least negative pair
        raise RuntimeError(f"no sector holds moment {moment_nm}")
    return best + pretension_n


@dataclass
class IkResult:
    tensions_n: np.ndarray
    moment_nm: np.ndarray
    shape: Shape


def inverse(
    rod: Rod,
    target_xy_m,
    load_kg: float = 0.0,
    gravity=(0.0, 0.0, 1.0),
    mu: float = 0.0,
    pretension_n: float = 0.0,
    rtol: float = 1e-6,
    atol: float = 1e-9,
) -> IkResult:
    """Tensions that put the tip's XY projection on the target: shoot on (m(0), Mx, My)."""
    target = np.asarray(target_xy_m, dtype=float)[:2]
    scale = rod.stiffness[0] / rod.length_m
    length = rod.length_m

    def residual(x):
        m0 = x[:3] * scale
        moment_t = np.array([x[3] * scale, x[4] * scale, 0.0])
        sol = _integrate(rod, m0, moment_t, load_kg, gravity, rtol, atol)
        end = sol.y[:, -1]
        return list(end[12:15] / scale) + list((end[:2] - target) / length)

    x = _fsolve(residual, np.zeros(5))
    moment = x[3:5] * scale
    effective = allocate(rod, moment, pretension_n)
    m0 = x[:3] * scale
    sol = _integrate(rod, m0, np.array([moment[0], moment[1], 0.0]), load_kg, gravity, rtol, atol, samples=21)
    end = sol.y[:, -1]
    rot = end[3:12].reshape(3, 3)
    phi = _bend_angle(rot)
    shape = Shape(
        tip_m=end[:3].copy(),
        rotation=rot.copy(),
        backbone_m=sol.y[:3, :].T.copy(),
        base_moment_nm=m0,
        bend_angle_rad=phi,
        residual=float(np.linalg.norm(end[12:15])),
    )
    # Undo the capstan friction (pull-in): the load cell reads more than reaches the tip.
    return IkResult(tensions_n=effective * math.exp(mu * phi), moment_nm=moment, shape=shape)
