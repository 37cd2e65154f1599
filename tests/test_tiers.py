"""The test tiers (tests/conftest.py) name real files, and the generated pages keep
their hand-written part."""

import json
from pathlib import Path

import conftest

HERE = Path(__file__).parent


def test_tier_lists_name_existing_test_files():
    names = {p.name for p in HERE.glob("test_*.py")}
    assert conftest.SYSTEM_FILES <= names and conftest.INTEGRATION_FILES <= names
    assert not conftest.SYSTEM_FILES & conftest.INTEGRATION_FILES
    assert conftest.tier("test_geometry.py", slow=False) == "unit"
    assert conftest.tier("test_dynamics.py", slow=True) == "system"
    assert conftest.tier("test_browser.py", slow=False) == "system"


def test_bench_report_rewrites_only_below_the_marker(tmp_path, capsys):
    """tgear bench --report: the page's text above the marker stays, the tables of the
    saved run replace what was below; a file that is not a bench JSON exits 2."""
    from tgear.bench.suite import machine_info
    from tgear.app.cli import BENCH_MARKER, main
    run = tmp_path / "bench.json"
    run.write_text(json.dumps({"machine": machine_info(), "taichi_init_s": 0.5, "repeats": 3,
                               "wall_s": 1.0}))
    page = tmp_path / "benchmarks.md"
    page.write_text(f"# Benchmarks\n\nhand-written\n\n{BENCH_MARKER}\n\nold tables\n")
    assert main(["bench", "--report", str(run), "--md", str(page)]) == 0
    text = page.read_text()
    assert text.startswith("# Benchmarks\n\nhand-written\n") and "old tables" not in text
    assert "Taichi init 0.50 s; medians of 3 repeats" in text
    (tmp_path / "bad.json").write_text("{")
    assert main(["bench", "--report", str(tmp_path / "bad.json")]) == 2
