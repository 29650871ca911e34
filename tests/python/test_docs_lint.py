"""The docs rules (tests/lint/docs.py): the repository follows them, and planted violations
(a broken link, a missing heading, a reference outside the repository, a figure in two files)
are refused with file:line."""
import subprocess
from pathlib import Path

from lintkit import plant, run_lint

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "tests" / "lint" / "docs.py"


def run(root: Path) -> subprocess.CompletedProcess:
    return run_lint(DOCS, root)


def test_the_repository_follows_the_rules():
    r = run(ROOT)
    assert r.returncode == 0, r.stderr
    assert "each figure in one place" in r.stdout


def test_links_to_files_and_headings_pass(tmp_path):
    plant(tmp_path, {"README.md": "See [the node](firmware/README.md#node-tsc_nodeh) and [here](#use).\n## Use\n",
                     "firmware/README.md": "# firmware\n## Node (`tsc_node.h`)\nThe step costs 1.0013x.\n"})
    r = run(tmp_path)
    assert r.returncode == 0, r.stderr


def test_a_broken_link_and_a_missing_heading_are_refused(tmp_path):
    plant(tmp_path, {"README.md": "intro\n[gone](host/README.md) and [where](tools/README.md#nowhere)\n",
                     "tools/README.md": "# tools\n"})
    r = run(tmp_path)
    assert r.returncode == 1
    assert "README.md:2: link to host/README.md: no such file" in r.stderr
    assert "README.md:2: link to tools/README.md#nowhere: no heading '#nowhere' in tools/README.md" in r.stderr


# Spelled in pieces so that this file does not itself break the rule it tests.
DESIGN, SHARED, ISSUE = "DESIGN" + " section", ".." + "/shared", "issue" + " 12"


def test_references_outside_the_repository_are_refused(tmp_path):
    plant(tmp_path, {"firmware/core/tsc_reg.h": f"/* as corrected in {DESIGN} 3 */\n",
                     "host/README.md": f"# host\nSee {SHARED}/notes for why.\nFixed in {ISSUE}.\n"})
    r = run(tmp_path)
    assert r.returncode == 1
    assert f"firmware/core/tsc_reg.h:1: refers outside the repository: '{DESIGN}'" in r.stderr
    assert f"host/README.md:2: refers outside the repository: '{SHARED}'" in r.stderr
    assert f"host/README.md:3: refers outside the repository: '{ISSUE}'" in r.stderr


def test_a_figure_in_two_files_is_refused_and_a_constant_is_not(tmp_path):
    plant(tmp_path, {"README.md": "# top\nH is 555.68 s; the ratio 0.30x; 2578.33 ticks a turn.\n",
                     "tests/demo/README.md": "# demo\n\nH 555.68 s, 0.30x of the budget, 2578.33 ticks.\n"})
    r = run(tmp_path)
    assert r.returncode == 1
    assert "figure 555.68 stands in 2 files (README.md, tests/demo/README.md)" in r.stderr
    assert "figure 0.30 stands in 2 files" in r.stderr
    assert "2578.33" not in r.stderr
    assert r.stderr.count("stands in") == 2, r.stderr
