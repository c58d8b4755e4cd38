"""The obstacle course's report: every draw with its paired run without obstacles, and issue 21's verdicts.

A sweep with ``[[course]]`` tables (:mod:`mamr_cosim.course`) has two rows per draw when
paired: the draw among its obstacles and the same manoeuvre without any.
:func:`course_draws` joins them (by ``pair``) into one record per draw,
:func:`summarise` counts them per set and over the whole course and checks what issue 21
must show, :func:`write_report` writes ``course.csv`` and ``course.json`` next to
``results.csv``, and :func:`format_report` is the table ``mamr-cosim sweep`` and
``benchmarks/bench_course.py`` print.
"""

import csv
import json
import math
from pathlib import Path

__all__ = ["DRAW_COLUMNS", "LIMITS", "course_draws", "format_report", "outcome_of", "summarise",
           "write_report"]

#: what issue 21 asks of the course
LIMITS = {"position": 0.02, "heading_deg": 2.0, "parked_share": 0.97, "planning_p99": 1.0, "time_ratio": 1.5}
#: the columns of ``course.csv``, one row per draw
DRAW_COLUMNS = ("pair", "course", "id", "free_id", "outcome", "parked", "refused", "stopped_by",
                "collision", "collision_while_at_rest", "min_clearance", "via_points", "planning_time",
                "planning_cpu_time", "time_to_park", "free_time_to_park", "time_ratio", "position_error",
                "heading_error_deg", "obstacles", "error")
#: the ``stopped_by`` values that are not a reason the robot gave (parked, out of time, hit something)
_NO_REASON = ("condition", "time limit", "collision")


def outcome_of(row, limits=LIMITS):
    """One word for a course row.

    ``parked`` (within the position and heading limits), ``refused`` (by the planner before
    anything moved), ``collision`` (the robot's footprint met an obstacle while it moved),
    ``stopped`` (stopped with a reason: a mover met it at rest, blocked, a controller stop),
    ``not parked`` (the time limit, or parked outside the limits) or ``error``.

    Parameters
    ----------
    row : dict
        A row of :func:`~mamr_cosim.sweep.read_results`.
    limits : dict, optional
        :data:`LIMITS`.
    """
    if row.get("refused"):
        return "refused"
    if row.get("error"):
        return "error"
    if row.get("collision") and not row.get("collision_while_at_rest"):
        return "collision"
    if row.get("parked"):
        ok = (row["position_error"] <= limits["position"]
              and abs(row["heading_error_deg"]) <= limits["heading_deg"])
        return "parked" if ok else "not parked"
    if (row.get("stopped_by") or "") not in _NO_REASON:
        return "stopped"
    return "not parked"


def course_draws(rows):
    """One record per draw: its row among obstacles joined with its paired row without them.

    Parameters
    ----------
    rows : list of dict
        :func:`~mamr_cosim.sweep.read_results` of a course sweep.

    Returns
    -------
    list of dict
        Keys :data:`DRAW_COLUMNS`, in ``pair`` order; ``free_*`` and ``time_ratio`` are None
        for an unpaired draw or when either run did not park.
    """
    by_pair = {}
    for r in rows:
        by_pair.setdefault(int(r["pair"]), []).append(r)
    out = []
    for pair in sorted(by_pair):
        group = sorted(by_pair[pair], key=lambda r: r["id"])
        main = next((r for r in group if r.get("obstacles")), group[0])
        free = next((r for r in group if r is not main and not r.get("obstacles")), None)
        t, tf = main.get("time_to_park"), free.get("time_to_park") if free else None
        outcome = outcome_of(main)
        ratio = t / tf if outcome == "parked" and t and tf else None
        out.append({"pair": pair, "course": main["course"], "id": main["id"],
                    "free_id": free["id"] if free else None, "outcome": outcome,
                    "parked": outcome == "parked", "refused": main.get("refused") or "",
                    "stopped_by": main.get("stopped_by") or "", "collision": outcome == "collision",
                    "collision_while_at_rest": bool(main.get("collision_while_at_rest")),
                    "min_clearance": main.get("min_clearance"), "via_points": main.get("via_points"),
                    "planning_time": main.get("planning_time"),
                    "planning_cpu_time": main.get("planning_cpu_time"), "time_to_park": t,
                    "free_time_to_park": tf, "time_ratio": ratio,
                    "position_error": main.get("position_error"),
                    "heading_error_deg": main.get("heading_error_deg"),
                    "obstacles": main.get("obstacles") or "", "error": main.get("error") or ""})
    return out


def _percentile(values, q):
    import numpy as np

    return float(np.percentile(values, q)) if values else None


def _counts(draws):
    n = len(draws)
    count = {k: sum(d["outcome"] == k for d in draws)
             for k in ("parked", "refused", "stopped", "collision", "not parked", "error")}
    planning = [d["planning_time"] for d in draws if d["planning_time"] is not None]
    cpu = [d["planning_cpu_time"] for d in draws if d["planning_cpu_time"] is not None]
    ratios = [d["time_ratio"] for d in draws if d["time_ratio"] is not None]
    clear = [d["min_clearance"] for d in draws if d["min_clearance"] is not None]
    reasons = {}
    for d in draws:
        if d["outcome"] in ("refused", "stopped", "not parked", "error"):
            why = d["refused"] or d["error"] or d["stopped_by"] or "outside the limits"
            key = why.split(" from (")[0] if d["refused"] else why
            reasons[key] = reasons.get(key, 0) + 1
    return {"draws": n, **count,
            "collision_while_at_rest": sum(d["collision_while_at_rest"] for d in draws),
            "parked_share": count["parked"] / n if n else None,
            "planning_median": _percentile(planning, 50), "planning_p99": _percentile(planning, 99),
            "planning_max": max(planning) if planning else None,
            "planning_cpu_median": _percentile(cpu, 50), "planning_cpu_p99": _percentile(cpu, 99),
            "time_ratio_median": _percentile(ratios, 50), "time_ratio_p90": _percentile(ratios, 90),
            "time_ratio_n": len(ratios), "min_clearance": min(clear) if clear else None,
            "via_points_mean": (sum(d["via_points"] or 0 for d in draws) / n) if n else None,
            "reasons": reasons}


def summarise(draws, limits=LIMITS):
    """Counts per set and over the course, and whether issue 21's must-show holds.

    Parameters
    ----------
    draws : list of dict
        :func:`course_draws`.
    limits : dict, optional
        :data:`LIMITS`.

    Returns
    -------
    dict
        ``sets`` (name -> counts), ``all`` (the counts over every draw) and ``checks``
        (name -> ``{"value", "limit", "ok"}``): no collision, the parked share, every other
        draw refused or stopped with a reason, the planning time's p99 and the median
        time ratio.
    """
    names = list(dict.fromkeys(d["course"] for d in draws))
    total = _counts(draws)
    rest = total["draws"] - total["parked"] - total["refused"] - total["stopped"]
    def check(value, limit, at_least=False):
        ok = value is not None and (value >= limit if at_least else value <= limit)
        return {"value": value, "limit": limit, "ok": ok}

    checks = {"collisions": check(total["collision"], 0),
              "parked_share": check(total["parked_share"], limits["parked_share"], at_least=True),
              "others_refused_or_stopped": check(rest, 0),
              "planning_p99": check(total["planning_p99"], limits["planning_p99"]),
              "time_ratio_median": check(total["time_ratio_median"], limits["time_ratio"])}
    return {"sets": {n: _counts([d for d in draws if d["course"] == n]) for n in names}, "all": total,
            "checks": checks, "ok": all(c["ok"] for c in checks.values()), "limits": dict(limits)}


def write_report(out_dir, rows=None):
    """Write ``course.csv`` (one row per draw) and ``course.json`` (the summary) in ``out_dir``.

    Parameters
    ----------
    out_dir : path
        The sweep's folder (its ``results.csv`` is read unless ``rows`` is given).
    rows : list of dict, optional
        :func:`~mamr_cosim.sweep.read_results` of it.

    Returns
    -------
    dict
        :func:`summarise` of the draws.
    """
    from .sweep import RESULTS, read_results

    out = Path(out_dir)
    draws = course_draws(rows if rows is not None else read_results(out / RESULTS))
    summary = summarise(draws)
    with open(out / "course.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(DRAW_COLUMNS)
        for d in draws:
            w.writerow(["" if d[c] is None else d[c] for c in DRAW_COLUMNS])
    (out / "course.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _num(v, fmt):
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def format_report(summary):
    """The course as a text table: per set and overall, then the must-show checks.

    Parameters
    ----------
    summary : dict
        :func:`summarise`.

    Returns
    -------
    str
    """
    head = (f"{'set':<8} {'draws':>5} {'parked':>6} {'refused':>7} {'stopped':>7} {'collis.':>7} "
            f"{'at rest':>7} {'other':>5} {'plan p50':>8} {'plan p99':>8} {'plan max':>8} "
            f"{'cpu p99':>8} {'ratio p50':>9} {'ratio p90':>9} {'min clear':>9}")
    lines = [head]
    for name, c in [*summary["sets"].items(), ("all", summary["all"])]:
        other = c["not parked"] + c["error"]
        lines.append(f"{name:<8} {c['draws']:>5} {c['parked']:>6} {c['refused']:>7} {c['stopped']:>7} "
                     f"{c['collision']:>7} {c['collision_while_at_rest']:>7} {other:>5} "
                     f"{_num(c['planning_median'], '8.3f')} {_num(c['planning_p99'], '8.3f')} "
                     f"{_num(c['planning_max'], '8.3f')} {_num(c['planning_cpu_p99'], '8.3f')} "
                     f"{_num(c['time_ratio_median'], '9.3f')} "
                     f"{_num(c['time_ratio_p90'], '9.3f')} {_num(c['min_clearance'], '9.4f')}")
    for why, n in sorted(summary["all"]["reasons"].items(), key=lambda kv: -kv[1]):
        lines.append(f"  {n} x {why}")
    lim, ch = summary["limits"], summary["checks"]
    cpu = _num(summary["all"]["planning_cpu_p99"], ".3f")
    share = ch["parked_share"]["value"]
    lines += ["must show (issue 21):",
              f"  collisions                       {ch['collisions']['value']} (0)"
              f"  {'ok' if ch['collisions']['ok'] else 'FAILS'}",
              f"  parked within {lim['position'] * 100:g} cm / {lim['heading_deg']:g} deg       "
              f"{_num(None if share is None else 100 * share, '.1f')} % (>= {100 * lim['parked_share']:g} %)"
              f"  {'ok' if ch['parked_share']['ok'] else 'FAILS'}",
              f"  the rest refused or stopped      {ch['others_refused_or_stopped']['value']} not (0)"
              f"  {'ok' if ch['others_refused_or_stopped']['ok'] else 'FAILS'}",
              f"  planning time p99                {_num(ch['planning_p99']['value'], '.3f')} s "
              f"(<= {lim['planning_p99']:g} s, wall clock; CPU p99 {cpu} s)"
              f"  {'ok' if ch['planning_p99']['ok'] else 'FAILS'}",
              f"  median time to park / free       {_num(ch['time_ratio_median']['value'], '.3f')} "
              f"(<= {lim['time_ratio']:g})  {'ok' if ch['time_ratio_median']['ok'] else 'FAILS'}"]
    return "\n".join(lines)
