"""Progress of a calibration fit: a line on stderr now and then, with the cost and the parameters.

A fit takes 25-190 s; ``mamr-cosim calibrate`` shows how it goes (as ``sweep`` shows its
bar): at most one line every :data:`EVERY` seconds, after the evaluation batch that ends
then, naming the pass, the evaluations so far, the best cost (scipy's: half the sum of the
squared weighted residuals) and the parameters at it.  A fit done within that time prints
no line.
"""

import math
import sys
import time

__all__ = ["EVERY", "FitProgress"]

#: seconds between two progress lines
EVERY = 2.0


class FitProgress:
    """Counts the residual evaluations of a fit and prints a progress line every ``every`` seconds.

    Parameters
    ----------
    stream : file, optional
        Where the lines go (default ``sys.stderr``).
    every : float, optional
        Seconds between lines (the first after ``every`` seconds).
    clock : callable, optional
        Seconds, monotonic (default :func:`time.monotonic`).

    Attributes
    ----------
    evaluations : int
        Residual evaluations so far, over every pass.
    best : float
        The lowest cost seen (``inf`` before any).
    """

    def __init__(self, stream=None, every=EVERY, clock=time.monotonic):
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self.clock = clock
        self.evaluations = 0
        self.best = math.inf
        self._best_values = {}
        self._next = clock() + every

    def residuals(self, problem, label):
        """``problem.residuals`` that counts and reports: the function a pass hands the optimiser.

        Parameters
        ----------
        problem : Problem
            The problem of the pass (its ``residuals``, ``values``, ``P`` and ``fit``: the
            parameters the line names).
        label : str
            The pass, as the line names it (``"pass 1"``).

        Returns
        -------
        callable
            ``z -> residuals``, the same values as ``problem.residuals``.
        """
        def fun(z):
            res = problem.residuals(z)
            self.evaluations += 1
            cost = 0.5 * float(res @ res)
            if cost < self.best:
                self.best = cost
                values = problem.values(z[:problem.P])
                self._best_values = {n: values[n] for n in problem.fit if n in values}
            now = self.clock()
            if now >= self._next:
                self._next = now + self.every
                self.report(label)
            return res

        return fun

    def report(self, label):
        """Print the line: pass, evaluations, best cost, its parameters.

        Parameters
        ----------
        label : str
        """
        values = ", ".join(f"{n}={v:.6g}" if isinstance(v, (int, float)) else f"{n}={v}"
                           for n, v in self._best_values.items())
        print(f"calibrate: {label}, {self.evaluations} evaluations, cost {self.best:.6g}: {values}",
              file=self.stream, flush=True)
