"""Every document the code cites is in the repository (a clone alone must be enough to follow a reference)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CITED = re.compile(r"(docs/[\w/.-]+\.md)(?: §(\d+))?")
SOURCES = ("ingress_addon", "tools", "benchmarks", "tests")


def _sources() -> list[Path]:
    files = [p for d in SOURCES for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".md", ".sh")]
    return files + [ROOT / "README.md"]


def test_no_reference_to_a_file_outside_the_repository():
    """METHOD.md lived beside the checkout, not in it: no file may point there."""
    offenders = [str(p.relative_to(ROOT)) for p in _sources()
                 if p.name != "test_docs.py" and "METHOD.md" in p.read_text(encoding="utf-8")]
    assert offenders == []


def test_every_cited_document_and_section_exists():
    cited = [(p, m.group(1), m.group(2)) for p in _sources()
             for m in CITED.finditer(p.read_text(encoding="utf-8"))]
    assert len(cited) >= 10, "the code cites the method page; this test must see those citations"
    for source, doc, section in cited:
        target = ROOT / doc
        assert target.is_file(), f"{source.relative_to(ROOT)} cites {doc}, which is not in the repository"
        if section:
            headings = re.findall(r"^## (\d+)\.", target.read_text(encoding="utf-8"), re.M)
            where = source.relative_to(ROOT)
            assert section in headings, f"{where} cites {doc} §{section}, which has no such section"
