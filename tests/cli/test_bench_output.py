"""Benchmarks write their reports to an untracked folder unless asked to update the committed reference."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import REPO

BENCH = REPO / "bench"
SCRIPTS = sorted(BENCH.glob("bench_*.py"))


def load_script(script: Path, monkeypatch, **env: str):
    """A benchmark script imported as ``python bench/<script>`` would run it (not its main), ``env`` set."""
    monkeypatch.delenv("UPDATE_REFERENCE", raising=False)
    monkeypatch.delenv("BENCH_OUT_DIR", raising=False)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    monkeypatch.syspath_prepend(str(BENCH))  # what running `python bench/<script>` puts first
    monkeypatch.delitem(sys.modules, "report_path", raising=False)
    spec = importlib.util.spec_from_file_location(f"_bench_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def report_paths(script: Path, monkeypatch, **env: str) -> list[Path]:
    """The report files a benchmark script names at module level."""
    module = load_script(script, monkeypatch, **env)
    return [v for v in vars(module).values() if isinstance(v, Path) and v.suffix == ".md"]


def git_ignores(path: Path) -> bool:
    return subprocess.run(["git", "check-ignore", "-q", str(path)], cwd=REPO).returncode == 0


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_bench_report_is_untracked_by_default(script, monkeypatch):
    module = load_script(script, monkeypatch)
    assert getattr(module, "report_path", None) is sys.modules["report_path"].report_path, \
        f"{script.name} does not write through bench/report_path.py"
    paths = report_paths(script, monkeypatch)
    for path in paths:
        assert not path.resolve().is_relative_to((BENCH / "results").resolve()), path
        if (REPO / ".git").exists():
            assert git_ignores(path), f"{path} would show up in git status"


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_update_reference_writes_the_committed_results(script, monkeypatch):
    for path in report_paths(script, monkeypatch, UPDATE_REFERENCE="1"):
        assert path.resolve().parent == (BENCH / "results").resolve()


def test_bench_out_dir_names_another_folder(tmp_path, monkeypatch):
    for script in SCRIPTS:
        for path in report_paths(script, monkeypatch, BENCH_OUT_DIR=str(tmp_path)):
            assert path.parent == tmp_path


def test_report_path_default_is_ignored_and_reference_on_request(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))
    monkeypatch.delitem(sys.modules, "report_path", raising=False)
    monkeypatch.delenv("BENCH_OUT_DIR", raising=False)
    from report_path import report_path

    monkeypatch.delenv("UPDATE_REFERENCE", raising=False)
    scratch = report_path("any.md")
    assert not scratch.resolve().is_relative_to((BENCH / "results").resolve())
    if (REPO / ".git").exists():
        assert git_ignores(scratch)
    monkeypatch.setenv("UPDATE_REFERENCE", "1")
    assert report_path("any.md").resolve() == (BENCH / "results" / "any.md").resolve()
