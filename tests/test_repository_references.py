"""Every file a tracked file points a reader to is in the repository.

A clone must be self-explanatory: a docstring, comment or doc that sends the reader to a file the
repository does not hold (an internal notes file, a path that moved) is a dead end. Two kinds of
reference are checked in every tracked text file: a Markdown file name (``README.md``,
``docs/design.md``, ``DESIGN.md``), and a path that starts with one of the repository's own
top-level folders (``rllib_prefvec/...``, ``docs/...``). Paths into other projects (the authors'
``model_prefvec/model.py``, RLlib's ``rllib/algorithms/dqn/``) start elsewhere and are not checked.
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
OWN_FOLDERS = ("rllib_prefvec", "baselines", "benchmarks", "tuned_examples", "docs", "tests", ".ci")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".cfg", ".ini", ".yaml", ".yml", ""}

# Files the project's commands write into a results folder, named in their docs and tests: the
# reproduce script's table and `prefvec report`'s per-env tables.
GENERATED = {"table.md", "gridworld.md", "intersection.md", "merge.md"}

MARKDOWN_NAME = re.compile(r"(?<![\w./-])([\w./-]*[A-Za-z0-9_-]\.md)\b")
OWN_PATH = re.compile(r"(?<![\w./-])((?:%s)/[\w./-]*[\w-])" % "|".join(re.escape(f) for f in OWN_FOLDERS))


def tracked_paths() -> list[Path]:
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [ROOT / line for line in listed.stdout.splitlines()]


TRACKED = set(tracked_paths())
TRACKED_FOLDERS = {folder for path in TRACKED for folder in path.parents}


def tracked_text_files() -> list[Path]:
    return sorted(p for p in TRACKED if p.is_file() and (p.suffix in TEXT_SUFFIXES or p.name == "Makefile"))


def references(text: str) -> set[str]:
    """The repository paths ``text`` names: Markdown file names and paths in the own folders."""
    found = set(MARKDOWN_NAME.findall(text)) | set(OWN_PATH.findall(text))
    # A trailing '.' ends a sentence, not a path; "<storage>/table.md" is an output, not a file here.
    return {ref.rstrip(".") for ref in found if not ref.startswith("/") and ref not in GENERATED}


def exists(reference: str, referrer: Path) -> bool:
    """Whether ``reference`` names a tracked file or folder from the root, beside ``referrer``, or by name.

    Only tracked files count: a results folder left in a checkout is not in a fresh clone.
    """
    for candidate in (ROOT / reference, referrer.parent / reference):
        candidate = Path(os.path.normpath(candidate))
        if candidate in TRACKED or candidate in TRACKED_FOLDERS:
            return True
    if "/" not in reference:  # a bare name such as "README.md" may sit in any folder
        return any(path.name == reference for path in TRACKED)
    return False


def test_the_scanner_finds_and_rejects_a_missing_notes_file(tmp_path):
    text = "see DESIGN.md §3, docs/design.md and rllib_prefvec/no_such_module.py; not model_prefvec/model.py."
    refs = references(text)
    assert refs == {"DESIGN.md", "docs/design.md", "rllib_prefvec/no_such_module.py"}
    referrer = ROOT / "README.md"
    assert not exists("DESIGN.md", referrer)
    assert not exists("rllib_prefvec/no_such_module.py", referrer)
    assert exists("docs/design.md", referrer)


@pytest.mark.parametrize("path", tracked_text_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_tracked_file_names_a_missing_file(path):
    if path == Path(__file__).resolve():
        pytest.skip("this file names missing files on purpose")
    missing = sorted(ref for ref in references(path.read_text(errors="replace")) if not exists(ref, path))
    assert not missing, f"{path.relative_to(ROOT)} refers to files the repository does not hold: {missing}"


def test_readme_links_the_design_notes():
    assert "docs/design.md" in (ROOT / "README.md").read_text()


DESIGN_SECTION = re.compile(r'docs/design\.md(?:, | \()"([^"]+)"')


def test_every_quoted_section_of_the_design_notes_is_a_heading_there():
    headings = [line.lstrip("#").strip() for line in (ROOT / "docs" / "design.md").read_text().splitlines()
                if line.startswith("## ")]
    assert DESIGN_SECTION.findall('see docs/design.md, "Env contract" and docs/design.md ("Missing")') == [
        "Env contract", "Missing"]
    unknown = sorted({(str(path.relative_to(ROOT)), section) for path in tracked_text_files()
                      for section in DESIGN_SECTION.findall(path.read_text(errors="replace"))
                      if path != Path(__file__).resolve() and not any(h.startswith(section) for h in headings)})
    assert not unknown, f"sections quoted but not in docs/design.md: {unknown}"
