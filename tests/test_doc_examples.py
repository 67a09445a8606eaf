"""Every python block of the documentation runs as it is written.

The pages are ``README.md``, every ``docs/*.md`` and ``bench/README.md``. Each fenced
```` ```python ```` block is one test case, named by its page and the line of its opening fence
(e.g. ``docs/OWN_ROBOT.md:50``): it is executed as a script (a fresh namespace whose
``__name__`` is ``"__main__"``) in an empty temporary working directory that holds only the
user's files the examples name, ``my_arm.urdf`` and ``my_demos.npz``: copies of the example arm
(``models/arm3/arm3.urdf``, which references no other file) and of its demonstrations
(``drake_dmp/data/arm3_demos.npz``). Anything else a block needs, it makes in its first lines.

Blocks that are not meant to run (shell commands, output, a script for a SLURM cluster, a
Meshcat server) are fenced as ``bash``, ``console``, ``text`` or ``yaml``; every fence must have
one of those tags or ``python``, so a block cannot drop out of this test by losing its tag.
"""

import re
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md")), REPO / "bench" / "README.md"]
LANGUAGES = {"python", "bash", "text", "yaml", "console"}
#: The python blocks there are today (README 1, LIBRARY 1, OWN_ROBOT 1, ANALYSIS 1, CLUSTER 1):
#: finding fewer means the parser or a page lost some.
MIN_PYTHON_BLOCKS = 5
#: The pages whose examples are the user's entry points: each must keep a python block.
PAGES_WITH_EXAMPLES = ("README.md", "docs/LIBRARY.md", "docs/OWN_ROBOT.md", "docs/ANALYSIS.md")
#: name in the working directory -> the shipped file it is a copy of.
USER_FILES = {
    "my_arm.urdf": REPO / "models" / "arm3" / "arm3.urdf",
    "my_demos.npz": REPO / "drake_dmp" / "data" / "arm3_demos.npz",
}
_FENCE = re.compile(r"^ {0,3}(?P<fence>`{3,}|~{3,})\s*(?P<info>.*?)\s*$")


def fenced_blocks(path: Path) -> list[tuple[int, str, str]]:
    """(line of the opening fence, language tag, code) of every fenced block of a markdown page."""
    blocks, opened = [], None
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        match = _FENCE.match(line)
        if opened is None:
            if match:
                opened = (number, match["fence"], match["info"].split()[0] if match["info"] else "", [])
        elif (match and not match["info"] and match["fence"][0] == opened[1][0]
              and len(match["fence"]) >= len(opened[1])):
            blocks.append((opened[0], opened[2], "\n".join(opened[3]) + "\n"))
            opened = None
        else:
            opened[3].append(line)
    if opened is not None:
        raise AssertionError(f"{path}:{opened[0]}: a fenced block is never closed")
    return blocks


def all_blocks() -> list[tuple[str, int, str, str]]:
    """(page relative to the repository, line, language, code) of every fenced block."""
    return [(str(page.relative_to(REPO)), line, language, code)
            for page in PAGES if page.is_file() for line, language, code in fenced_blocks(page)]


PYTHON_BLOCKS = [block for block in all_blocks() if block[2] == "python"]


def test_every_fenced_block_has_a_known_language():
    untagged = [f"{page}:{line} ({language or 'no tag'})" for page, line, language, _ in all_blocks()
                if language not in LANGUAGES]
    assert not untagged, ("fenced blocks need a language tag among " + ", ".join(sorted(LANGUAGES)) + ": "
                          + "; ".join(untagged))


def test_the_python_blocks_are_found():
    assert len(PYTHON_BLOCKS) >= MIN_PYTHON_BLOCKS, [f"{page}:{line}" for page, line, _, _ in PYTHON_BLOCKS]
    pages = {page for page, _, _, _ in PYTHON_BLOCKS}
    assert set(PAGES_WITH_EXAMPLES) <= pages, f"no python block in {sorted(set(PAGES_WITH_EXAMPLES) - pages)}"


def test_the_parser_reads_tags_lines_and_nested_fences(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("text\n```python\nx = 1\n```\n\n````text\n```python\nnot run\n```\n````\n```bash\nls\n```\n",
                    encoding="utf-8")
    assert fenced_blocks(page) == [(2, "python", "x = 1\n"), (6, "text", "```python\nnot run\n```\n"),
                                   (11, "bash", "ls\n")]
    page.write_text("```python\nx = 1\n", encoding="utf-8")
    with pytest.raises(AssertionError, match="never closed"):
        fenced_blocks(page)


@pytest.mark.parametrize("page, line, code", [(page, line, code) for page, line, _, code in PYTHON_BLOCKS],
                         ids=[f"{page}:{line}" for page, line, _, _ in PYTHON_BLOCKS])
def test_python_block_runs(page, line, code, tmp_path, monkeypatch):
    """The block runs as a script in an empty folder holding the user's files it names."""
    for name, source in USER_FILES.items():
        shutil.copy(source, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    # Padded so that a traceback names the page's own line numbers.
    compiled = compile("\n" * line + code, str(REPO / page), "exec")
    exec(compiled, {"__name__": "__main__", "__file__": str(REPO / page)})
