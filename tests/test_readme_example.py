"""The README's Python example runs as written: every ```python block after a `<!-- tested -->` marker.

Each block is executed from the repository root in a fresh interpreter, as a reader pasting it would
run it; what it prints must be the explanation sentence and a found mailbox, and the README must
open with the two commands a fresh machine needs.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
TESTED = re.compile(r"<!-- tested -->\s*```python\n(.*?)```", re.S)


def marked_blocks(text: str) -> list[str]:
    """The python code blocks of `text` marked `<!-- tested -->`, in order."""
    return TESTED.findall(text)


def test_readme_starts_with_make_demo_and_make_test():
    lines = README.read_text().splitlines()
    fence = lines.index("```")
    assert lines[fence + 1:fence + 4] == ["make demo", "make test", "```"]
    assert fence <= 3, "the two commands come first"


def test_readme_is_a_short_guide_linking_the_architecture():
    text = README.read_text()
    assert len(text.splitlines()) <= 250
    assert "(docs/architecture.md)" in text
    for link in re.findall(r"\]\(((?:docs|mission_files)/[^)#]+)\)", text):
        assert (ROOT / link).exists(), f"README links {link}, which does not exist"


def test_readme_python_example_runs_and_explains_a_decision():
    blocks = marked_blocks(README.read_text())
    assert blocks, "the README has no <!-- tested --> python block"
    for code in blocks:
        done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=240)
        assert done.returncode == 0, done.stderr[-2000:]
        lines = [line for line in done.stdout.splitlines() if line.strip()]
        assert len(lines) == 2, done.stdout
        sentence, outcome = lines
        # The paper's sentence: the chosen move and a success probability for it, in percent.
        assert sentence.startswith("I moved ") and re.search(r"success probability of \d{1,3} %", sentence), sentence
        found = re.fullmatch(r"found: (True|False), steps: (\d+), return: (-?\d+\.\d)", outcome)
        assert found, outcome
        # The shipped episodic agent finds this mailbox within the 150-step limit; a find pays 100.9.
        assert found.group(1) == "True" and 1 <= int(found.group(2)) < 150 and float(found.group(3)) > 90, outcome
