"""Compiled element-wise steps of the control laws, over (n, 7) state arrays.

The controllers hold their state as (n, 7) arrays (``n`` copies of 7 joints; a single
controller has ``n = 1``) and write it in place through these kernels. numpy's cost per
call dominates on 7 values, so the element-wise arithmetic of one step runs in one
compiled loop; the matrix products stay in numpy (BLAS), outside the kernels.

Each kernel evaluates the numpy expressions of its docstring in the same order of
operations, so the results have the same bits: only element-wise IEEE operations
(``+ - * /``, ``sqrt``, ``abs``, comparisons) and libm's ``pow`` and ``cbrt``, which
numpy calls too (:func:`power` keeps numpy's shortcuts for the exponents 1, 2 and 0.5).
``tests/test_kernels.py`` checks the kernels against the numpy expressions.

Compiled on first use and cached on disk (``cache=True``): importing the package
compiles nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NEVER = np.iinfo(np.int64).max // 4
"""Steps since a stance switch of a copy whose stance has not changed since reset."""


@njit(cache=True)
def sign(x: float) -> float:
    """``np.sign`` of one float (0 at +-0, NaN at NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0 if x == 0.0 else x


@njit(cache=True)
def power(x: float, a: float) -> float:
    """``x ** a`` as numpy's ``ndarray ** float`` gives it (square, identity and square
    root for the exponents 2, 1 and 0.5; libm's pow otherwise)."""
    if a == 2.0:
        return x * x
    if a == 1.0:
        return x
    if a == 0.5:
        return math.sqrt(x)
    return x**a


@njit(cache=True)
def maximum(a: float, b: float) -> float:
    """``np.maximum`` of two floats (NaN if either is NaN, the first one first)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


@njit(cache=True)
def observe(obs: np.ndarray, starts: np.ndarray, stance_index: int, double_index: int,
            parts: np.ndarray, right: np.ndarray, prev: np.ndarray, prev_double: np.ndarray,
            switch_step: np.ndarray, step_count: np.ndarray, since: np.ndarray
            ) -> tuple[int, bool]:
    """Split the (n, n_obs) observations and record stance switches, in place.

    ``parts[k, i]`` = ``obs[i, starts[k]:starts[k] + 7]``; ``right`` = stance flag > 0.5.
    ``prev`` (n, int8) is the last stance flag (-1 after reset), ``prev_double`` (n, int8)
    the last double-support flag (``obs[:, double_index]``; -1 after reset, unused when
    ``double_index < 0``), ``switch_step`` (n,) the step of the last switch (-1: none
    since reset); ``since`` (n,) the steps since it (:data:`NEVER` where there was none).
    A switch is a change of the stance flag, or the double-support flag rising (a
    landing: the impact and the closed chain's model). Returns the smallest ``since``
    and whether a copy takes its first step (``step_count == 0``).
    """
    low, first = NEVER, False
    for i in range(obs.shape[0]):
        for k in range(parts.shape[0]):
            for j in range(parts.shape[2]):
                parts[k, i, j] = obs[i, starts[k] + j]
        right[i] = obs[i, stance_index] > 0.5
        cur = 1 if right[i] else 0
        if prev[i] >= 0 and cur != prev[i]:
            switch_step[i] = step_count[i]
        prev[i] = cur
        if double_index >= 0:
            down = 1 if obs[i, double_index] > 0.5 else 0
            if prev_double[i] == 0 and down == 1:
                switch_step[i] = step_count[i]
            prev_double[i] = down
        since[i] = step_count[i] - switch_step[i] if switch_step[i] >= 0 else NEVER
        low = min(low, since[i])
        first = first or step_count[i] == 0
    return low, first


@njit(cache=True)
def clip(tau: np.ndarray, limits: np.ndarray, out: np.ndarray) -> None:
    """``out = np.minimum(np.maximum(tau, -limits), limits)`` (N m, (n, 7))."""
    for i in range(tau.shape[0]):
        for j in range(tau.shape[1]):
            lo = -limits[j]
            x = tau[i, j]
            x = x if x != x or x >= lo else lo
            out[i, j] = x if x != x or x <= limits[j] else limits[j]


@njit(cache=True)
def tick(step_count: np.ndarray) -> None:
    """``step_count += 1``, in place."""
    for i in range(step_count.shape[0]):
        step_count[i] += 1


@njit(cache=True)
def computed_torque(parts: np.ndarray, kp: np.ndarray, kd: np.ndarray, e: np.ndarray,
                    cmd: np.ndarray) -> None:
    """The CTC's element-wise part: ``e = q - q_ref`` and ``cmd = ddq_ref - kd (dq -
    dq_ref) - kp e`` (all (n, 7); ``parts`` = (q, dq, q_ref, dq_ref, ddq_ref))."""
    for i in range(e.shape[0]):
        for j in range(e.shape[1]):
            ej = parts[0, i, j] - parts[2, i, j]
            e[i, j] = ej
            cmd[i, j] = parts[4, i, j] - kd[j] * (parts[1, i, j] - parts[3, i, j]) - kp[j] * ej


@njit(cache=True)
def sliding_mode(parts: np.ndarray, lam: np.ndarray, k: np.ndarray, layer: np.ndarray,
                 phi: np.ndarray, s: np.ndarray, cmd: np.ndarray, switch: np.ndarray) -> None:
    """The SMC's element-wise part (all (n, 7); ``parts`` as for :func:`computed_torque`)::

        s = de + lam e;  cmd = ddq_ref - lam de
        switch = k clip(s / phi, -1, 1) where ``layer``, else k sign(s)
    """
    for i in range(s.shape[0]):
        for j in range(s.shape[1]):
            de = parts[1, i, j] - parts[3, i, j]
            sj = de + lam[j] * (parts[0, i, j] - parts[2, i, j])
            s[i, j] = sj
            cmd[i, j] = parts[4, i, j] - lam[j] * de
            if layer[j]:
                x = sj / phi[j]
                x = x if x != x or x >= -1.0 else -1.0
                sw = x if x != x or x <= 1.0 else 1.0
            else:
                sw = sign(sj)
            switch[i, j] = k[j] * sw


@njit(cache=True)
def sliding_law(e: np.ndarray, de: np.ndarray, acc: np.ndarray, ddq_ref: np.ndarray,
                s1: np.ndarray, i3: np.ndarray, u_as: np.ndarray, k1: np.ndarray,
                k2: np.ndarray, lam: float, r: float, xi1: np.ndarray, xi2: np.ndarray,
                eps: np.ndarray, ddq_cmd: np.ndarray, v1: np.ndarray, v2: np.ndarray,
                v3: np.ndarray, s2: np.ndarray, ddq_switch: np.ndarray,
                floored: np.ndarray) -> None:
    """The back-stepping NFITSMC's element-wise part (:mod:`exo_gym.controllers.pftc`).

    Writes, per copy and joint (all (n, 7))::

        s2 = e + k1 |e|^lam sign(e) + k2 |de|^r sign(de)
        psi = de (1 + k1 lam |e|^(lam-1));  xi = k2 r max(|de|, eps)^(r-1)
        v1 = s1;  v2 = s2 + xi1 s1;  alpha2 = -xi2 v2 - s1 - xi1 s2
        v3 = psi + xi (acc - ddq_ref) - alpha2
        ddq_cmd = ddq_ref + (alpha2 - psi - i3 - u_as) / xi
        ddq_switch = -u_as / xi;  floored = |de| < eps

    ``ddq_switch`` is the switching term's share of ``ddq_cmd`` (M^ ddq_switch is its
    torque) and ``floored`` (bool) marks where the floor ``eps`` sets Xi.
    """
    for i in range(e.shape[0]):
        for j in range(e.shape[1]):
            ej, dej, s1j = e[i, j], de[i, j], s1[i, j]
            abs_e = abs(ej)
            s2j = (ej + k1[j] * power(abs_e, lam) * sign(ej)
                   + k2[j] * (power(abs(dej), r) * sign(dej)))
            psi = dej * (1.0 + k1[j] * lam * power(abs_e, lam - 1.0))
            xi = k2[j] * r * power(maximum(abs(dej), eps[j]), r - 1.0)
            v2j = s2j + xi1[j] * s1j
            alpha2 = -xi2[j] * v2j - s1j - xi1[j] * s2j
            s3 = psi + xi * (acc[i, j] - ddq_ref[i, j])
            ddq_cmd[i, j] = ddq_ref[i, j] + (alpha2 - psi - i3[i, j] - u_as[i, j]) / xi
            ddq_switch[i, j] = -u_as[i, j] / xi
            floored[i, j] = abs(dej) < eps[j]
            v1[i, j] = s1j
            v2[i, j] = v2j
            v3[i, j] = s3 - alpha2
            s2[i, j] = s2j


@njit(cache=True)
def advance(s1: np.ndarray, i3: np.ndarray, u_as: np.ndarray, a_hat: np.ndarray,
            v2: np.ndarray, v3: np.ndarray, s2: np.ndarray, tau_raw: np.ndarray,
            frozen: np.ndarray, dt: float, delta: np.ndarray, dead_zone: np.ndarray,
            sigma: np.ndarray, a_hat0: np.ndarray, xi3: np.ndarray, xi: np.ndarray,
            limits: np.ndarray, flags: np.ndarray, leak: np.ndarray) -> None:
    """One period of the PFTC's integral states (S1, int(xi3 v3 + v2), U_as, A^), in place.

    ``flags`` = (dead zone on, sigma leakage on, anti-windup on, integral leak on);
    ``frozen`` (n,) holds A^ (after a stance switch). Per element::

        rate = |v3| / delta  (0 where |v3| < dead_zone; - sigma (A^ - A0) with leakage)
        S1 += dt s2;  I3 += dt (xi3 v3 + v2);  U_as += dt (A^ + xi) sign(v3);  A^ += dt rate
        (each increment 0 where |tau_raw| > limits, anti-windup; S1, U_as *= leak after)
    """
    for i in range(s1.shape[0]):
        for j in range(s1.shape[1]):
            v3j = v3[i, j]
            abs_v3 = abs(v3j)
            rate = abs_v3 / delta[j]
            if flags[0] and not abs_v3 >= dead_zone[j]:
                rate = 0.0
            if flags[1]:
                rate = rate - sigma[j] * (a_hat[i, j] - a_hat0[j])
            d_s1 = dt * s2[i, j]
            d_i3 = dt * (xi3[j] * v3j + v2[i, j])
            d_uas = dt * (a_hat[i, j] + xi[j]) * sign(v3j)
            d_a = 0.0 if frozen[i] else dt * rate
            if flags[2] and abs(tau_raw[i, j]) > limits[j]:
                d_s1 = d_i3 = d_uas = d_a = 0.0
            s1[i, j] = s1[i, j] + d_s1
            i3[i, j] = i3[i, j] + d_i3
            u_as[i, j] = u_as[i, j] + d_uas
            a_hat[i, j] = a_hat[i, j] + d_a
            if flags[3]:
                s1[i, j] = s1[i, j] * leak[j]
                u_as[i, j] = u_as[i, j] * leak[j]


@njit(cache=True)
def filtered_difference(acc: np.ndarray, dq_prev: np.ndarray, has_prev: np.ndarray,
                        dq: np.ndarray, ddq_ref: np.ndarray, since: np.ndarray,
                        gamma: float, dt: float) -> None:
    """Low-passed finite-difference acceleration (rad/s^2, (n, 7)), in place.

    ``acc += gamma ((dq - dq_prev) / dt - acc)``; ``acc = ddq_ref`` on a copy's first
    sample (``has_prev`` False); held on the sample straddling a heel strike
    (``since == 1``). Then ``dq_prev = dq``.
    """
    for i in range(acc.shape[0]):
        for j in range(acc.shape[1]):
            if not has_prev[i]:
                acc[i, j] = ddq_ref[i, j]
            elif since[i] != 1:
                acc[i, j] = acc[i, j] + gamma * ((dq[i, j] - dq_prev[i, j]) / dt - acc[i, j])
            dq_prev[i, j] = dq[i, j]
        has_prev[i] = True


@njit(cache=True)
def injections(err: np.ndarray, a1: np.ndarray, a2: np.ndarray, a3: np.ndarray,
               w: np.ndarray, inj2: np.ndarray, inj3: np.ndarray) -> None:
    """The super-twisting output injections of an error (element-wise, (n, 7))::

        c = cbrt(err);  w = a1 c |c|;  inj2 = a2 sqrt|w| sign(c);  inj3 = a3 sign(c)

    Each gain has shape (1, 7) (shared) or (n, 7) (a row per copy).
    """
    for i in range(err.shape[0]):
        i1, i2, i3 = min(i, a1.shape[0] - 1), min(i, a2.shape[0] - 1), min(i, a3.shape[0] - 1)
        for j in range(err.shape[1]):
            c = np.cbrt(err[i, j])
            s = sign(c)
            wj = a1[i1, j] * c * abs(c)
            w[i, j] = wj
            inj2[i, j] = a2[i2, j] * math.sqrt(abs(wj)) * s
            inj3[i, j] = a3[i3, j] * s


@njit(cache=True)
def levant_gains(lipschitz: np.ndarray, a1: np.ndarray, a2: np.ndarray,
                 a3: np.ndarray) -> None:
    """``a1 = 2 cbrt(L)``, ``a2 = 1.5 sqrt(L)``, ``a3 = 1.1 L``, element-wise, in place
    (all (n, 7))."""
    for i in range(lipschitz.shape[0]):
        for j in range(lipschitz.shape[1]):
            x = lipschitz[i, j]
            a1[i, j] = 2.0 * np.cbrt(x)
            a2[i, j] = 1.5 * math.sqrt(x)
            a3[i, j] = 1.1 * x


@njit(cache=True)
def integrate(x1: np.ndarray, x2: np.ndarray, z: np.ndarray, f: np.ndarray,
              bz: np.ndarray, w: np.ndarray, inj2: np.ndarray, inj3: np.ndarray,
              dt: float, taylor: bool) -> None:
    """Explicit Euler (``taylor``: plus the position's second-order term) of the observer,
    in place, with ``bz`` the input map times the old z^::

        x1 += dt (x2 + w) [+ dt^2/2 (f + bz)];  x2 += dt (f + bz + inj2);  z += dt inj3
    """
    half = 0.5 * dt * dt
    for i in range(x1.shape[0]):
        for j in range(x1.shape[1]):
            fbz = f[i, j] + bz[i, j]
            x2j = x2[i, j]
            if taylor:
                x1[i, j] = x1[i, j] + dt * (x2j + w[i, j]) + half * fbz
            else:
                x1[i, j] = x1[i, j] + dt * (x2j + w[i, j])
            x2[i, j] = x2j + dt * (fbz + inj2[i, j])
            z[i, j] = z[i, j] + dt * inj3[i, j]


@njit(cache=True)
def hold_low_pass(held: np.ndarray, value: np.ndarray, blank: np.ndarray,
                  step_count: np.ndarray, gamma: float) -> None:
    """``held += g (value - held)`` on the copies not ``blank``, in place, with ``g =
    gamma`` (``g = 1`` on a copy's first step, ``step_count == 0``)."""
    for i in range(held.shape[0]):
        if not blank[i]:
            g = gamma if step_count[i] > 0 else 1.0
            for j in range(held.shape[1]):
                held[i, j] = held[i, j] + g * (value[i, j] - held[i, j])


@njit(cache=True)
def largest_ratio(residual: np.ndarray, thresholds: np.ndarray, mask: np.ndarray) -> int:
    """The index where ``mask`` holds with the largest ``|residual| / thresholds`` (the
    first of equals; a NaN ratio wins, as in ``np.argmax``)."""
    best, arg = 0.0, -1
    for j in range(residual.shape[0]):
        if mask[j]:
            ratio = abs(residual[j]) / thresholds[j]
            if arg < 0 or (best == best and (ratio != ratio or ratio > best)):
                best, arg = ratio, j
    return arg


@njit(cache=True)
def detect(residual: np.ndarray, flags: np.ndarray, det_time: np.ndarray,
           isolated: np.ndarray, crossed: np.ndarray, started: np.ndarray,
           fault: np.ndarray, t: np.ndarray, hold: np.ndarray, thresholds: np.ndarray,
           gamma: float, warmup: float, dwell: float, isolation: float) -> None:
    """One update of the threshold-and-dwell detector of every copy, in place
    (:class:`exo_gym.controllers.fdi.FaultDetector`).

    Per copy: a held copy (``hold``, after its first sample) keeps its residual and
    restarts every dwell count; otherwise the residual is low-passed (set on the first
    sample) and, from ``warmup`` on, a joint above its threshold for ``dwell`` is
    flagged. ``det_time`` (NaN before) and ``isolated`` (-1 before) record the first
    detection and the isolated joint. ``thresholds`` has shape (n, 7).
    """
    nj = residual.shape[1]
    new = np.zeros(nj, dtype=np.bool_)
    first = np.zeros(nj, dtype=np.bool_)
    for i in range(residual.shape[0]):
        if hold[i] and started[i]:
            crossed[i, :] = np.inf
            continue
        for j in range(nj):
            if started[i]:
                residual[i, j] = residual[i, j] + gamma * (fault[i, j] - residual[i, j])
            else:
                residual[i, j] = fault[i, j]
        started[i] = True
        ti = t[i]
        if ti < warmup:
            continue
        first_cross, any_new = np.inf, False
        for j in range(nj):
            above = abs(residual[i, j]) > thresholds[i, j]
            crossed[i, j] = min(crossed[i, j], ti) if above else np.inf
            new[j] = above and not flags[i, j] and ti - crossed[i, j] >= dwell - 1e-9
            if new[j]:
                any_new = True
                first_cross = min(first_cross, crossed[i, j])
        if any_new:
            if det_time[i] != det_time[i]:
                det_time[i] = ti
                if isolation == 0.0:
                    for j in range(nj):
                        first[j] = new[j] and crossed[i, j] == first_cross
                    isolated[i] = largest_ratio(residual[i], thresholds[i], first)
            for j in range(nj):
                flags[i, j] = flags[i, j] or new[j]
        if (isolated[i] < 0 and det_time[i] == det_time[i]
                and ti - det_time[i] >= isolation - 1e-9):
            isolated[i] = largest_ratio(residual[i], thresholds[i], flags[i])


@njit(cache=True)
def rls(theta: np.ndarray, p00: np.ndarray, p01: np.ndarray, p11: np.ndarray,
        dq: np.ndarray, y: np.ndarray, lam: float, p0: float) -> None:
    """One recursive-least-squares step of one copy's joints, in place.

    Per joint, written out for the symmetric 2 x 2 covariance P (entries p00, p01,
    p11) and the regressor phi = [sign(dq), dq]: K = P phi / (lam + phi' P phi);
    theta += K (y - phi' theta); P = (P - K phi' P) / lam, then scaled back so that no
    entry on the diagonal exceeds the prior's variance ``p0`` (forgetting inflates P
    along directions the motion does not excite; the fit is never less certain than
    the prior).
    """
    for j in range(dq.shape[0]):
        s, v = sign(dq[j]), dq[j]
        q0 = p00[j] * s + p01[j] * v
        q1 = p01[j] * s + p11[j] * v
        denom = lam + (s * q0 + v * q1)
        g0, g1 = q0 / denom, q1 / denom
        err = y[j] - (s * theta[j, 0] + v * theta[j, 1])
        theta[j, 0] = theta[j, 0] + g0 * err
        theta[j, 1] = theta[j, 1] + g1 * err
        n00 = (p00[j] - g0 * q0) / lam
        n01 = (p01[j] - g0 * q1) / lam
        n11 = (p11[j] - g1 * q1) / lam
        scale = maximum(1.0, maximum(n00, n11) / p0)
        p00[j], p01[j], p11[j] = n00 / scale, n01 / scale, n11 / scale


@njit(cache=True)
def friction_fit(theta: np.ndarray, p00: np.ndarray, p01: np.ndarray, p11: np.ndarray,
                 ring_dq: np.ndarray, ring_y: np.ndarray, ring_valid: np.ndarray,
                 k: np.ndarray, frozen: np.ndarray, dq: np.ndarray, z: np.ndarray,
                 valid: np.ndarray, delay: int, lam: float, p0: float) -> None:
    """Store each unfrozen copy's sample and fit the one ``delay`` samples old (in place;
    :meth:`exo_gym.controllers.friction.FrictionIdentifier.update`)."""
    for i in range(dq.shape[0]):
        if frozen[i]:
            continue
        slot = k[i] % (delay + 1)
        k[i] += 1
        if delay > 0:
            if k[i] > delay and ring_valid[slot, i]:
                rls(theta[i], p00[i], p01[i], p11[i], ring_dq[slot, i], ring_y[slot, i],
                    lam, p0)
            ring_dq[slot, i] = dq[i]
            ring_y[slot, i] = z[i]
            ring_valid[slot, i] = valid[i]
        elif valid[i]:
            rls(theta[i], p00[i], p01[i], p11[i], dq[i], z[i], lam, p0)


@njit(cache=True)
def friction_torque(theta: np.ndarray, dq: np.ndarray, out: np.ndarray) -> None:
    """``out = theta[..., 0] sign(dq) + theta[..., 1] dq`` (N m, (n, 7))."""
    for i in range(dq.shape[0]):
        for j in range(dq.shape[1]):
            out[i, j] = theta[i, j, 0] * sign(dq[i, j]) + theta[i, j, 1] * dq[i, j]
