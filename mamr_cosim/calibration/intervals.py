"""The fitted parameters' covariance and 95 % intervals, with the segment states eliminated.

cov = s^2 (J^T J)^-1 for the parameters, the segment variables eliminated (Schur
complement), s^2 the residual variance; widened where a sandwich estimate (residuals
correlated within a segment) or a profile of the cost (the stick/slip staircase) says
more; half width = the two-sided 95 % quantile of Student's t at the residual degrees of
freedom times the standard deviation.
"""

import math
from dataclasses import dataclass

#: the quantile of Student's t a 95 % two-sided interval takes
QUANTILE = 0.975
#: distances (in conditional standard deviations) at which the interval check probes the cost
PROFILE_STEPS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 12.0, 16.0)


def t_quantile(dof):
    """Student's t quantile of a two-sided 95 % interval: the half width over the standard deviation.

    Parameters
    ----------
    dof : int
        Residual degrees of freedom.

    Returns
    -------
    float
        ``t.ppf(0.975, dof)``: 12.71 for 1, 1.96 for many.
    """
    from scipy.stats import t as student_t

    return float(student_t.ppf(QUANTILE, dof))


@dataclass
class Covariance:
    """The scaled parameters' covariance with the segment states eliminated.

    Attributes
    ----------
    cov : numpy.ndarray
        P x P covariance of the scaled fit variables (inf where M is singular).
    s2 : float
        Residual variance.
    dof : int
        Its degrees of freedom.
    M : numpy.ndarray
        The reduced normal matrix.
    bases : list of numpy.ndarray
        Per segment, an orthonormal basis of the range of its state columns.
    correlation : numpy.ndarray or None
        When a combination of the parameters has no effect: the correlations of the
        pseudo-inverse (which parameters go together); else None.
    """

    cov: object
    s2: float
    dof: int
    M: object
    bases: list
    correlation: object = None


def covariance(problem, J, fun):
    """Covariance of the scaled parameters with the segment states eliminated.

    Two estimates, the wider one per parameter: s^2 M^-1 (residuals independent), and
    the sandwich M^-1 (sum_j g_j g_j^T) M^-1 G / (G - P) with g_j the score of segment j
    (residuals correlated within a segment, independent between segments: a real-time
    run's timing jitter, a slip, shift many poses of one segment together).

    Parameters
    ----------
    problem : Problem
    J : array or sparse matrix
        The residuals' Jacobian at the optimum.
    fun : array
        The residuals there.

    Returns
    -------
    Covariance
    """
    import numpy as np

    J = J.toarray() if hasattr(J, "toarray") else np.asarray(J)
    fun = np.asarray(fun, dtype=float)
    P = problem.P
    M = np.zeros((P, P))
    B = np.zeros((P, P))
    rank_s = 0
    bases = []
    for j, s in enumerate(problem.segs):
        r0 = problem.row0[j]
        rows = slice(r0, r0 + 3 * (s.c - s.a))
        Jp = J[rows, :P]
        Js = J[rows, P + 5 * j:P + 5 * j + 5]
        U, sv, _ = np.linalg.svd(Js, full_matrices=False)
        keep = sv > (sv[0] * 1e-9 if sv.size and sv[0] > 0 else np.inf)
        Q = U[:, keep]
        rank_s += int(keep.sum())
        bases.append(Q)
        R = Jp - Q @ (Q.T @ Jp)
        M += R.T @ R
        g = R.T @ fun[rows]
        B += np.outer(g, g)
    dof = max(1, problem.n_res - P - rank_s)
    s2 = float(fun @ fun) / dof
    G = len(problem.segs)
    d = np.sqrt(np.diag(M))
    cov = np.full((P, P), np.inf)
    correlation = None
    if np.all(d > 0):
        C = M / np.outer(d, d)
        if np.linalg.cond(C) < 1e12:
            Mi = np.linalg.inv(C) / np.outer(d, d)
            cov = s2 * Mi
            if G > P:
                robust = Mi @ B @ Mi * (G / (G - P))
                # widen each parameter to the larger variance, keeping the correlations of s^2 M^-1
                f = np.sqrt(np.maximum(1.0, np.diag(robust) / np.diag(cov)))
                cov = cov * np.outer(f, f)
        else:
            # a combination of the parameters has no effect (mu_k g, say): no interval, but the
            # correlations of the pseudo-inverse still name the parameters that go together
            Ci = np.linalg.pinv(C, rcond=1e-10)
            di = np.sqrt(np.abs(np.diag(Ci)))
            di[di == 0] = 1.0
            correlation = Ci / np.outer(di, di)
    return Covariance(cov, s2, dof, M, bases, correlation)


def reduced_cost(problem, z, bases):
    """Sum of squares left once the segment states take their linearised best values.

    Parameters
    ----------
    problem : Problem
    z : sequence of float
        All variables.
    bases : list of numpy.ndarray
        From :func:`covariance`.

    Returns
    -------
    float
    """
    r = problem.residuals(z)
    total = 0.0
    for j, s in enumerate(problem.segs):
        r0 = problem.row0[j]
        rs = r[r0:r0 + 3 * (s.c - s.a)]
        Q = bases[j]
        e = rs - Q @ (Q.T @ rs)
        total += float(e @ e)
    return total


def nonsmooth_factors(problem, z, s2, M, bases, q):
    """Per parameter, how much wider the interval must be than the Jacobian says.

    The stick/slip events make the poses a staircase in some parameters (mu_s moves the
    moment a wheel breaks loose by whole substeps), on which the finite-difference
    Jacobian can claim more than the data hold: flat steps the data cannot resolve, and
    jumps.  Each parameter is moved alone (the others fixed, the segment states at their
    linearised best) each way until the reduced sum of squares has risen by q^2 s2, the
    95 % level; that distance (interpolated), over the Jacobian's conditional half width
    q sqrt(s2 / M_ii), is the factor (at least 1).  On a smooth cost it is 1.

    Parameters
    ----------
    problem : Problem
    z : sequence of float
        The optimum.
    s2 : float
        Residual variance.
    M : numpy.ndarray
        Reduced normal matrix.
    bases : list of numpy.ndarray
        From :func:`covariance`.
    q : float
        The t quantile of the interval (:func:`t_quantile`).

    Returns
    -------
    list of float
    """
    import numpy as np

    q0 = reduced_cost(problem, z, bases)
    target = q * q
    factors = []
    for i in range(problem.P):
        sig_c = math.sqrt(s2 / M[i, i]) if M[i, i] > 0 else math.inf
        if not math.isfinite(sig_c):
            factors.append(1.0)
            continue
        widest = 0.0
        for side in (1.0, -1.0):
            k_prev, r_prev, width = 0.0, 0.0, None
            for k in PROFILE_STEPS:
                zz = np.array(z, dtype=float)
                zz[i] += side * k * sig_c
                rise = (reduced_cost(problem, zz, bases) - q0) / s2
                if rise >= target:
                    frac = (target - r_prev) / (rise - r_prev) if rise > r_prev else 1.0
                    width = k_prev + (k - k_prev) * min(1.0, max(0.0, frac))
                    break
                k_prev, r_prev = k, max(rise, r_prev)
            widest = max(widest, PROFILE_STEPS[-1] if width is None else width)
        factors.append(max(1.0, widest / q))
    return factors


@dataclass
class Intervals:
    """The fitted parameter values' uncertainty.

    Attributes
    ----------
    cov : numpy.ndarray
        P x P covariance of the parameter values (inf where not determined).
    std : list of float
        Standard deviation per parameter.
    half_width : list of float
        95 % half width per parameter: ``quantile * std``.
    quantile : float
        :func:`t_quantile` of ``dof``.
    dof : int
        Residual degrees of freedom.
    determined : list of bool
        Per parameter, whether it moves the poses at all (its diagonal of M positive).
    correlation : numpy.ndarray or None
        Set when only a combination of the parameters is determined (the pseudo-inverse's
        correlations of the values); else None.
    """

    cov: object
    std: list
    half_width: list
    quantile: float
    dof: int
    determined: list
    correlation: object = None


def parameter_intervals(problem, J, fun, z):
    """Covariance and 95 % intervals of the parameter values at the optimum ``z``.

    Parameters
    ----------
    problem : Problem
    J : array or sparse matrix
        The residuals' Jacobian at ``z``.
    fun : array
        The residuals at ``z``.
    z : sequence of float
        The optimum.

    Returns
    -------
    Intervals
    """
    import numpy as np

    c = covariance(problem, J, fun)
    cov = c.cov
    q = t_quantile(c.dof)
    if np.all(np.isfinite(cov)):
        f = np.array(nonsmooth_factors(problem, z, c.s2, c.M, c.bases, q))
        cov = cov * np.outer(f, f)
    T = problem.value_jacobian()      # the variables' covariance as the parameters'
    if np.all(np.isfinite(cov)):
        cov = T @ cov @ T.T
    stds = [float(s) for s in np.sqrt(np.diag(cov))]
    correlation = None if c.correlation is None else T @ c.correlation @ T.T
    return Intervals(cov, stds, [q * s for s in stds], q, c.dof, [bool(mii > 0) for mii in np.diag(c.M)],
                     correlation)


def correlation_matrix(intervals):
    """The correlations of the fitted parameters as nested lists.

    Parameters
    ----------
    intervals : Intervals

    Returns
    -------
    list of list of float
    """
    import numpy as np

    X = intervals.cov if intervals.correlation is None else intervals.correlation
    return (X / np.outer(np.sqrt(np.diag(X)), np.sqrt(np.diag(X)))).tolist()
