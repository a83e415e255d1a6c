#!/usr/bin/env python3
"""Regenerate the bit-exact test vectors of the `dynamics` crate from the original Python stack.

Not run by the test suite (the vectors are committed); run it by hand to regenerate or to check a
new numpy/scipy:

    python3 -m venv /tmp/pyref && /tmp/pyref/bin/pip install numpy scipy
    /tmp/pyref/bin/python environments/tests/data/generate_scipy_vectors.py --check

Generated with numpy 2.4.6 / scipy 1.17.1 (scipy-openblas 0.3.31, x86-64 with AVX-512). With that
stack this replica of the original notebook (c4dynamics 2.6.0 `helicopter` environment, copied
below because c4dynamics drags in heavy dependencies; its `F`, `G`, `dynamics`, `reference` are
verbatim) reproduces every row of reference/default_on and default_off/trajectory.csv
bit-for-bit; `--check` verifies that again.

Files written next to this script (numbers printed with repr, i.e. round-trip precision):
- dynamics_vectors.csv:  x (4), u (2) -> c4dynamics helicopter.dynamics(t, x, u) (4); the last
                         80 rows are states where numpy's `x**2` (libm pow) differs from x*x
- reference_vectors.csv: t -> c4dynamics helicopter.reference(t) (6)
- rk45_vectors.csv:      one solve_ivp(RK45, [t0, t0+h], max_step, rtol 1e-6, atol 1e-9) call:
                         t0, h, max_step, x0 (4), u (2) -> steps, nfev, x1 (4); includes calls of
                         the closed-loop reference runs (learning on and off)
"""
import csv
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

HERE = Path(__file__).resolve().parent
d2r = np.pi / 180  # c4dynamics.utils.const: d2r = np.pi / 180


class Helicopter:
    """c4dynamics 2.6.0 c4dynamics/envs/environments.py `helicopter`, methods verbatim."""

    Jp = 0.0215
    Jy = 0.0237
    Dp = 0.0171
    Dy = 0.232
    Kpp = 0.0015
    Kpy = 0.0021
    Kyp = -0.0027
    Kyy = 0.0014
    Lcm = 0.0071
    M = 1.075
    g = 9.81

    def F(self, X, mass=None, lcm=None, jy=None, jp=None):
        M = self.M if mass is None else mass
        Lcm = self.Lcm if lcm is None else lcm
        Jy = self.Jy if jy is None else jy
        Jp = self.Jp if jp is None else jp
        theta, psi, dtheta, dpsi = X
        beta1 = Jp + M * Lcm**2
        beta2 = (- M * self.g * Lcm * np.cos(theta)
                 - self.Dp * dtheta
                 - M * Lcm**2 * dpsi**2 * np.sin(theta) * np.cos(theta))
        gamma1 = Jy + M * Lcm**2 * np.cos(theta)**2
        gamma2 = (- self.Dy * dpsi
                  + 2.0 * M * Lcm**2 * dpsi * dtheta * np.sin(theta) * np.cos(theta))
        return np.array([beta2 / beta1, gamma2 / gamma1])

    def G(self, X, mass=None, lcm=None, jy=None, jp=None, kpy=None, kyy=None):
        M = self.M if mass is None else mass
        Lcm = self.Lcm if lcm is None else lcm
        Jy = self.Jy if jy is None else jy
        Jp = self.Jp if jp is None else jp
        Kpy = self.Kpy if kpy is None else kpy
        Kyy = self.Kyy if kyy is None else kyy
        theta, psi, dtheta, dpsi = X
        beta1 = Jp + M * Lcm**2
        gamma1 = Jy + M * Lcm**2 * np.cos(theta)**2
        return np.array([[self.Kpp / beta1, Kpy / beta1],
                         [self.Kyp / gamma1, Kyy / gamma1]])

    def dynamics(self, t, y, u):
        x1, x2 = y[:2], y[2:]
        dx1 = x2
        dx2 = self.F(y) + self.G(y) @ u
        return np.concatenate([dx1, dx2])

    def reference(self, t):
        xd = np.array([10 * np.sin(t), 15 * np.cos(t)]) * d2r
        xd_d = np.array([10 * np.cos(t), -15 * np.sin(t)]) * d2r
        xd_dd = np.array([-10 * np.sin(t), -15 * np.cos(t)]) * d2r
        return xd, xd_d, xd_dd


env = Helicopter()

# ---- the original notebook's controller (learning_controller_notebook.txt), verbatim maths ----


def backstepping(x1, x2, xd, xd_d, xd_dd, K1):
    z1 = x1 - xd
    alpha = -K1 @ z1 + xd_d
    z2 = x2 - alpha
    alpha_d = -K1 @ (x2 - xd_d) + xd_dd
    return z1, z2, alpha_d


def blf_control(z1, z2, F, G, alpha_d, K2, omega, kb):
    z1_safe = np.clip(z1, -0.999 * kb, 0.999 * kb)
    blf = z1_safe / (kb**2 - z1_safe**2)
    P = G @ G.T + omega * np.eye(2)
    rhs = -blf - K2 @ z2 - F + alpha_d
    return np.clip(G.T @ np.linalg.solve(P, rhs), -50.0, 50.0)


def rbf_basis(Z, centers, width):
    diff = Z - centers
    return np.exp(-np.sum(diff**2, axis=1) / width**2)


def make_centers(n_nodes, input_dim, bounds, rng):
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    return rng.uniform(0, 1, size=(n_nodes, input_dim)) * (hi - lo) + lo


def critic_update(Wc, Hc, Hc_next, residual, Qe, gamma, lc, dt, weight_limit=None):
    e = residual
    I = e @ Qe @ e
    J = Wc @ Hc
    Jn = Wc @ Hc_next
    phi = I * dt + gamma * (Jn - J)
    norm = 1.0 + Hc @ Hc
    Wc = Wc + lc * phi * Hc / norm * dt
    if weight_limit is not None:
        Wc = np.clip(Wc, -weight_limit, weight_limit)
    return Wc, max(0.0, J), phi


def actor_update(Wa, Ha, residual, Qe, phi, la, kappa, dt, weight_limit=None):
    sigma = 0.01
    grad_imm = 2.0 * (Qe @ residual)
    gate = 1.0 + kappa * np.tanh(-phi)
    dWa = la * gate * np.outer(Ha, grad_imm) - sigma * Wa
    Wa = Wa + dWa * dt
    if weight_limit is not None:
        Wa = np.clip(Wa, -weight_limit, weight_limit)
    return Wa


K1 = np.diag([15.0, 5.0])
K2 = np.diag([2.0, 1.5])
kb = np.array([0.5, 1.6])
omega = 0.01
lc, la, bc, ba, Nc, Na = 5.0, 5.0, 0.8, 20.0, 32, 64
gamma, Qe, kappa, Wc_max, Wa_max = 0.999, np.eye(2), 1.0, 100.0, 100.0
critic_bounds = [(-0.5, 0.5), (-1.6, 1.6), (-2.0, 2.0), (-2.0, 2.0)]
actor_bounds = [(-0.3, 0.3), (-0.3, 0.3), (-1.0, 1.0), (-1.0, 1.0)]
mass_factor, jy_factor, jp_factor, kpy_factor, kyy_factor = 1.2, 0.2, 0.1, 1.35, 0.4
seed = 42
_rng = np.random.default_rng(seed)
critic_centers = make_centers(Nc, 4, critic_bounds, _rng)
actor_centers = make_centers(Na, 4, actor_bounds, _rng)


def solve(t0, h, x0, u, max_step):
    sol = solve_ivp(env.dynamics, [t0, t0 + h], x0, args=(u,), method='RK45',
                    max_step=max_step, rtol=1e-6, atol=1e-9)
    assert sol.success, sol.message
    return sol.y[:, -1], len(sol.t) - 1, sol.nfev


def run_controller(dt=0.001, T=25.0, learning=True):
    """The notebook's run_controller loop; returns rows (t, X, xd, u) and the solve_ivp calls."""
    X = np.zeros(4)
    Wc = np.random.default_rng(seed).normal(0, 0.01, size=Nc)
    Wa = np.random.default_rng(seed).normal(0, 0.01, size=(Na, 2))
    Hc_prev = np.zeros(Nc)
    f_hat = np.zeros(2)
    rows, calls = [], []
    for t in np.arange(0, T, dt):
        F_control = env.F(X, mass=env.M * mass_factor, jy=env.Jy * jy_factor, jp=env.Jp * jp_factor)
        G_control = env.G(X, mass=env.M * mass_factor, jy=env.Jy * jy_factor, jp=env.Jp * jp_factor,
                          kpy=env.Kpy * kpy_factor, kyy=env.Kyy * kyy_factor)
        xd, xd_d, xd_dd = env.reference(t)
        x1, x2 = X[:2].copy(), X[2:].copy()
        z1, z2, alpha_d = backstepping(x1, x2, xd, xd_d, xd_dd, K1)
        u = blf_control(z1, z2, F_control + f_hat, G_control, alpha_d, K2, omega, kb)
        rows.append((t, *X, *xd, *u))
        X0 = X.copy()
        X, steps, nfev = solve(t, dt, X, u, dt)
        calls.append((t, dt, dt, X0, u.copy(), steps, nfev, X.copy()))
        residual = (X[2:] - x2) / dt - F_control - G_control @ u - f_hat
        Hc = rbf_basis(X, critic_centers, bc)
        Wc, J_hat, phi_td = critic_update(Wc, Hc_prev, Hc, residual, Qe, gamma, lc, dt,
                                          weight_limit=Wc_max)
        Hc_prev = Hc.copy()
        Ha = rbf_basis(X, actor_centers, ba)
        Wa = actor_update(Wa, Ha, residual, Qe, phi_td, la, kappa, dt, weight_limit=Wa_max)
        f_hat = np.clip(Wa.T @ Ha, -20.0, 20.0) * learning
    return rows, calls


def check_reference_runs(runs):
    ok = True
    for which, (rows, _) in runs.items():
        path = HERE.parents[2] / 'tests/data/reference' / f'default_{which}' / 'trajectory.csv'
        ref = list(csv.DictReader(open(path)))
        cols = ['t', 'theta', 'psi', 'dtheta', 'dpsi', 'theta_ref', 'psi_ref', 'Vp', 'Vy']
        bad = sum(1 for i, r in enumerate(ref)
                  if tuple(float(r[c]) for c in cols) != tuple(float(v) for v in rows[10 * i]))
        print(f'default_{which}: {len(ref)} rows, {bad} differ from this replica')
        ok &= bad == 0
    return ok


def main():
    rng = np.random.default_rng(20240601)
    r = repr

    with open(HERE / 'dynamics_vectors.csv', 'w') as fh:
        fh.write('theta,psi,dtheta,dpsi,Vp,Vy,d_theta,d_psi,dd_theta,dd_psi\n')
        for i in range(1500):
            scale = [0.3, 1.0, 3.0][i % 3]
            x = rng.uniform(-1, 1, size=4) * np.array([np.pi, np.pi, 4 * scale, 4 * scale])
            u = rng.uniform(-50, 50, size=2)
            if i % 50 == 0:
                u = np.zeros(2)
            d = env.dynamics(0.0, x, u)
            fh.write(','.join(r(float(v)) for v in (*x, *u, *d)) + '\n')
        # States where numpy's `cos(theta)**2` or `dpsi**2` (libm pow) differs from x*x.
        crafted = np.random.default_rng(7)
        found = {'cos': 0, 'dpsi': 0}
        while min(found.values()) < 40:
            x = crafted.uniform(-1, 1, size=4) * np.array([np.pi, np.pi, 4.0, 4.0])
            c = np.cos(x[0])
            kind = ('cos' if c**2 != c * c else
                    'dpsi' if x[3]**2 != x[3] * x[3] else None)
            if kind is None or found[kind] >= 40:
                continue
            found[kind] += 1
            u = crafted.uniform(-50, 50, size=2)
            d = env.dynamics(0.0, x, u)
            fh.write(','.join(r(float(v)) for v in (*x, *u, *d)) + '\n')

    with open(HERE / 'reference_vectors.csv', 'w') as fh:
        fh.write('t,theta_d,psi_d,dtheta_d,dpsi_d,ddtheta_d,ddpsi_d\n')
        ts = list(rng.uniform(0, 100, size=800)) + [k * 0.001 for k in rng.integers(0, 200000, 200)]
        for t in ts:
            xd, xdd, xddd = env.reference(float(t))
            fh.write(','.join(r(float(v)) for v in (float(t), *xd, *xdd, *xddd)) + '\n')

    runs = {w: run_controller(learning=(w == 'on')) for w in ('on', 'off')}
    if '--check' in sys.argv and not check_reference_runs(runs):
        sys.exit('the replica does not reproduce the reference runs')

    with open(HERE / 'rk45_vectors.csv', 'w') as fh:
        fh.write('source,t0,h,max_step,theta0,psi0,dtheta0,dpsi0,Vp,Vy,steps,nfev,'
                 'theta1,psi1,dtheta1,dpsi1\n')

        def put(source, t0, h, max_step, x0, u, steps, nfev, x1):
            fh.write(','.join([source] + [r(float(v)) for v in (t0, h, max_step, *x0, *u)]
                              + [str(steps), str(nfev)] + [r(float(v)) for v in x1]) + '\n')

        for which, (_, calls) in runs.items():
            picked = list(range(0, 20)) + list(range(20, len(calls), 125))
            for k in picked:
                put(f'default_{which}', *calls[k])
        for i in range(280):
            t0 = [0.0, 0.001 * int(rng.integers(0, 25000)), float(rng.uniform(0, 1000))][i % 3]
            x0 = rng.uniform(-1, 1, size=4) * np.array([1.0, 3.0, 3.0, 3.0])
            u = rng.uniform(-50, 50, size=2)
            h, max_step = [(0.001, 0.001), (0.002, 0.001), (0.01, 0.001), (0.05, 0.01),
                           (0.001, np.inf), (1.0, np.inf), (0.3, np.inf)][i % 7]
            x1, steps, nfev = solve(t0, h, x0, u, max_step)
            put('random', t0, h, max_step, x0, u, steps, nfev, x1)
    print('vectors written to', HERE)


if __name__ == '__main__':
    main()
