"""Gauss-Newton covariance of fitted parameters, and identifiability."""

import dataclasses

import jax.numpy as jnp
import numpy as np

from .problem import Problem, jacobian, residuals


@dataclasses.dataclass
class Uncertainty:
    """Gauss-Newton covariance of the fitted physical parameters, and identifiability."""

    names: tuple
    values: np.ndarray
    se: np.ndarray
    """Standard errors (NaN for a parameter the data do not determine)."""
    corr: np.ndarray
    sigma2: float
    """Residual variance factor: sum(r^2) / (N - P), or 1 with known noise."""
    singular_values: np.ndarray
    """Singular values of the Jacobian in relative units d r / d log p."""
    identifiable: np.ndarray
    reasons: list


def uncertainty(
    problem: Problem,
    theta,
    *,
    known_noise: bool = False,
    rel_se_max: float = 0.5,
    rel_sv_min: float = 1e-7,
    corr_max: float = 0.9999,
    jac=None,
    res=None,
) -> Uncertainty:
    """Standard errors, correlation and identifiability at theta.

    cov(theta) = sigma2 (J^T J)^+ with J = d residuals / d theta (forward mode), mapped
    to physical units by the delta method, cov(p) = G cov(theta) G^T, G = dp/dtheta.
    A parameter is flagged 'not identifiable' when the Jacobian's relative singular
    values (columns scaled by |p|) have a direction below `rel_sv_min` that involves
    it (no sensitivity: the data cannot move the loss), when its relative standard
    error exceeds `rel_se_max`, or when it is correlated beyond `corr_max` with another.
    `jac`, `res`: the Jacobian and residuals at theta, when the caller has them already.
    """
    theta = jnp.asarray(theta)
    J = np.asarray(jacobian(problem, theta) if jac is None else jac)
    r = np.asarray(residuals(problem, theta) if res is None else res)
    G = problem.param.physical_jacobian(theta)
    p = problem.param.physical_many(theta[None])[0]
    names = problem.param.names
    P, N = len(names), problem.n_residuals
    sigma2 = 1.0 if known_noise else float(np.sum(r * r) / max(N - P, 1))
    # A parameter on a face of the feasible box (unit coordinate 0 or 1) has d p / d theta = 0 there:
    # the data may well determine it, but the fit was stopped by the bound, so no standard error.
    unit = problem.param.unit(np.asarray(theta))
    at_bound = np.minimum(unit, 1 - unit) < 1e-9
    reasons: list[list[str]] = [[] for _ in names]
    for k in np.flatnonzero(at_bound):
        lo, hi = problem.param.box[names[k]]
        reasons[k].append(f"at a bound of the feasible set ({names[k]} = {p[k]:.6g}; box [{lo:.6g}, {hi:.6g}])")
    # sensitivities per relative change of each physical parameter: J_p = J G^-1, scaled by p
    Jp = J @ np.linalg.pinv(G)
    sc = problem.param.scale(p)  # |p|, or a tenth of the box's width for a linear parameter near 0
    Js = Jp * sc[None, :]
    u, s, vt = np.linalg.svd(Js, full_matrices=False)
    smax = s[0] if s.size and s[0] > 0 else 1.0
    weak = s < rel_sv_min * smax
    if not np.any(s > 0):
        for k in range(P):
            reasons[k].append("the data do not depend on any fitted parameter")
    for i in np.flatnonzero(weak):
        for k in np.flatnonzero(np.abs(vt[i]) > 0.3):
            reasons[k].append(
                f"no sensitivity (relative singular value {s[i] / smax:.1e}"
                + (
                    ", only a combination with "
                    + ", ".join(names[j] for j in np.flatnonzero(np.abs(vt[i]) > 0.3) if j != k)
                    if np.sum(np.abs(vt[i]) > 0.3) > 1
                    else ""
                )
                + ")"
            )
    # covariance in the relative coordinates, pseudo-inverse over the determined directions
    keep = ~weak
    inv = (vt[keep].T / s[keep] ** 2) @ vt[keep]
    cov_rel = sigma2 * inv
    cov = cov_rel * np.outer(sc, sc)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = cov / np.outer(d, d)
    for k in range(P):
        if reasons[k]:
            continue
        rel = se[k] / sc[k]
        if rel > rel_se_max:
            reasons[k].append(f"relative standard error {rel:.2g} > {rel_se_max:g}")
        others = [j for j in range(P) if j != k and abs(corr[k, j]) > corr_max]
        if others:
            reasons[k].append("correlated with " + ", ".join(f"{names[j]} (r = {corr[k, j]:+.5f})" for j in others))
    identifiable = np.array([not rs for rs in reasons])
    se = np.where(
        [any(x.startswith(("no sensitivity", "the data do not", "at a bound")) for x in rs) for rs in reasons],
        np.nan,
        se,
    )
    return Uncertainty(names, p, se, corr, sigma2, s / smax, identifiable, ["; ".join(rs) for rs in reasons])
