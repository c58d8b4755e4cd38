"""The run results the docs quote, checked against fresh runs so they cannot drift.

A number in ``README.md`` or ``docs/*.md`` that a run produces is marked with an HTML
comment (invisible when the page is rendered) naming the run and the field::

    exp1 parks after <!-- run:exp1 time_to_park -->9.90 s, <!-- run:exp1 position_error_mm -->4.9 mm

:func:`check_docs` runs each marked run fresh, in process (the model code: the FMUs give
the same numbers bit for bit), and compares each quoted number with the run's value at
the precision it is printed with: ``9.90`` passes for a value within 0.005 of it.

The comment is ``<!-- run:WHAT [SETTING ...] [AGG:]FIELD [after="TEXT"] -->``:

``WHAT``
    A run of a named scenario (``exp1``, ``exp2_theta0_-60``, ``exp5``), a scenario
    (``exp2``: its runs), ``paper`` (the nine runs of the five scenarios), several of
    these joined by commas (``exp1,exp2,exp3,exp4``), or ``custom`` (a free manoeuvre
    given by ``start=``, ``target=`` and ``via=`` settings).
``SETTING``
    ``unit.name=value`` sets a parameter (``plant.fault=brake_2_off``); ``params=FILE``
    (relative to the project root) adds a parameter file as ``--params`` does; ``step=``,
    ``coupling=`` and ``t_stop=`` change the system; ``start=x,y,deg``,
    ``target=x,y,deg[,dir]``, ``via=x,y,deg[,dir]`` (repeatable) and
    ``obstacle=SPEC`` (repeatable, planned around as ``run --obstacle``) make a custom run.
``FIELD``
    One of :data:`FIELDS`; over several runs it needs an aggregate ``max:``, ``min:``,
    ``sum:`` or ``count:`` (how many runs have a true or non-zero value), e.g.
    ``paper max:position_error_mm``.
``after="TEXT"``
    The number is the one just after the first ``TEXT`` that follows the comment (for a
    number inside a code block, where a comment would show), other markers skipped; in a
    group of markers with only blank space between them, each looks for its ``TEXT`` after
    the number the one before it found (``after=", "`` reads the next item of a list).
    Without ``after=`` the number must follow the comment directly.

Quoted numbers are written as the command line prints them (``+0.52`` for a signed
heading error, ``9.90`` with two decimals); a range is marked at each end
(``<!-- run:paper min:time_to_park -->9.7 to <!-- run:paper max:time_to_park -->14.5 s``).
Sweep, benchmark and hardware results are not runs of this kind and are not marked.
"""

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ConfigError, CosimError

#: the files whose numbers are checked, relative to the project root
DOC_FILES = ("README.md", "docs/*.md")

MARKER = re.compile(r"<!--\s*run:(?P<spec>.*?)-->", re.S)
NUMBER = re.compile(r"[+-]?\d+(?:\.\d+)?")
SEARCH_SPAN = 3000          # characters after a comment in which its after= text is looked for


def _abs_heading(s):
    return abs(s["heading_error_deg"])


def _mm(key):
    def get(s):
        v = s.get(key)
        return None if v is None else 1000.0 * v
    return get


#: field name -> (function of a run's summary, what it is)
FIELDS = {
    "time_to_park": (lambda s: s["time_to_park"], "when the run parked [s]"),
    "sim_time": (lambda s: s["sim_time"], "when the run ended [s]"),
    "position_error": (lambda s: s["position_error"], "final distance from the target [m]"),
    "position_error_mm": (_mm("position_error"), "final distance from the target [mm]"),
    "heading_error_deg": (lambda s: s["heading_error_deg"], "final heading minus target heading [deg]"),
    "abs_heading_error_deg": (_abs_heading, "|final heading error| [deg]"),
    "brake_switches": (lambda s: s["brake_switches"], "brake command changes"),
    "parked": (lambda s: int(bool(s["parked"])), "1 when the run parked, else 0"),
    "fault_time": (lambda s: s["fault_time"], "when the controller concluded a fault [s]"),
    "min_clearance": (lambda s: s["min_clearance"], "least clearance from the obstacles [m]"),
    "min_clearance_mm": (_mm("min_clearance"), "least clearance from the obstacles [mm]"),
}
AGGREGATES = {"max": max, "min": min, "sum": sum, "count": lambda vs: sum(1 for v in vs if v)}
SYSTEM_FIELDS = {"step": float, "coupling": str, "t_stop": float}
CUSTOM_FIELDS = ("start", "target", "via", "obstacle")


@dataclass(frozen=True)
class Quote:
    """One marked number in a document.

    Parameters
    ----------
    path : Path
        The document.
    line : int
        Line of the number (1-based).
    what : str
        The run, scenario, ``paper`` or ``custom``.
    settings : tuple
        ``(key, value)`` pairs in the order written.
    field : str
        The field, with its aggregate prefix when it has one (``max:position_error_mm``).
    text : str
        The number as written (``9.90``).
    """

    path: Path
    line: int
    what: str
    settings: tuple
    field: str
    text: str

    @property
    def decimals(self):
        """Digits after the decimal point in :attr:`text`."""
        return len(self.text.split(".")[1]) if "." in self.text else 0

    @property
    def value(self):
        """The quoted number."""
        return float(self.text)

    def where(self):
        """``path:line`` of the quote."""
        return f"{self.path}:{self.line}"

    def run_key(self):
        """What identifies the run(s) the quote needs (quotes with equal keys share runs)."""
        return (self.what, self.settings)


@dataclass
class Check:
    """A quote and what a fresh run gave.

    Parameters
    ----------
    quote : Quote
        The quote.
    actual : float or None
        The fresh value (None: the field has no value, e.g. the time to park of a run
        that did not park).
    error : str, optional
        Why the quote could not be checked (its run failed); empty otherwise.
    """

    quote: Quote
    actual: float = None
    error: str = ""

    @property
    def passed(self):
        """True when the quoted number is the fresh value at the quote's precision."""
        if self.error or self.actual is None:
            return False
        half = 0.5 * 10.0 ** -self.quote.decimals
        return abs(self.actual - self.quote.value) <= half * (1 + 1e-9) + 1e-12

    def fresh_text(self):
        """The fresh value printed as the quote is (same decimals, a sign when the quote has one)."""
        if self.actual is None:
            return "-"
        sign = "+" if self.quote.text.startswith("+") else ""
        return f"{self.actual:{sign}.{self.quote.decimals}f}"


@dataclass
class DocsReport:
    """What :func:`check_docs` found.

    Parameters
    ----------
    root : Path
        The project root the documents were read from.
    checks : list of Check
        One per quote, by file and line.
    runs : int
        Fresh runs made (one per run and settings).
    """

    root: Path
    checks: list = field(default_factory=list)
    runs: int = 0

    @property
    def failed(self):
        """The checks whose quote does not match."""
        return [c for c in self.checks if not c.passed]

    @property
    def passed(self):
        """True when every quote matches (and there is at least one)."""
        return bool(self.checks) and not self.failed


def _line_of(text, index):
    return text.count("\n", 0, index) + 1


def _parse_spec(spec, where):
    try:
        tokens = shlex.split(spec)
    except ValueError as exc:
        raise ConfigError(f"{where}: run marker '{spec.strip()}' does not parse ({exc})") from None
    if len(tokens) < 2:
        raise ConfigError(f"{where}: run marker '{spec.strip()}' needs a run and a field")
    what, rest = tokens[0], tokens[1:]
    settings, fields, after = [], [], None
    for token in rest:
        key, eq, value = token.partition("=")
        if not eq:
            fields.append(token)
        elif key == "after":
            after = value
        else:
            settings.append((key, value))
    if len(fields) != 1:
        raise ConfigError(f"{where}: run marker '{spec.strip()}' must name one field "
                          f"(got {', '.join(fields) or 'none'}; fields: {', '.join(FIELDS)})")
    return what, tuple(settings), fields[0], after


def find_quotes(text, path=Path("<text>")):
    """The marked numbers of one document.

    Parameters
    ----------
    text : str
        The document's text.
    path : Path, optional
        Its path (for the quotes' :meth:`~Quote.where`).

    Returns
    -------
    list of Quote

    Raises
    ------
    ConfigError
        For a marker that does not parse, has no number where it says, or names an
        unknown field or aggregate.
    """
    quotes = []
    # the after= text and the numbers are looked for in the text without the markers
    plain = MARKER.sub(lambda m: " " * len(m.group()), text)
    chain_end, last_number = -1, 0
    for m in MARKER.finditer(text):
        where = f"{path}:{_line_of(text, m.start())}"
        what, settings, name, after = _parse_spec(m.group("spec"), where)
        chained = plain[chain_end:m.start()].strip() == "" if chain_end >= 0 else False
        chain_end = m.end()
        agg, _, base = name.rpartition(":")
        if base not in FIELDS or (agg and agg not in AGGREGATES):
            raise ConfigError(f"{where}: unknown field '{name}' (fields: {', '.join(FIELDS)}; "
                              f"aggregates: {', '.join(a + ':' for a in AGGREGATES)})")
        start = m.end()
        if after is not None:
            if chained:
                start = max(start, last_number)
            found = plain.find(after, start, start + SEARCH_SPAN)
            if found < 0:
                raise ConfigError(f"{where}: the text {after!r} does not follow the run marker")
            start = found + len(after)
        number = NUMBER.match(plain, start)
        if number is None:
            shown = plain[start:start + 20].split("\n")[0]
            raise ConfigError(f"{where}: no number after the run marker (found {shown!r})")
        last_number = number.end()
        quotes.append(Quote(path, _line_of(text, number.start()), what, settings, name, number.group()))
    return quotes


def doc_paths(root="."):
    """The documents whose numbers are checked (:data:`DOC_FILES` under ``root``), sorted."""
    root = Path(root)
    paths = []
    for pattern in DOC_FILES:
        paths.extend(sorted(root.glob(pattern)))
    return paths


def _pose(text, key):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"{key}={text}: not numbers x,y,deg") from None
    return values


def _value(text):
    try:
        return float(text)
    except ValueError:
        return text


def _runs_and_system(what, settings, root="."):
    """The runs and the in-process system a quote's settings stand for."""
    from .api import manoeuvre, with_changes, with_params
    from .parking.scenarios import SCENARIOS, get_scenario
    from .parking.system import SystemDescription, with_sensor

    system = SystemDescription(units={"plant": "model", "controller": "model"})
    parameters, fields, custom = {}, {}, {k: [] for k in CUSTOM_FIELDS}
    for key, value in settings:
        if key == "params":
            system = with_params(system, Path(root) / value, sensor="model")
        elif key in SYSTEM_FIELDS:
            fields[key] = SYSTEM_FIELDS[key](value)
        elif key in custom:
            custom[key].append(value)
        elif "." in key:
            unit, name = key.split(".", 1)
            parameters.setdefault(unit, {})[name] = _value(value)
        else:
            raise ConfigError(f"unknown setting '{key}' (settings: unit.name, params, "
                              f"{', '.join(SYSTEM_FIELDS)}, {', '.join(CUSTOM_FIELDS)})")
    if "t_stop" in fields:
        fields["stop_time"] = fields.pop("t_stop")
    if "sensor" in parameters and "sensor" not in system.units:
        system = with_sensor(system, "model")
    system = with_changes(system, parameters=parameters, **fields)
    if what == "custom":
        if len(custom["start"]) != 1 or len(custom["target"]) != 1:
            raise ConfigError("a custom run needs one start= and one target=")
        waypoints = [_pose(v, "via") for v in custom["via"]] + [_pose(custom["target"][0], "target")]
        run = manoeuvre(_pose(custom["start"][0], "start"), *waypoints, obstacles=custom["obstacle"],
                        controller_parameters=system.parameters.get("controller"))
        return [run], system
    if any(custom.values()):
        raise ConfigError(f"{', '.join(k for k in CUSTOM_FIELDS if custom[k])}= only with 'custom'")
    return [r for part in what.split(",") for r in _named_runs(part, SCENARIOS, get_scenario)], system


def _named_runs(what, scenarios, get_scenario):
    if what == "paper":
        return [r for s in scenarios.values() for r in s.runs]
    for s in scenarios.values():
        for r in s.runs:
            if r.name == what:
                return [r]
    return list(get_scenario(what).runs)


class FreshRuns:
    """Fresh in-process runs for quotes, each (run, settings) made once.

    Parameters
    ----------
    root : str or Path, optional
        The project root (``params=`` files are read relative to it).
    """

    def __init__(self, root="."):
        self.root = Path(root)
        self.made = {}

    def __call__(self, what, settings):
        """The summaries of the runs ``what`` stands for, with ``settings``.

        Parameters
        ----------
        what : str
            As in a marker (a run, a scenario, ``paper``, a comma list or ``custom``).
        settings : tuple
            ``(key, value)`` pairs.

        Returns
        -------
        list of dict
        """
        from .api import simulate

        runs, system = _runs_and_system(what, settings, self.root)
        for run in runs:
            if (run, settings) not in self.made:
                [sim] = simulate(run, system)
                self.made[(run, settings)] = sim.summary
        return [self.made[(run, settings)] for run in runs]


def _evaluate(quote, summaries):
    agg, _, base = quote.field.rpartition(":")
    get = FIELDS[base][0]
    values = [get(s) for s in summaries]
    if not agg:
        if len(values) != 1:
            raise ConfigError(f"{quote.where()}: '{quote.what}' has {len(values)} runs: "
                              f"give an aggregate ({', '.join(a + ':' for a in AGGREGATES)}{base})")
        return values[0]
    if agg != "count" and any(v is None for v in values):
        return None
    return AGGREGATES[agg](values)


def check_quotes(quotes, run=None):
    """Compare quotes with fresh runs, running each distinct run once.

    Parameters
    ----------
    quotes : list of Quote
        What :func:`find_quotes` found.
    run : callable, optional
        ``run(what, settings) -> list of summary dicts`` (default: :class:`FreshRuns`).

    Returns
    -------
    tuple
        (list of Check, number of distinct markers' runs asked for).
    """
    run = run or FreshRuns()
    cache, checks = {}, []
    for q in quotes:
        key = q.run_key()
        if key not in cache:
            try:
                cache[key] = run(q.what, q.settings)
            except ConfigError as exc:
                raise ConfigError(f"{q.where()}: {exc}") from None
            except (CosimError, ValueError) as exc:
                cache[key] = CosimError(" ".join(str(exc).split()))
        summaries = cache[key]
        if isinstance(summaries, CosimError):
            checks.append(Check(q, error=f"the run failed: {summaries}"))
            continue
        checks.append(Check(q, _evaluate(q, summaries)))
    return checks, len(cache)


def check_docs(root=".", run=None):
    """Every marked number of the project's docs against fresh runs.

    Parameters
    ----------
    root : str or Path, optional
        The project root (holding ``README.md`` and ``docs/``).
    run : callable, optional
        As for :func:`check_quotes` (default: fresh in-process runs, ``params=`` files
        read relative to ``root``).

    Returns
    -------
    DocsReport

    Raises
    ------
    ConfigError
        When ``root`` has no documents, or a marker is malformed or names an unknown run.
    """
    root = Path(root)
    paths = doc_paths(root)
    if not paths:
        raise ConfigError(f"no README.md or docs/*.md in {root.resolve()} "
                          "(run 'mamr-cosim verify --docs' from the project's folder)")
    quotes = []
    for p in paths:
        quotes.extend(find_quotes(p.read_text(encoding="utf-8"), p.relative_to(root)))
    runner = run or FreshRuns(root)
    checks, n_runs = check_quotes(quotes, runner)
    if isinstance(runner, FreshRuns):
        n_runs = len(runner.made)
    return DocsReport(root, checks, n_runs)


def format_docs_report(report):
    """The report as text: a count line, one line per mismatch, the verdict.

    Parameters
    ----------
    report : DocsReport
        What :func:`check_docs` returned.

    Returns
    -------
    str
    """
    n_files = len({c.quote.path for c in report.checks})
    lines = [f"verify --docs: {len(report.checks)} quoted run results in {n_files} files "
             f"against {report.runs} fresh runs (in-process)"]
    for c in report.failed:
        q = c.quote
        settings = "".join(f" {k}={v}" for k, v in q.settings)
        why = c.error or f"a fresh run gives {c.fresh_text()}"
        lines.append(f"FAIL {q.where()}: {q.what}{settings} {q.field} quoted {q.text}, {why}")
    n_fail = len(report.failed)
    lines.append(f"{len(report.checks) - n_fail} match, {n_fail} differ")
    return "\n".join(lines)

