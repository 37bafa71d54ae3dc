"""Writing a benchmark's table into its docs page between two markers (the page keeps its own prose)."""

from __future__ import annotations

from pathlib import Path


def markers(name: str) -> tuple[str, str]:
    """The begin and end markers of bench `name` ("faults_links" -> <!-- bench:faults_links -->)."""
    return f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"


def write_between_markers(doc: Path, name: str, text: str, meta: str) -> None:
    """Replace what stands between bench `name`'s markers in `doc` with `meta` and `text`; no markers, no change."""
    if not doc.exists():
        return
    begin, end = markers(name)
    page = doc.read_text()
    if begin in page and end in page:
        head, rest = page.split(begin, 1)
        _, tail = rest.split(end, 1)
        doc.write_text(f"{head}{begin}\n{meta}\n\n{text}\n{end}{tail}")
