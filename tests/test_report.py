"""The committed quick report is what the code produces now (report and code cannot drift apart)."""

import json
from pathlib import Path

import pytest
from r4pin.validation.report import compare_summaries, generate

COMMITTED = Path(__file__).resolve().parent.parent / "validation" / "reports" / "quick"


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick-report")
    return out, generate(out, quick=True, progress=False, workers=2)


def test_quick_report_reproduces_the_committed_numbers(fresh):
    committed = json.loads((COMMITTED / "summary.json").read_text())
    diffs = compare_summaries(fresh[1], committed)
    assert not diffs, "regenerate with `r4pin report --quick`:\n" + "\n".join(diffs[:20])


def test_report_files_and_figures(fresh):
    out, summary = fresh
    text = (out / "report.md").read_text()
    for name in summary["figures"].values():
        assert (out / name).stat().st_size > 10_000, name
        assert f"]({name})" in text
    assert (out / "summary.json").exists() and (out / "timing.json").exists()
    # every run is saved with its configuration and reloads
    from r4pin import SimulationResult

    runs = sorted((out / "runs").glob("*.npz"))
    keys = set(summary["reproduction"])
    from r4pin.validation.runs import RunSpec

    keys |= {RunSpec.from_dict(row[c]["spec"]).key for row in summary["robustness"].values()
             for c in ("pid", "dual-space")}
    assert {p.stem for p in runs} == keys
    assert SimulationResult.load(runs[0]).metadata.status == "completed"


def test_compare_summaries_finds_changes():
    a = {"versions": {"r4pin": "1"}, "x": {"y": [1.0, 2.0], "z": "s"}}
    b = {"versions": {"r4pin": "2"}, "x": {"y": [1.0, 2.0 + 1e-3], "z": "s"}}
    assert compare_summaries(a, a) == []
    assert compare_summaries(a, b) == ["/x/y[1]: committed 2.001, fresh 2.0"]
    assert compare_summaries({"x": {}}, {"x": {"k": 1}}) == ["/x/k: missing from the fresh run"]
