"""Figure of a calibration: measured and simulated paths, residuals before and after the fit."""

import math
from pathlib import Path

from ..plots import PAPER_STYLE


def _xy(poses):
    return [p[0] for p in poses], [p[1] for p in poses]


def _errors(measured, sim):
    pos, head = [], []
    for m, s in zip(measured, sim, strict=False):
        pos.append(1e3 * math.hypot(s[0] - m[0], s[1] - m[1]))
        head.append(math.degrees((s[2] - m[2] + math.pi) % (2 * math.pi) - math.pi))
    return pos, head


def plot_calibration(result, out_path):
    """Write the calibration figure: one row per run.

    Left: the measured path and the whole run simulated from its start with the starting
    and the fitted parameters.  Middle and right: position and heading residuals of the
    segment-wise simulation (what the fit minimises) over time, before and after, with
    the segment starts marked.

    Parameters
    ----------
    result : CalibrationResult
        From :func:`mamr_cosim.calibration.calibrate`.
    out_path : str or Path
        PNG file to write (its folder is created).

    Returns
    -------
    Path
        ``out_path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    n = len(result.traces)
    with plt.rc_context(PAPER_STYLE):
        fig, axes = plt.subplots(n, 3, figsize=(11, 3.2 * n), squeeze=False,
                                 gridspec_kw={"width_ratios": [1.1, 1, 1]})
        fitted = ", ".join(f"{p.name}={p.value:.4g}" for p in result.parameters)
        for row, tr in zip(axes, result.traces, strict=True):
            ax = row[0]
            ax.plot(*_xy(tr["measured"]), ".", ms=1.5, color="0.3", label="measured")
            ax.plot(*_xy(tr["free_before"]), color="tab:red", lw=1, label="simulated, start values")
            ax.plot(*_xy(tr["free_after"]), color="tab:blue", lw=1, label="simulated, fitted")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            ax.set_title(f"{tr['name']}: path (whole run from its start)")
            ax.legend(loc="best")
            t = tr["t"]
            pb, hb = _errors(tr["measured"], tr["before"])
            pa, ha = _errors(tr["measured"], tr["after"])
            for ax, before, after, label in ((row[1], pb, pa, "position residual [mm]"),
                                             (row[2], hb, ha, "heading residual [deg]")):
                ax.plot(t, before, color="tab:red", lw=0.7, label="start values")
                ax.plot(t, after, color="tab:blue", lw=0.7, label="fitted")
                for ts in tr["segment_starts"]:
                    ax.axvline(ts, color="0.85", lw=0.5, zorder=0)
                ax.set_xlabel("time [s]")
                ax.set_ylabel(label)
                ax.set_title("segment-wise residuals (grey: segment starts)")
                ax.legend(loc="best")
        fig.suptitle(f"calibration: {fitted}")
        fig.tight_layout()
        fig.savefig(out_path)
        plt.close(fig)
    return out_path
