"""The docs hold together: the README's test command is what CI runs, and every relative
link of the README and of docs/ points at a file that exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)\s]+)\)")

# Pages the README links that other branches write; checked once they exist (none now).
PENDING: set[str] = set()


def _ci_block() -> list[str]:
    """The lines of .ci/run after its marker "the README's test command"."""
    lines = (ROOT / ".ci/run").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if "the README's test command" in line)
    return [line for line in lines[start + 1 :] if line.strip()]


def _readme_blocks() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    return [[line for line in b.splitlines() if line.strip()] for b in blocks]


def test_the_readmes_test_command_is_what_ci_runs_verbatim():
    ci = _ci_block()
    assert ci and ci[-1].startswith(".venv/bin/pytest")
    matching = [b for b in _readme_blocks() if b[-len(ci) :] == ci]
    assert matching, f"no README bash block ends with .ci/run's lines {ci}"


def _links(page: Path) -> list[tuple[str, Path]]:
    out = []
    for target in LINK.findall(page.read_text()):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue  # a URL or an anchor on the same page
        path = (page.parent / target.split("#")[0]).resolve()
        out.append((target, path))
    return out


def test_every_relative_link_resolves():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    pending = {(ROOT / p).resolve() for p in PENDING}
    broken = [
        f"{page.relative_to(ROOT)}: ({target})"
        for page in pages
        for target, path in _links(page)
        if not path.exists() and path not in pending
    ]
    assert not broken, "broken links:\n" + "\n".join(broken)


def test_the_link_check_can_fail(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("[there](there.md) [web](https://example.org) [here](#top)\n")
    assert [t for t, p in _links(page) if not p.exists()] == ["there.md"]


def test_the_readme_and_the_spec_stay_short():
    """The README is for a newcomer (≤ 400 lines); algorithm.md's spec part, before the
    map of §10, too. The history belongs in docs/notes/."""
    assert len((ROOT / "README.md").read_text().splitlines()) <= 400
    spec = (ROOT / "docs/algorithm.md").read_text().split("\n## 10.")[0]
    assert len(spec.splitlines()) <= 400
