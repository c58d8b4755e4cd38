"""The docs' quoted run results match fresh runs (``mamr-cosim verify --docs``); a wrong one is caught."""

import shutil
import time
from pathlib import Path

import pytest

from mamr_cosim.cli import main
from mamr_cosim.doc_numbers import Check, FreshRuns, Quote, check_docs, check_quotes, doc_paths, find_quotes
from mamr_cosim.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent
MIN_QUOTES = 60            # the docs mark at least this many numbers (a lost marker set fails)


@pytest.fixture(scope="module")
def report():
    start = time.process_time()
    out = check_docs(ROOT)
    out.cpu_seconds = time.process_time() - start
    return out


def test_every_quoted_run_result_matches_a_fresh_run(report):
    failed = [f"{c.quote.where()}: {c.quote.what} {c.quote.field} quoted {c.quote.text}, "
              f"fresh {c.fresh_text()} {c.error}" for c in report.failed]
    assert failed == []
    assert len(report.checks) >= MIN_QUOTES
    files = {str(c.quote.path) for c in report.checks}
    assert {"README.md", "docs/api.md", "docs/controller.md", "docs/firmware.md"} <= files


def test_the_check_is_fast(report):
    """CPU time: on this shared machine the wall time is 3-4 times it (load 15-20 on 2 cores)."""
    assert report.cpu_seconds < 20.0


def test_doc_paths_are_the_readme_and_the_docs():
    names = [str(p.relative_to(ROOT)) for p in doc_paths(ROOT)]
    assert names[0] == "README.md" and "docs/api.md" in names and all(n.endswith(".md") for n in names)


# ---------------------------------------------------------------- a planted wrong number is caught
#: one set of fresh runs for the quotes below (each run is made once, as check_docs makes them)
_RUNS = FreshRuns()


def _checks(text):
    return check_quotes(find_quotes(text), run=_RUNS)[0]


@pytest.mark.parametrize("text, passed", [
    ("<!-- run:exp1 time_to_park -->9.90 s", True),
    ("<!-- run:exp1 time_to_park -->9.9 s", True),            # one decimal: within 0.05
    ("<!-- run:exp1 time_to_park -->10 s", True),             # no decimal: within 0.5
    ("<!-- run:exp1 time_to_park -->9.91 s", False),          # one unit of the last digit off
    ("<!-- run:exp1 time_to_park -->13.03 s", False),         # docs/api.md's stale value
    ("<!-- run:exp1 time_to_park -->9.900 s", True),
    ("<!-- run:exp1 position_error_mm -->4.9 mm", True),      # 4.863 mm
    ("<!-- run:exp1 position_error_mm -->4.8 mm", False),
    ("<!-- run:exp1 heading_error_deg -->+0.52 deg", True),
    ("<!-- run:exp1 heading_error_deg -->-0.52 deg", False),
    ("<!-- run:exp1 brake_switches -->150", True),
    ("<!-- run:exp1 brake_switches -->151", False),
    ("<!-- run:paper count:parked -->9 runs", True),
    ("<!-- run:paper max:position_error_mm -->5.5 mm", True),  # exp4_thetaf_75: 5.548 mm
    ("<!-- run:paper max:time_to_park -->14.5 s", True),       # exp5: 14.54 s
    ("<!-- run:exp2 min:time_to_park -->9.73 s", True),
    ("<!-- run:exp1 plant.fault=brake_2_off time_to_park -->18.03 s", True),
    ("<!-- run:exp1 plant.fault=brake_2_off fault_time -->0.73 s", True),
    ("<!-- run:exp1 plant.fault=drive_off time_to_park -->0 s", False),   # did not park: no value
    ("<!-- run:exp1 controller.Kp=20 time_to_park -->9.90 s", False),
])
def test_a_quote_passes_only_at_its_printed_precision(text, passed):
    [check] = _checks(text)
    assert check.passed is passed


def test_a_planted_wrong_number_in_the_readme_is_caught(tmp_path):
    readme = (ROOT / "README.md").read_text()
    quotes = find_quotes(readme)
    first = quotes[0]
    assert (first.what, first.field, first.text) == ("exp1", "time_to_park", "9.90")
    marker = "<!-- run:exp1 time_to_park -->"
    planted = readme.replace(f"{marker}9.90", f"{marker}9.80", 1)
    assert planted != readme
    (tmp_path / "README.md").write_text(planted)
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "api.md").write_text((ROOT / "docs" / "api.md").read_text())
    shutil.copytree(ROOT / "params", tmp_path / "params")        # the rig runs' parameter file
    report = check_docs(tmp_path)
    assert [(str(c.quote.path), c.quote.text, c.fresh_text()) for c in report.failed] == [
        ("README.md", "9.80", "9.90")]
    assert not report.passed and len(report.checks) > 2


def test_cli_verify_docs_exit_status_and_lines(tmp_path, capsys):
    (tmp_path / "README.md").write_text("exp1 parks after <!-- run:exp1 time_to_park -->9.90 s.\n")
    assert main(["verify", "--docs", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "1 quoted run results in 1 files against 1 fresh runs" in out and "1 match, 0 differ" in out
    (tmp_path / "README.md").write_text("x\n\nexp1 parks after <!-- run:exp1 time_to_park -->9.95 s.\n")
    assert main(["verify", "--docs", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "FAIL README.md:3: exp1 time_to_park quoted 9.95, a fresh run gives 9.90" in out
    assert "0 match, 1 differ" in out


def test_cli_verify_docs_refuses_update_and_an_empty_folder(tmp_path, capsys):
    assert main(["verify", "--docs", str(tmp_path)]) == 2
    assert "no README.md or docs/*.md" in capsys.readouterr().err
    (tmp_path / "README.md").write_text("<!-- run:exp1 time_to_park -->9.90\n")
    assert main(["verify", "--docs", str(tmp_path), "--update"]) == 2
    assert "verify --docs takes no --update" in capsys.readouterr().err


# ---------------------------------------------------------------- the marker syntax
def test_after_finds_a_number_in_a_code_block_past_other_markers():
    text = ('<!-- run:exp1 time_to_park after="parked after " -->\n'
            '<!-- run:exp1 brake_switches after="deg, " -->\n'
            "```\nexp1: parked after 9.90 s; heading error +0.52 deg, 150 brake switches\n```\n")
    quotes = find_quotes(text, Path("x.md"))
    assert [(q.line, q.field, q.text) for q in quotes] == [(4, "time_to_park", "9.90"),
                                                           (4, "brake_switches", "150")]
    assert all(c.passed for c in check_quotes(quotes)[0])


def test_custom_runs_and_settings():
    text = ("<!-- run:custom start=0,0,0 target=0,0,180 time_to_park -->16.96 "
            "<!-- run:exp1 coupling=jacobi time_to_park -->10.04")
    checks = _checks(text)
    assert [c.passed for c in checks] == [True, True]


def test_quotes_of_one_run_share_it():
    text = ("<!-- run:exp1 time_to_park -->9.90 <!-- run:exp1 position_error_mm -->4.9 "
            "<!-- run:exp2 max:time_to_park -->9.90")
    seen = []

    def run(what, settings):
        seen.append(what)
        return [{"time_to_park": 9.9, "position_error": 0.0049}] * (3 if what == "exp2" else 1)

    checks, n_runs = check_quotes(find_quotes(text), run)
    assert seen == ["exp1", "exp2"] and n_runs == 2 and all(c.passed for c in checks)


def test_a_failed_run_fails_its_quotes_only():
    from mamr_cosim.errors import CosimError

    def run(what, settings):
        if what == "exp3":
            raise CosimError("fmi2DoStep\n failed")
        return [{"time_to_park": 9.9}]

    text = "<!-- run:exp3 time_to_park -->9.90 <!-- run:exp1 time_to_park -->9.90"
    checks, _ = check_quotes(find_quotes(text), run)
    assert [(c.passed, c.error) for c in checks] == [(False, "the run failed: fmi2DoStep failed"), (True, "")]


@pytest.mark.parametrize("text, message", [
    ("<!-- run:exp1 time_to_park --> s", r"x.md:1: no number after the run marker"),
    ("\n<!-- run:exp1 speed -->9.90", r"x.md:2: unknown field 'speed'"),
    ("<!-- run:exp1 median:time_to_park -->9.90", r"unknown field 'median:time_to_park'"),
    ("<!-- run:exp1 -->9.90", r"needs a run and a field"),
    ("<!-- run:exp1 time_to_park parked -->9.90", r"must name one field \(got time_to_park, parked"),
    ('<!-- run:exp1 time_to_park after="parks in " -->9.90', r"the text 'parks in ' does not follow"),
    ('<!-- run:exp1 time_to_park after="x -->9.90', r"does not parse"),
])
def test_malformed_markers_are_one_line_errors(text, message):
    with pytest.raises(ConfigError, match=message):
        find_quotes(text, Path("x.md"))


@pytest.mark.parametrize("text, message", [
    ("<!-- run:exp9 time_to_park -->9.90", r"x.md:1: unknown scenario 'exp9'"),
    ("<!-- run:exp2 time_to_park -->9.90", r"'exp2' has 3 runs: give an aggregate"),
    ("<!-- run:exp1 speed=3 time_to_park -->9.90", r"unknown setting 'speed'"),
    ("<!-- run:exp1 start=0,0,0 time_to_park -->9.90", r"start= only with 'custom'"),
    ("<!-- run:custom start=0,0,0 time_to_park -->9.90", r"needs one start= and one target="),
])
def test_unknown_runs_and_settings_are_one_line_errors(text, message):
    with pytest.raises(ConfigError, match=message):
        check_quotes(find_quotes(text, Path("x.md")))


def test_check_fresh_text_keeps_the_quote_form():
    q = Quote(Path("x.md"), 1, "exp1", (), "heading_error_deg", "+0.50")
    assert Check(q, 0.5208).fresh_text() == "+0.52"
    assert Check(q, None).fresh_text() == "-" and not Check(q, None).passed
