"""The repository stands on its own: its design doc is inside it and nothing points outside."""

from __future__ import annotations

import re
import subprocess

import pytest

from .conftest import REPO

DESIGN_MENTION = re.compile(r"(?<![\w/.])(?:[\w./]*/)?DESIGN\.md")
THIS_FILE = "tests/cli/test_repository.py"  # names what it looks for
MARKDOWN_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def tracked_text_files() -> list[str]:
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    names = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout.decode()
    return [n for n in names.split("\0") if n.endswith((".py", ".md", ".toml", ".yml", ".json5", ".sh"))
            and (REPO / n).is_file() and n != THIS_FILE]


def test_every_design_reference_is_the_one_in_docs():
    wrong = []
    for name in tracked_text_files():
        for mention in DESIGN_MENTION.findall((REPO / name).read_text(errors="replace")):
            if mention != "docs/DESIGN.md":
                wrong.append(f"{name}: {mention}")
    assert (REPO / "docs" / "DESIGN.md").is_file()
    assert wrong == []


def test_nothing_points_outside_the_repository():
    sibling = "/".join(("..", "shared"))   # spelt in parts so this file does not name it itself
    outside = [name for name in tracked_text_files() if sibling in (REPO / name).read_text(errors="replace")]
    assert outside == []


@pytest.mark.parametrize("page", ["README.md", "docs/DESIGN.md"])
def test_relative_links_resolve(page):
    text = (REPO / page).read_text()
    targets = [t for t in MARKDOWN_LINK.findall(text) if "://" not in t]
    missing = [t for t in targets if not ((REPO / page).parent / t).exists()]
    assert missing == []


GENERIC_IMPORT = re.compile(r"^\s*(?:from|import)\s+(common|services)\b", re.M)


def test_code_imports_the_shared_folders_through_the_package():
    """`common/` and `services/` are imported as `zgrasp.common` and `zgrasp.services` (links in
    `zgrasp/`), the names the wheel installs; a bare `import common` works only inside the tree."""
    bare = [f"{name}: {m.group(0).strip()}" for name in tracked_text_files() if name.endswith((".py", ".md"))
            for m in GENERIC_IMPORT.finditer((REPO / name).read_text(errors="replace"))]
    assert bare == []
