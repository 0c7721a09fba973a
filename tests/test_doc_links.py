"""Every relative link in the project's Markdown resolves: files exist, and `#anchors` name a heading of the
target as GitHub slugs it (lower case, punctuation but `-` and `_` dropped, spaces to `-`, repeats numbered).
RESULTS.md's summary links into its sections; a renamed heading must not leave a dead link behind."""

import re
import unicodedata
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted(
    p for p in [*ROOT.glob("*.md"), *ROOT.glob("docs/*.md"), *ROOT.glob("results/**/*.md"), *ROOT.glob("examples/**/*.md")]
)


def github_slugs(text: str) -> set[str]:
    out, seen, fence = set(), {}, False
    for line in text.splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fence = not fence
        if fence:
            continue
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        h = re.sub(r"<[^>]+>", "", m.group(1))
        h = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", h).replace("`", "").replace("*", "")
        s = "".join(ch for ch in h.strip().lower() if ch in " -" or unicodedata.category(ch)[0] in "LNM"
                    or unicodedata.category(ch) == "Pc").replace(" ", "-")
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def test_the_slug_rule_on_known_github_anchors():
    text = "# Rheology at the paper's size: N = 1000 (paper: φ_J = 0.8221 ± 0.0017)\n## A\n## A\n"
    assert github_slugs(text) == {"rheology-at-the-papers-size-n--1000-paper-φ_j--08221--00017", "a", "a-1"}


@lru_cache(maxsize=None)
def _slugs_of(path: Path) -> frozenset[str]:
    return frozenset(github_slugs(path.read_text()))


def _links(md: Path):
    text = md.read_text()
    text = re.sub(r"^(```|~~~).*?^(```|~~~)", "", text, flags=re.S | re.M)  # no links inside code blocks
    for m in re.finditer(r"\]\(<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\)|(?:src|href)=\"([^\"]+)\"", text):
        target = m.group(1) or m.group(2)
        if not target.startswith(("http://", "https://", "mailto:")):
            yield target


@pytest.mark.parametrize("md", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(md):
    bad = []
    for target in _links(md):
        path, _, frag = target.partition("#")
        f = (md.parent / path) if path else md
        if path and not f.exists():
            bad.append(f"missing file: {target}")
        elif frag and f.suffix == ".md" and frag not in _slugs_of(f.resolve()):
            bad.append(f"missing anchor: {target}")
    assert not bad, "\n".join(bad)
