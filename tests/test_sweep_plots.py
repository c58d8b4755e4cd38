"""The sweep figures, asserted on their artists: count axes, bins, the zero-error cases, outcome colours."""

import numpy as np
from matplotlib.colors import BoundaryNorm, to_rgba

from mamr_cosim.sweep_plots import (
    OUTCOME_COLOURS,
    capture_volume_figure,
    error_bins,
    errors_figure,
    plot_sweep,
)


def row(i, x, y, parked=True, error_m=0.004, deg=0.2, start_deg=0.0):
    return {"id": i, "start_x": x, "start_y": y, "start_deg": start_deg, "target_x": 0.0, "target_y": 0.0,
            "target_deg": 0.0, "parked": parked, "error": "", "position_error": error_m,
            "heading_error_deg": deg, "time_to_park": 10.0 if parked else None}


def scattered():
    """Twelve scattered starts: two end exactly on the target, one does not park (1.2 m off)."""
    rng = np.random.default_rng(3)
    rows = [row(i, float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), error_m=0.001 * (i + 1))
            for i in range(12)]
    rows[0]["position_error"] = rows[1]["position_error"] = 0.0
    rows[5].update(parked=False, position_error=1.2, time_to_park=None)
    return rows


def bars(ax, colour):
    """(left edge, height) of the histogram bars of one colour."""
    rgb = to_rgba(colour)[:3]
    return [(round(p.get_x(), 9), p.get_height()) for p in ax.patches if p.get_facecolor()[:3] == rgb]


def test_the_error_histograms_count_on_linear_axes_with_the_zero_errors_in_the_first_bin():
    rows = scattered()
    fig = errors_figure(rows)
    pos, head = fig.axes[:2]
    for ax in (pos, head):
        assert (ax.get_xscale(), ax.get_yscale()) == ("linear", "linear")
    assert pos.get_xlim()[0] == 0.0
    green = bars(pos, "tab:green")
    assert green[0] == (0.0, 2)                     # the two exact zeros, at 0 mm
    assert sum(h for _, h in green) == 11
    red = bars(pos, "tab:red")
    assert sum(h for _, h in red) == 1
    assert [h for _, h in red].index(1) == len(red) - 1      # 1.2 m: counted in the last bin
    labels = [t.get_text() for t in pos.get_legend().get_texts()]
    assert labels[0] == "parked (11; 2 at 0 mm)"
    assert labels[1].startswith("not parked (1; 1 beyond ")
    assert sum(h for _, h in bars(head, "tab:green")) == 11


def test_error_bins_run_linearly_from_zero_over_the_parked_errors():
    edges, top = error_bins(np.array([0.0, 1.0, 2.0, 3.0, 5000.0]), np.array([0.0, 1.0, 2.0, 3.0]))
    assert (edges[0], edges[-1], top) == (0.0, 3.0, 3.0)
    assert np.allclose(np.diff(edges), 3.0 / 40)
    edges, top = error_bins(np.array([4.0, 5000.0]), np.array([]))
    assert (edges[0], top) == (0.0, 5000.0)


def test_the_robustness_map_colours_one_manoeuvre_per_start_with_two_discrete_colours():
    fig = capture_volume_figure(scattered())
    outcome = fig.axes[0].collections[0]
    assert isinstance(outcome.norm, BoundaryNorm) and outcome.cmap.N == 2
    assert [tuple(outcome.cmap(i)) for i in range(2)] == [to_rgba(c) for c in OUTCOME_COLOURS]
    colours = [tuple(np.round(c, 6)) for c in outcome.to_rgba(outcome.get_array())]
    not_parked, parked = (tuple(np.round(to_rgba(c), 6)) for c in OUTCOME_COLOURS)
    assert sorted(colours) == sorted([parked] * 11 + [not_parked])
    assert colours[-1] == not_parked    # not parked: drawn on top
    bar = next(ax for ax in fig.axes if ax.get_ylabel() == "outcome")
    assert [t.get_text() for t in bar.get_yticklabels()] == ["not parked", "parked"]


def test_a_grid_with_several_manoeuvres_per_cell_keeps_a_continuous_fraction_scale():
    rows = [row(k, float(x), float(y), parked=(k != 0)) for k, (x, y) in
            enumerate([(x, y) for x in (1, 2) for y in (1, 2)] * 2)]
    fig = capture_volume_figure(rows)
    mesh = fig.axes[0].collections[0]
    assert not isinstance(mesh.norm, BoundaryNorm) and mesh.cmap.N > 2
    assert sorted(np.ravel(mesh.get_array())) == [0.5, 1.0, 1.0, 1.0]
    assert any(ax.get_ylabel() == "fraction parked" for ax in fig.axes)


def test_plot_sweep_writes_the_three_figures(tmp_path):
    from mamr_cosim.sweep import RESULTS

    rows = scattered()
    cols = list(rows[0])
    lines = [",".join(cols)] + [",".join("" if r[c] is None else str(r[c]) for c in cols) for r in rows]
    (tmp_path / RESULTS).write_text("\n".join(lines) + "\n")
    written = plot_sweep(tmp_path)
    assert [p.name for p in written] == ["capture_volume.png", "errors.png", "time_to_park.png"]
