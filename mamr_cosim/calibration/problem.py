"""The least-squares problem of a calibration: fit variables, bounds, residuals and their sparsity."""

import math

from ..model import ParameterError, PlantParams
from ..model.params import FRICTION_PAIRS as PLANT_FRICTION_PAIRS
from ..model.params import PLANT, UNSET
from .parameters import observed, plant_values
from .replay import pose_rms, simulate_segment, wrap
from .shooting import cut_segments, initial_state

#: (kinetic, static) friction coefficients the plant requires in that order: common, Brake 1, Brake 2
FRICTION_PAIRS = tuple((k.name, s.name) for k, s in PLANT_FRICTION_PAIRS)


class Problem:
    """The least-squares problem over (scaled parameters, segment states).

    The variables are the fitted parameters, each over its starting value's magnitude
    (``scale``), then five per segment: its initial (x, y, theta, u, omega).  The
    residuals are three per sample (x, y, heading), weighted by 1/sigma of the run.

    Parameters
    ----------
    runs : sequence of LoggedRun
    fit : sequence of str
        The plant parameters to fit.
    base : dict
        Every plant parameter's value: the fixed ones, and the fitted ones' starts.
    segment : float
        Length of a multiple-shooting segment [s].
    excess : bool, optional
        A fitted static friction coefficient is the variable mu_s - mu_k, bounded at 0,
        instead of mu_s itself.
    """

    def __init__(self, runs, fit, base, segment, excess=False):
        self.runs = runs
        self.fit = list(fit)
        self.base = dict(base)
        self.segs = []
        for i, r in enumerate(runs):
            self.segs.extend(cut_segments(r, i, segment))
        self.P = len(self.fit)
        self.pairs = [pair for pair in FRICTION_PAIRS if pair[1] in self.fit]
        # with ``excess`` a fitted static coefficient is the fit variable mu_s - mu_k, bounded at
        # 0 (calibrate() refits so when the fit ended below mu_k, on the flat side of values())
        self.excess = {s_name: k_name for k_name, s_name in self.pairs} if excess else {}
        x0 = [self.base[n] for n in self.fit]
        self.scale = [abs(v) if v != 0.0 else 1.0 for v in x0]
        x0 = [v - self._kinetic(self.base, n) if n in self.excess else v
              for n, v in zip(self.fit, x0, strict=True)]
        self.z0_params = [v / s for v, s in zip(x0, self.scale, strict=True)]
        self.states0 = [initial_state(runs[s.run], s) for s in self.segs]
        # residual layout: per segment, its samples, 3 rows each
        self.row0 = []
        n = 0
        for s in self.segs:
            self.row0.append(n)
            n += 3 * (s.c - s.a)
        self.n_res = n
        self.w_pos = [1e3] * len(runs)           # 1 / sigma: 1 mm and 10 mrad to begin with
        self.w_head = [1e2] * len(runs)

    def z0(self):
        """The starting variables: the scaled parameters, then the segments' estimated states."""
        import numpy as np

        return np.concatenate([np.array(self.z0_params, dtype=float),
                               np.array(self.states0, dtype=float).ravel()])

    def values(self, zp):
        """The plant parameters for the scaled fit variables ``zp``, projected onto mu_s >= mu_k.

        A static coefficient the optimiser moves below its kinetic one is raised to it (the
        wheel then sticks and slips at the same force, a valid plant), so the cost is flat
        there instead of a wall the trust region cannot see past.

        Parameters
        ----------
        zp : sequence of float
            The first ``P`` variables.

        Returns
        -------
        dict
        """
        values = self.raw_values(zp)
        for (_, s_name), short in zip(self.pairs, self.shortfalls(values), strict=True):
            if short > 0.0:
                values[s_name] += short
        return values

    def raw_values(self, zp):
        """The plant parameters for the scaled fit variables ``zp``, not projected.

        Parameters
        ----------
        zp : sequence of float
            The first ``P`` variables.

        Returns
        -------
        dict
        """
        values = dict(self.base)
        for n, v, s in zip(self.fit, zp, self.scale, strict=True):
            values[n] = float(v) * s
        for s_name in self.excess:
            values[s_name] += self._kinetic(values, s_name)
        return values

    def _kinetic(self, values, s_name):
        """The kinetic coefficient a static one pairs with (a per-wheel one unset: the common one)."""
        k_name = self.excess[s_name]
        return values[k_name] if values[k_name] != UNSET else values[PLANT.mu_k.name]

    def value_jacobian(self):
        """d(fitted parameter values) / d(scaled fit variables), P x P.

        The scale on the diagonal; a static coefficient also moves with its kinetic one
        when that is fitted (it is the kinetic one plus the fitted excess).
        """
        import numpy as np

        T = np.diag(np.array(self.scale, dtype=float))
        for s_name, k_name in self.excess.items():
            k = k_name if k_name in self.fit else PLANT.mu_k.name if self.base[k_name] == UNSET else None
            if k in self.fit:
                T[self.fit.index(s_name), self.fit.index(k)] = self.scale[self.fit.index(k)]
        return T

    def shortfalls(self, values):
        """Per fitted static coefficient, how far it lies below its kinetic one (0 when not).

        Parameters
        ----------
        values : dict
            Plant parameter values (:meth:`raw_values`).

        Returns
        -------
        list of float
        """
        out = []
        for k_name, s_name in self.pairs:
            mu_k = values[k_name] if values[k_name] != UNSET else values[PLANT.mu_k.name]
            out.append(max(0.0, mu_k - values[s_name]) if values[s_name] != UNSET else 0.0)
        return out

    def params(self, zp):
        """The plant for the scaled fit variables ``zp`` (see :meth:`values`).

        Parameters
        ----------
        zp : sequence of float

        Returns
        -------
        PlantParams
        """
        return PlantParams(**plant_values(self.values(zp)))

    def bounds(self):
        """Lower/upper bounds: a parameter whose model refuses negative values stays >= 0, and so
        does a static coefficient's excess over its kinetic one."""
        import numpy as np

        lo = np.full(self.P + 5 * len(self.segs), -np.inf)
        hi = np.full_like(lo, np.inf)
        for j, n in enumerate(self.fit):
            try:
                PlantParams(**plant_values({**self.base, n: -1e-9 * self.scale[j]}))
                negative_ok = n not in self.excess      # (an excess over mu_k is >= 0)
            except ParameterError:
                negative_ok = False
            if not negative_ok:
                lo[j] = 0.0
        return lo, hi

    def simulate(self, z):
        """Per segment, the simulated poses (as the sensor reports them); None for an invalid plant.

        Parameters
        ----------
        z : sequence of float
            All variables.

        Returns
        -------
        list of list of tuple, or None
        """
        try:
            values = self.values(z[:self.P])
            params = PlantParams(**plant_values(values))
        except ParameterError:
            return None
        out = []
        P = self.P
        hidden = None
        for j, s in enumerate(self.segs):
            st = z[P + 5 * j:P + 5 * j + 5]
            if s.a == 0:
                hidden = None          # a run starts at rest
            try:
                sim, hidden = simulate_segment(self.runs[s.run], params, st, s.a, s.c, hidden, carry=True)
            except (ArithmeticError, ValueError):
                return None
            out.append(observed(sim, values))
        return out

    def residuals(self, z):
        """Weighted pose errors, three per sample; 1e6 everywhere for an invalid plant.

        Parameters
        ----------
        z : sequence of float
            All variables.

        Returns
        -------
        numpy.ndarray
        """
        import numpy as np

        sims = self.simulate(z)
        if sims is None:
            return np.full(self.n_res, 1e6)
        res = np.empty(self.n_res)
        for j, s in enumerate(self.segs):
            run = self.runs[s.run]
            wp, wh = self.w_pos[s.run], self.w_head[s.run]
            r0 = self.row0[j]
            for k, (xs, ys, ths) in enumerate(sims[j]):
                xm, ym, thm = run.pose[s.a + k]
                i = r0 + 3 * k
                res[i] = (xs - xm) * wp
                res[i + 1] = (ys - ym) * wp
                res[i + 2] = wrap(ths - thm) * wh
        return res

    def sparsity(self):
        """The Jacobian's pattern: every residual on the parameters, a segment's on its own state."""
        from scipy.sparse import lil_matrix

        J = lil_matrix((self.n_res, self.P + 5 * len(self.segs)), dtype=int)
        J[:, :self.P] = 1
        for j, s in enumerate(self.segs):
            r0 = self.row0[j]
            J[r0:r0 + 3 * (s.c - s.a), self.P + 5 * j:self.P + 5 * j + 5] = 1
        return J

    def per_run_rms(self, z):
        """Per run (position RMS [m], heading RMS [rad]) of the segment-wise simulation.

        Parameters
        ----------
        z : sequence of float
            All variables.

        Returns
        -------
        tuple
            ``(rms, sims)``: a (position, heading) pair per run, and :meth:`simulate`'s poses.
        """
        sims = self.simulate(z)
        out = []
        for i, run in enumerate(self.runs):
            sim = [None] * len(run.pose)
            for j, s in enumerate(self.segs):
                if s.run == i:
                    sim[s.a:s.c] = sims[j]
            out.append(pose_rms(run, sim))
        return out, sims

    def set_weights(self, z):
        """1/sigma per run from the residuals at ``z`` (the noise the fit left).

        Parameters
        ----------
        z : sequence of float
            All variables.
        """
        sims = self.simulate(z)
        for i, run in enumerate(self.runs):
            ep, eh, n = 0.0, 0.0, 0
            for j, s in enumerate(self.segs):
                if s.run != i:
                    continue
                for k, (xs, ys, ths) in enumerate(sims[j]):
                    xm, ym, thm = run.pose[s.a + k]
                    ep += (xs - xm) ** 2 + (ys - ym) ** 2
                    eh += wrap(ths - thm) ** 2
                    n += 1
            self.w_pos[i] = 1.0 / max(math.sqrt(ep / (2 * n)), 1e-9)
            self.w_head[i] = 1.0 / max(math.sqrt(eh / n), 1e-9)
