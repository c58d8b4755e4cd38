"""The text report ``mamr-cosim calibrate`` prints."""

import math


def format_report(result):
    """The text ``mamr-cosim calibrate`` prints.

    Parameters
    ----------
    result : CalibrationResult

    Returns
    -------
    str
    """
    lines = ["fitted plant parameters (95 % interval):"]
    for p in result.parameters:
        rel = f"{100 * p.half_width / abs(p.value):.2g} %" if p.value else "-"
        lines.append(f"  {p.name:12s} = {p.value:.6g} +- {p.half_width:.2g} ({rel}; "
                     f"started at {p.initial:g})")
    lines.append("residual RMS per run (segment-wise fit; whole run simulated from its start):")
    for r in result.runs:
        lines.append(f"  {r.name}: {1e3 * r.rms_position:.2f} mm, {math.degrees(r.rms_heading):.3f} deg "
                     f"(before {1e3 * r.rms_position_before:.2f} mm, "
                     f"{math.degrees(r.rms_heading_before):.3f} deg); "
                     f"whole run {1e3 * r.free_rms_position:.1f} mm "
                     f"(before {1e3 * r.free_rms_position_before:.1f} mm); "
                     f"{r.samples} poses in {r.segments} segments")
    for w in result.warnings:
        lines.append(f"warning: {w}")
    lines.append(f"{result.nfev} model evaluations, {result.wall_time:.1f} s")
    return "\n".join(lines)
