"""The package's documents are in the tree, and what the code cites of them exists.

Docstrings and comments cite ``docs/algorithm.md`` (and the other documents under
``docs/``) by numbered section, e.g. ``docs/algorithm.md §2.4``. Every such citation in
``src/`` must name a section that the document has, and nothing may cite a document that
is not in the repository ("spec §...", ``ALGORITHM.md``, ``DESIGN.md``).
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "src" / "ba2c").rglob("*.py"))
#: The prose documents (the run results under docs/results/ are generated, not cited).
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
ALGORITHM = "docs/algorithm.md"

#: A numbered heading: ``## 2. BA2C`` is section "2", ``### 2.4 TD targets`` is "2.4".
HEADING = re.compile(r"^#{2,4} (\d+(?:\.\d+)*)\.? ", re.MULTILINE)
_REF = r"§\d+(?:\.\d+)*"
#: A document under docs/ and the sections cited right after it: ``§2.4``, ``§2.3-§2.6``,
#: ``§3, §8``, ``§2-4`` (a range of chapters), ``§1.4 and §1.6``.
CITATION = re.compile(
    rf"(docs/[\w/.-]+?\.md)(?:,?\s+({_REF}(?:\s*(?:,|-|and)\s*(?:{_REF}|\d+(?:\.\d+)*))*))?"
)
#: Citations of documents that are not in the repository.
FORBIDDEN = {
    "a specification section ('spec §')": re.compile(r"\bspec\b\W{0,3}§", re.IGNORECASE),
    "ALGORITHM.md": re.compile(r"ALGORITHM\.md"),
    "DESIGN.md": re.compile(r"DESIGN\.md"),
}


@functools.cache
def sections(document: Path) -> tuple[str, ...]:
    """The numbers of a document's numbered headings, in order."""
    return tuple(HEADING.findall(document.read_text(encoding="utf-8")))


def citations(text: str) -> list[tuple[str, list[str], int]]:
    """``(document, cited section numbers, offset)`` of every citation of a document under
    ``docs/`` in ``text``; the numbers are empty for a document named without a section."""
    found = []
    for match in CITATION.finditer(text):
        numbers = re.findall(r"\d+(?:\.\d+)*", match.group(2) or "")
        found.append((match.group(1), numbers, match.start()))
    return found


def problems(path: Path, text: str, in_source: bool = True) -> list[str]:
    """What is wrong with the citations in one file: each as ``path:line: what``. In the
    source a mention of the algorithm document must name its section; a document may link
    to it as a whole."""
    found = []

    def where(offset: int) -> str:
        return f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, offset) + 1}"

    for what, pattern in FORBIDDEN.items():
        for match in pattern.finditer(text):
            found.append(
                f"{where(match.start())}: cites {what}, which is not in the repository; "
                f"cite a section of {ALGORITHM} instead"
            )
    for document, numbers, offset in citations(text):
        target = ROOT / document
        if not target.is_file():
            found.append(f"{where(offset)}: cites {document}, which does not exist")
            continue
        if in_source and document == ALGORITHM and not numbers:
            found.append(f"{where(offset)}: cites {ALGORITHM} without a section (§N.M)")
        missing = [n for n in numbers if n not in sections(target)]
        if missing:
            found.append(
                f"{where(offset)}: cites {document} §{', §'.join(missing)}, "
                "which the document does not have"
            )
    return found


def test_every_cited_section_exists():
    found = [line for path in SOURCES for line in problems(path, path.read_text("utf-8"))]
    found += [
        line
        for path in DOCUMENTS
        for line in problems(path, path.read_text("utf-8"), in_source=False)
    ]
    assert not found, "\n".join(found)


def test_the_source_cites_the_algorithm_document_throughout():
    cited = {
        number
        for path in SOURCES
        for document, numbers, _ in citations(path.read_text("utf-8"))
        if document == ALGORITHM
        for number in numbers
    }
    # BA2C's steps, the FG-BNN's factors and the differences are cited where implemented.
    assert {"1.5", "1.6", "1.8", "2.4", "2.6", "3.1", "5.2"} <= cited, sorted(cited)


def test_the_checker_catches_what_it_should():
    path = ROOT / "src" / "ba2c" / "example.py"
    text = (
        '"""See docs/algorithm.md §2.4 and §9.7, spec §2 step 4 and DESIGN.md.\n'
        "The curve: docs/algorithm.md.\n"
        'Design: docs/missing.md §1."""\n'
    )
    found = problems(path, text)
    assert any("§9.7, which the document does not have" in line for line in found), found
    assert not any("§2.4" in line for line in found), found
    assert any("'spec §'" in line and line.startswith("src/ba2c/example.py:1:") for line in found)
    assert any("DESIGN.md, which is not" in line for line in found), found
    assert any(":2: cites docs/algorithm.md without a section" in line for line in found), found
    assert any(":3: cites docs/missing.md, which does not exist" in line for line in found)
    assert citations("docs/algorithm.md §2.3-§2.6: steps 1, 4") == [
        ("docs/algorithm.md", ["2.3", "2.6"], 0)
    ]
    assert citations("(docs/offpolicy.md §2-4)")[0][1] == ["2", "4"]


def test_sections_are_numbered_in_order_without_gaps():
    """Stable numbers: each chapter's sections run 1, 2, 3, ... under their chapter, so a
    section is appended, never inserted or renumbered (a citation would then point
    elsewhere)."""
    numbers = list(sections(ROOT / ALGORITHM))
    assert numbers[0] == "1", numbers
    previous = [0]
    for number in numbers:
        parts = [int(p) for p in number.split(".")]
        depth = len(parts)
        last = previous[depth - 1] + 1 if depth <= len(previous) else 1
        expected = [*previous[: depth - 1], last]
        assert parts == expected, f"section {number} follows {'.'.join(map(str, previous))}"
        previous = parts


#: Wall-clock figures ("0.1 ms", "2.9 ms", "10x faster") go stale as the code and the
#: machines change: they belong in what a benchmark prints, and docs cite the benchmark.
TIMING = re.compile(
    r"\d(?:\.\d+)?\s?(?:ms|µs|us|ns)\b|\d(?:\.\d+)?\s?x (?:faster|slower)|"
    r"times (?:faster|slower)",
    re.IGNORECASE,
)


def test_no_timings_in_docstrings_comments_or_help():
    found = [
        f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, match.start()) + 1}: {match.group()!r}"
        for path in SOURCES
        for text in [path.read_text("utf-8")]
        for match in TIMING.finditer(text)
    ]
    assert not found, "measured figures in the source (move them to a benchmark):\n" + "\n".join(
        found
    )
    assert TIMING.search("costs about 0.1 ms per call") and TIMING.search("ten times slower")
