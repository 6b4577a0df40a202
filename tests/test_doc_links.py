"""Every relative link and image in the project's Markdown (README, docs/, the shipped reports under
docs/figures/) points at a file that exists: a user following one never lands on nothing."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FILES = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])


def _relative_targets(path: Path):
    text = re.sub(r"`[^`\n]*`", "", path.read_text(encoding="utf-8"))  # code spans are not links
    for target in LINK.findall(text):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue  # web links and anchors
        yield target.split("#", 1)[0]


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path):
    missing = [t for t in _relative_targets(path) if t and not (path.parent / t).exists()]
    assert not missing, f"{path.relative_to(ROOT)}: dead links {missing}"


def test_the_check_finds_a_dead_link(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("see [the table](missing.md#top), ![fig](a.png), [web](https://x.org), `[code](no.md)`\n")
    (tmp_path / "a.png").write_bytes(b"")
    assert [t for t in _relative_targets(page) if not (tmp_path / t).exists()] == ["missing.md"]
