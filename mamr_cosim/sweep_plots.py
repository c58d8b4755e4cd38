"""Figures of a sweep's ``results.csv``: capture-volume heatmaps, error histograms, time to park."""

import math
from pathlib import Path

import numpy as np

from .sweep import RESULTS, read_results

MAX_HEADING_PANELS = 8
PANELS_PER_ROW = 4


def _headings(rows):
    """Start-heading groups: the distinct values, or equal bins when there are many."""
    values = sorted({r["start_deg"] for r in rows})
    if len(values) <= MAX_HEADING_PANELS:
        return [(f"start heading {v:g} deg", lambda r, v=v: r["start_deg"] == v) for v in values]
    edges = np.linspace(values[0], values[-1], 7)
    groups = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        top = math.inf if i == len(edges) - 2 else hi
        groups.append((f"start heading {lo:.0f} to {hi:.0f} deg",
                       lambda r, lo=lo, top=top: lo <= r["start_deg"] < top))
    return groups


def _edges(centres):
    c = np.asarray(centres, dtype=float)
    if len(c) == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = (c[:-1] + c[1:]) / 2
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


def capture_grid(rows):
    """Per start (x, y) cell: fraction parked and median final position error [m].

    Returns ``xs, ys, parked, error`` with ``parked[j, i]`` for ``ys[j], xs[i]``
    (NaN where no manoeuvre started; a failed manoeuvre counts as not parked and
    has no error).
    """
    xs = sorted({r["start_x"] for r in rows})
    ys = sorted({r["start_y"] for r in rows})
    ix = {v: i for i, v in enumerate(xs)}
    iy = {v: j for j, v in enumerate(ys)}
    cells = {}
    for r in rows:
        cells.setdefault((iy[r["start_y"]], ix[r["start_x"]]), []).append(r)
    parked = np.full((len(ys), len(xs)), np.nan)
    error = np.full((len(ys), len(xs)), np.nan)
    for (j, i), group in cells.items():
        parked[j, i] = np.mean([bool(r["parked"]) and not r["error"] for r in group])
        errs = [r["position_error"] for r in group if r["position_error"] is not None]
        if errs:
            error[j, i] = float(np.median(errs))
    return xs, ys, parked, error


def _on_grid(rows):
    """True when start x and y take few distinct values (a grid), False for scattered samples."""
    nx = len({r["start_x"] for r in rows})
    ny = len({r["start_y"] for r in rows})
    return nx * ny <= max(4, len(rows)) and nx <= 60 and ny <= 60


def _target(ax, rows):
    tx, ty, tdeg = rows[0]["target_x"], rows[0]["target_y"], rows[0]["target_deg"]
    ax.plot(tx, ty, marker="*", color="k", markersize=11, zorder=5)
    ax.annotate("", xy=(tx + 0.25 * math.cos(math.radians(tdeg)), ty + 0.25 * math.sin(math.radians(tdeg))),
                xytext=(tx, ty), arrowprops={"arrowstyle": "->", "color": "k"}, zorder=5)


#: colours of the two outcomes on a map whose every cell is one manoeuvre: not parked, parked
OUTCOME_COLOURS = ("#d7301f", "#1a9850")
ERROR_BINS = 40


def _outcome_scale(values):
    """Colour map, norm and colour-bar ticks of the parked maps: discrete when every value is 0 or 1.

    Parameters
    ----------
    values : sequence of float
        The parked fractions shown (NaN: no manoeuvre).

    Returns
    -------
    tuple
        ``(cmap, norm, ticks, tick_labels)``; ticks and labels are None for a continuous scale.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize

    finite = [v for v in np.ravel(values) if not np.isnan(v)]
    if all(v in (0.0, 1.0) for v in finite):
        return (ListedColormap(OUTCOME_COLOURS), BoundaryNorm([-0.5, 0.5, 1.5], 2), [0, 1],
                ["not parked", "parked"])
    return "RdYlGn", Normalize(0.0, 1.0), None, None


def capture_volume_figure(rows):
    """Maps over start x-y, one column per start heading: parked (fraction), final position error.

    Where every cell (or scattered start) is one manoeuvre the parked map has two discrete
    colours, parked and not parked (:data:`OUTCOME_COLOURS`); a grid with several manoeuvres
    per cell shows the fraction parked on a continuous scale.

    Parameters
    ----------
    rows : list of dict
        The sweep's rows (:func:`~mamr_cosim.sweep.read_results`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    groups = [(title, [r for r in rows if pick(r)]) for title, pick in _headings(rows)]
    groups = [(t, g) for t, g in groups if g]
    n = len(groups)
    ncols = min(n, PANELS_PER_ROW)
    bands = math.ceil(n / ncols)            # each band: a row of parked maps over a row of error maps
    fig = Figure(figsize=(3.1 * ncols + 1.6, 5.8 * bands + 0.5), layout="constrained")
    axes = fig.subplots(2 * bands, ncols, squeeze=False, sharex=True, sharey=True)
    errs = [r["position_error"] for r in rows if r["position_error"] is not None and r["position_error"] > 0]
    lo = max(min(errs), 1e-4) if errs else 1e-3
    hi = max(max(errs), lo * 10) if errs else 1.0
    norm = LogNorm(vmin=1e3 * lo, vmax=1e3 * hi)
    panels = _panels(groups, _on_grid(rows))
    cmap, outcome_norm, ticks, tick_labels = _outcome_scale(np.concatenate([np.ravel(p[2]) for p in panels]))
    for k, (title, group, parked, cells) in enumerate(panels):
        band, col = divmod(k, ncols)
        top, bottom = axes[2 * band, col], axes[2 * band + 1, col]
        m1, m2 = _draw_panel(top, bottom, group, parked, cells, (cmap, outcome_norm), norm)
        top.set_title(title, fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("start x [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("start y [m]")
    for k in range(n, bands * ncols):
        axes[-2, k % ncols].set_visible(False)
        axes[-1, k % ncols].set_visible(False)
    for band in range(bands):
        bar = fig.colorbar(m1, ax=list(axes[2 * band]), label="outcome" if ticks else "fraction parked",
                           shrink=0.9)
        if ticks:
            bar.set_ticks(ticks, labels=tick_labels)
        fig.colorbar(m2, ax=list(axes[2 * band + 1]), label="final position error [mm]\n(median)", shrink=0.9)
    total = len(rows)
    parked = sum(1 for r in rows if r["parked"] and not r["error"])
    fig.suptitle(f"Capture volume: {parked} of {total} manoeuvres parked (star: target pose)", fontsize=11)
    return fig


def _panels(groups, grid):
    """``(title, group, parked values, grid cells or None)`` per start heading: on a grid the
    cells' fractions and median errors, else the starts, those that did not park last (on top)."""
    panels = []
    for title, group in groups:
        if grid:
            xs, ys, parked, error = capture_grid(group)
            panels.append((title, group, parked, (_edges(xs), _edges(ys), error)))
        else:           # the manoeuvres that did not park drawn last, over the others
            group = sorted(group, key=lambda r: bool(r["parked"]) and not r["error"], reverse=True)
            panels.append((title, group, np.array([1.0 if r["parked"] and not r["error"] else 0.0
                                                   for r in group]), None))
    return panels


def _draw_panel(top, bottom, group, parked, cells, outcome, norm):
    """One heading's outcome map (``top``, ``outcome`` = (colour map, norm)) over its error map
    (``bottom``, log ``norm`` in mm); the failed runs crossed; returns the two mappables."""
    cmap, outcome_norm = outcome
    if cells is not None:
        ex, ey, error = cells
        m1 = top.pcolormesh(ex, ey, parked, cmap=cmap, norm=outcome_norm)
        m2 = bottom.pcolormesh(ex, ey, np.clip(1e3 * error, norm.vmin, None), cmap="viridis", norm=norm)
    else:
        x = [r["start_x"] for r in group]
        y = [r["start_y"] for r in group]
        m1 = top.scatter(x, y, c=parked, cmap=cmap, norm=outcome_norm, s=np.where(parked > 0, 18, 36),
                         edgecolors="none")
        e = [max(1e3 * r["position_error"], norm.vmin) if r["position_error"] is not None else np.nan
             for r in group]
        m2 = bottom.scatter(x, y, c=e, cmap="viridis", norm=norm, s=18, edgecolors="none")
    failed = [r for r in group if r["error"]]
    if failed:
        top.plot([r["start_x"] for r in failed], [r["start_y"] for r in failed], "kx", markersize=5,
                 label="error")
        top.legend(loc="lower right", fontsize=7)
    for ax in (top, bottom):
        _target(ax, group)
        ax.set_aspect("equal")
    return m1, m2


def plot_capture_volume(rows, path):
    """Write :func:`capture_volume_figure` to ``path``; return it."""
    capture_volume_figure(rows).savefig(path, dpi=110)
    return path


def error_bins(pos_mm, parked_mm):
    """Linear bins of the final position errors [mm] from 0 over the parked ones' range.

    Parameters
    ----------
    pos_mm : numpy.ndarray
        Every error [mm] (non-negative).
    parked_mm : numpy.ndarray
        Those of the parked manoeuvres (they end within the tolerance).

    Returns
    -------
    tuple
        ``(edges, top)``: :data:`ERROR_BINS` equal bins from 0 to ``top``, the largest
        parked error (the largest of all when none parked); larger errors (a manoeuvre
        that did not park may end metres away) are counted in the last bin.
    """
    ref = parked_mm if len(parked_mm) else pos_mm
    top = max(float(ref.max()) if len(ref) else 1.0, 1e-3)
    return np.linspace(0.0, top, ERROR_BINS + 1), top


def errors_figure(rows):
    """Histograms of the final position and heading errors, parked and not parked apart.

    Both count axes are linear.  The position errors are binned linearly from 0 mm, so
    a manoeuvre that ended exactly on the target is counted in the first bin (and in the
    legend), not moved to an arbitrary small value on a log axis; errors beyond the
    largest parked one are counted in the last bin (the legend says how many).

    Parameters
    ----------
    rows : list of dict
        The sweep's rows.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    # a refused course row did not run: no errors to show
    ran = [r for r in rows if not r["error"] and r["position_error"] is not None]
    fig = Figure(figsize=(10, 3.8), layout="constrained")
    a, b = fig.subplots(1, 2)
    pos = np.array([1e3 * r["position_error"] for r in ran], dtype=float)
    pos_bins, top = error_bins(pos, np.array([1e3 * r["position_error"] for r in ran if r["parked"]]))
    head = np.array([r["heading_error_deg"] for r in ran], dtype=float)
    span = max(1.0, float(np.abs(head).max())) if len(head) else 1.0
    head_bins = np.linspace(-span, span, 61)
    for label, sel, colour in (("parked", True, "tab:green"), ("not parked", False, "tab:red")):
        group = [r for r in ran if bool(r["parked"]) == sel]
        if not group:
            continue
        mm = np.array([1e3 * r["position_error"] for r in group])
        notes = [str(len(group))]
        zero = int(np.sum(mm == 0.0))
        if zero:
            notes.append(f"{zero} at 0 mm")
        beyond = int(np.sum(mm > top))
        if beyond:
            notes.append(f"{beyond} beyond {top:.3g} mm in the last bin")
        a.hist(np.minimum(mm, top), bins=pos_bins, alpha=0.7, color=colour,
               label=f"{label} ({'; '.join(notes)})")
        b.hist([r["heading_error_deg"] for r in group], bins=head_bins, alpha=0.7, color=colour,
               label=f"{label} ({len(group)})")
    a.set_xlim(0.0, top)
    a.set_xlabel("final position error [mm]")
    b.set_xlabel("final heading error [deg]")
    for ax in (a, b):
        ax.set_ylabel("manoeuvres")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"Final errors of {len(ran)} manoeuvres that ran", fontsize=11)
    return fig


def plot_errors(rows, path):
    """Write :func:`errors_figure` to ``path``; return it."""
    errors_figure(rows).savefig(path, dpi=110)
    return path


def plot_time_to_park(rows, path):
    """Histogram and cumulative distribution of the time to park (parked manoeuvres)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.sort([r["time_to_park"] for r in rows if r["parked"] and r["time_to_park"] is not None])
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    if len(t):
        a.hist(t, bins=min(40, max(5, len(t) // 3)), color="tab:blue", alpha=0.8)
        med = float(np.median(t))
        a.axvline(med, color="k", linestyle="--", label=f"median {med:.1f} s")
        a.legend(fontsize=8)
        b.step(t, np.arange(1, len(t) + 1) / len(rows), where="post", color="tab:blue")
    a.set_xlabel("time to park [s]")
    a.set_ylabel("manoeuvres")
    b.set_xlabel("time [s]")
    b.set_ylabel("fraction of all manoeuvres parked by then")
    b.set_ylim(0, 1.02)
    b.grid(alpha=0.3)
    fig.suptitle(f"Time to park: {len(t)} of {len(rows)} manoeuvres parked", fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sweep(out_dir, fig_dir=None):
    """Write the sweep figures of ``out_dir/results.csv``; return their paths."""
    out_dir = Path(out_dir)
    rows = read_results(out_dir / RESULTS)
    if not rows:
        return []
    fig_dir = Path(fig_dir) if fig_dir else out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    return [plot_capture_volume(rows, fig_dir / "capture_volume.png"),
            plot_errors(rows, fig_dir / "errors.png"),
            plot_time_to_park(rows, fig_dir / "time_to_park.png")]
