"""The fit: :func:`calibrate` moves the named plant parameters until the replayed poses match the measured.

The fit uses *multiple shooting* (:mod:`.shooting`): each run is cut into segments, every
segment starts from its own state, a free variable of the fit.  A first pass on short
segments finds the basin; passes on the segments asked for follow, the first with
nominal weights, the next weighted by the noise the first left, restarted while the cost
still falls; a static friction coefficient that ended below its kinetic one is refitted
as its excess over it.  The intervals come from :mod:`.intervals`.
"""

import math
import time
from dataclasses import fields

from ..errors import ConfigError
from ..model import PlantParams
from ..model.params import UNSET
from .intervals import correlation_matrix, parameter_intervals
from .parameters import SENSOR_OFFSET, default_values, fittable_names, make_params, observed
from .problem import Problem
from .replay import pose_rms, simulate_free
from .result import CalibrationResult, FittedParameter, RunFit
from .shooting import SEGMENT

#: correlation above which two fitted parameters are reported as not told apart
CORRELATION_WARN = 0.95
#: most passes of the optimiser (one to estimate the noise, then restarts while the cost falls)
MAX_PASSES = 6
#: segment length of the first, continuation pass [s]
SHORT_SEGMENT = 0.3


def check_converged(res, nfev):
    """A one-line error when a least-squares run did not converge.

    Parameters
    ----------
    res : scipy.optimize.OptimizeResult
        Of :func:`scipy.optimize.least_squares`.
    nfev : int
        Evaluations so far (for the message).

    Raises
    ------
    ConfigError
        When its status says it stopped without converging, or its variables are not finite.
    """
    import numpy as np

    if res.status <= 0 or not np.all(np.isfinite(res.x)):
        raise ConfigError(f"the fit did not converge ({res.message.rstrip('.')}, {nfev} evaluations); "
                          "fit fewer parameters, start nearer (--params), or record a run that excites them")


def _check_request(runs, fit, segment):
    """The parameter names to fit, stripped; ConfigError for what cannot be fitted."""
    if not runs:
        raise ConfigError("calibration needs at least one logged run")
    fit = [f.strip() for f in fit if f.strip()]
    known = fittable_names()
    if not fit:
        raise ConfigError("--fit names no parameter")
    for n in fit:
        if n not in known:
            raise ConfigError(f"cannot fit '{n}': not a plant parameter; known: {', '.join(known)}")
        if isinstance(default_values()[n], str):
            raise ConfigError(f"cannot fit '{n}': it is not a number")
    if len(set(fit)) != len(fit):
        raise ConfigError(f"--fit names a parameter twice: {','.join(fit)}")
    if not (isinstance(segment, (int, float)) and math.isfinite(segment) and segment > 0):
        raise ConfigError(f"segment length must be a positive number of seconds (got {segment!r})")
    return fit


def _start_values(runs, fit, params):
    """(every parameter's starting value, the fixed ones not at their defaults)."""
    base = default_values()
    base.update(runs[0].params)
    base.update(params or {})
    make_params(base)
    fixed = {k: v for k, v in base.items() if k not in fit and v != default_values()[k]}
    for n in fit:
        # a per-wheel value left to its common one (mu_k_1 unset: mu_k) starts from that value
        common = n.rsplit("_", 1)[0]
        if base[n] == UNSET and common in base and common != n:
            base[n] = base[common]
    return base, fixed


def _steps(problem, size, diff_step):
    """Finite-difference steps: ``diff_step`` on the scaled parameters, 1e-3 on the segment states."""
    import numpy as np

    steps = np.full(size, 1e-3)
    steps[:problem.P] = diff_step
    return steps


def _solve(problem, z, bounds, steps, max_nfev, sparsity=None, progress=None, label=""):
    """One trust-region least-squares run of ``problem`` from ``z`` (reported to ``progress``)."""
    from scipy.optimize import least_squares

    if sparsity is None:
        sparsity = problem.sparsity()
    fun = progress.residuals(problem, label) if progress is not None else problem.residuals
    return least_squares(fun, z, jac_sparsity=sparsity, bounds=bounds, x_scale="jac",
                         diff_step=steps, max_nfev=max_nfev, method="trf")


def _continuation(runs, fit, base, max_nfev, diff_step, progress=None):
    """Short segments first (each a nearly linear problem, so the trust region finds the basin).

    Returns the starting values with the fitted ones moved to what this pass found (kept
    when it did not converge), and its evaluations.
    """
    import numpy as np

    short = Problem(runs, fit, base, SHORT_SEGMENT)
    zs = short.z0()
    lo, hi = short.bounds()
    res = _solve(short, np.clip(zs, lo, hi), (lo, hi), _steps(short, zs.size, diff_step), max_nfev,
                 progress=progress, label="short segments")
    if res.status > 0 and np.all(np.isfinite(res.x)):
        found = short.raw_values(res.x[:short.P])
        base = {**base, **{n: found[n] for n in fit}}
    return base, res.nfev


def _passes(prob, max_nfev, diff_step, nfev, progress=None):
    """Pass 1 with nominal weights; then weighted by the noise pass 1 left, restarted while the cost falls.

    The stick/slip events make the cost a fine staircase in some parameters, on which one
    trust-region run can stop early.  Returns the last result and the evaluations so far.
    """
    import numpy as np

    lo, hi = prob.bounds()
    z = np.clip(prob.z0(), lo, hi)
    sparsity = prob.sparsity()
    steps = _steps(prob, z.size, diff_step)
    prev_cost = math.inf
    for npass in range(MAX_PASSES):
        res = _solve(prob, z, (lo, hi), steps, max_nfev, sparsity, progress, f"pass {npass + 1}")
        nfev += res.nfev
        check_converged(res, nfev)
        z = res.x
        if npass == 0:
            prob.set_weights(z)
            continue
        if prev_cost - res.cost < 0.5:       # half a unit of chi^2: no longer worth another pass
            break
        prev_cost = res.cost
    return res, nfev


def _refit_on_edge(prob, z, segment, max_nfev, diff_step, nfev, progress=None):
    """Refit with each static coefficient as its excess over the kinetic one, bounded at 0.

    For a fit that ended with a static coefficient below its kinetic one, where
    :meth:`Problem.values` makes the cost flat in it (its Jacobian column zero: a robot with
    mu_s = mu_k, or a noisy real-time run, "did not determine mu_s"); the segment states and
    the weights are kept.  Returns the new problem, its result and the evaluations so far.
    """
    import numpy as np

    edge = Problem(prob.runs, prob.fit, {**prob.base, **prob.values(z[:prob.P])}, segment, excess=True)
    edge.w_pos, edge.w_head = prob.w_pos, prob.w_head
    lo, hi = edge.bounds()
    z = np.clip(np.concatenate([np.array(edge.z0_params, dtype=float), z[prob.P:]]), lo, hi)
    res = _solve(edge, z, (lo, hi), _steps(edge, z.size, diff_step), max_nfev, progress=progress,
                 label="static excess refit")
    nfev += res.nfev
    check_converged(res, nfev)
    return edge, res, nfev


def _warnings(prob, fitted, corr, combination_only, z):
    """What the report warns about: parameters told apart only together, correlated, or on a bound."""
    fit = prob.fit
    warnings = []
    if combination_only:
        warnings.append("the runs determine only a combination of the fitted parameters: no intervals")
    for i in range(len(fit)):
        for j in range(i + 1, len(fit)):
            if abs(corr[i][j]) > CORRELATION_WARN:
                warnings.append(f"{fit[i]} and {fit[j]} are correlated {corr[i][j]:+.3f}: these runs cannot "
                                "tell them apart (fix one with --params, or add runs that excite them apart)")
    lo = prob.bounds()[0]
    for p in fitted:
        j = fit.index(p.name)
        if lo[j] == 0.0 and z[j] <= 1e-9:
            edge = f"{prob.excess[p.name]} (static = kinetic)" if p.name in prob.excess else "0"
            warnings.append(f"{p.name} ended on its bound {edge}; its interval is not meaningful")
    return warnings


def _run_fits(prob, z, start, before):
    """Per run its :class:`RunFit` and the traces the figure draws.

    ``before`` is ``(rms, sims)`` of the starting values' segment-wise simulation.
    """
    rms_before, sims_before = before
    rms_after, sims_after = prob.per_run_rms(z)
    best = prob.params(z[:prob.P])
    run_fits, traces = [], []
    for i, run in enumerate(prob.runs):
        free_before = simulate_free(run, start)
        free_after = observed(simulate_free(run, best), prob.values(z[:prob.P]))
        nseg = sum(1 for s in prob.segs if s.run == i)
        run_fits.append(RunFit(run.name, run.source, len(run.pose), nseg, rms_before[i][0], rms_before[i][1],
                               rms_after[i][0], rms_after[i][1], pose_rms(run, free_before)[0],
                               pose_rms(run, free_after)[0], 1.0 / prob.w_pos[i], 1.0 / prob.w_head[i]))
        seg_before = [None] * len(run.pose)
        seg_after = [None] * len(run.pose)
        bounds_t = []
        for j, s in enumerate(prob.segs):
            if s.run == i:
                seg_before[s.a:s.c] = sims_before[j]
                seg_after[s.a:s.c] = sims_after[j]
                bounds_t.append(run.sample_times[s.a])
        traces.append({"name": run.name, "t": run.sample_times, "measured": run.pose,
                       "before": seg_before, "after": seg_after, "free_before": free_before,
                       "free_after": free_after, "segment_starts": bounds_t})
    return run_fits, traces, best


def calibrate(runs, fit, params=None, segment=SEGMENT, max_nfev=None, diff_step=1e-2, progress=None):
    """Fit the plant parameters named in ``fit`` to ``runs``.

    Parameters
    ----------
    runs : sequence of LoggedRun
        From :func:`~mamr_cosim.calibration.load_run`.
    fit : sequence of str
        Names of :class:`~mamr_cosim.model.PlantParams` fields to fit.
    params : dict, optional
        Values of the other parameters, and the starting values of the fitted ones
        (default: the model's defaults, then the first run's system.json values).
    segment : float, optional
        Length of a multiple-shooting segment [s].
    max_nfev : int, optional
        Most evaluations of the residuals per pass (default 100 per variable, scipy's).
    diff_step : float, optional
        Relative step of the finite-difference Jacobian (parameters are scaled to 1).
    progress : FitProgress, optional
        Reports the fit as it goes (:class:`~mamr_cosim.calibration.progress.FitProgress`);
        default: silent.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ConfigError
        For an unknown parameter name, starting values the model refuses, data that do
        not determine a parameter, or a fit that does not converge.
    """
    import numpy as np

    wall = time.perf_counter()
    runs = list(runs)
    fit = _check_request(runs, fit, segment)
    base, fixed = _start_values(runs, fit, params)
    start_values = dict(base)
    before = Problem(runs, fit, start_values, segment)
    lo_b, hi_b = before.bounds()
    before_sims = before.per_run_rms(np.clip(before.z0(), lo_b, hi_b))
    nfev = 0
    if segment > 2 * SHORT_SEGMENT:
        # continuation: then the segments asked for from the parameters found
        base, nfev = _continuation(runs, fit, base, max_nfev, diff_step, progress)
    prob = Problem(runs, fit, base, segment)
    res, nfev = _passes(prob, max_nfev, diff_step, nfev, progress)
    if any(prob.shortfalls(prob.raw_values(res.x[:prob.P]))):
        prob, res, nfev = _refit_on_edge(prob, res.x, segment, max_nfev, diff_step, nfev, progress)
    z = res.x
    iv = parameter_intervals(prob, res.jac, res.fun, z)
    projected = prob.values(z[:prob.P])
    bad = [n for n, ok in zip(fit, iv.determined, strict=True) if not ok]
    if bad:
        raise ConfigError(f"the runs do not determine {', '.join(bad)} (no effect on the poses); drop it "
                          "from --fit or record a run that excites it (the identify schedule)")
    fitted = [FittedParameter(n, float(projected[n]), start_values[n], s, h)
              for n, s, h in zip(fit, iv.std, iv.half_width, strict=True)]
    corr = correlation_matrix(iv)
    warnings = _warnings(prob, fitted, corr, iv.correlation is not None, z)
    run_fits, traces, best = _run_fits(prob, z, make_params(start_values), before_sims)
    all_values = {f.name: getattr(best, f.name) for f in fields(PlantParams)}
    all_values.update({n: float(projected[n]) for n in SENSOR_OFFSET if n in fit})
    return CalibrationResult(fitted, run_fits, corr, warnings, all_values, fixed, nfev,
                             time.perf_counter() - wall, res.message, traces, iv.dof)
