"""Every code block of README.md and docs/*.md is an examples/ file verbatim or is run, so none can drift.

A fenced block says what it is by its info string (the words after the opening fence):

- ```` ```python examples/tour.py ```` (any language, then a path under ``examples/``): the block is that
  file's text, exactly; ```` ```python examples/scene.py#bracket ```` is the part of the file between its lines
  ``# [docs:bracket]`` and ``# [docs:end]``;
- ```` ```sh ````: every command in it must exist, and is checked without being run: a ``make`` target of the
  Makefile, a ``demfem`` / ``python -m cases`` command line parsed by the command line's own argparse (its
  options included), ``python examples/<x>.py`` naming a file of the repository, ``python -m <module>`` an
  importable module; an environment assignment before a command (``NUMPY_MADVISE_HUGEPAGE=0 python ...``) and
  a comment after it are allowed;
- ```` ```python ```` without a file: executed. The Python blocks of one page run in order, in one namespace, in
  a temporary folder holding a link to ``examples/`` (a block may use what an earlier block of its page
  defined), so keep them small;
- ```` ```text ````: not code (a picture, a generated listing checked by its own test); skipped.

Any other block fails. ``docs/scene-keys.md`` is generated from the scene-file key listing in the code
(``workbench.scene.file``): ``.venv/bin/python tests/test_docs.py`` writes it (and copies each included
examples/ file into its blocks again), and a test fails when the committed page differs. The README's
example commands run in a copy of the repository's files (the last test).
"""

from __future__ import annotations

import argparse
import fcntl
import hashlib
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SCENE_KEYS = ROOT / "docs" / "scene-keys.md"
FENCE = re.compile(r"^(?P<indent> *)(?P<fence>```+|~~~+)(?P<info>.*)$")


@dataclass(frozen=True)
class Block:
    """A fenced code block: its page, the line its fence opens on (1-based), its info words, its text and how
    many lines it holds."""

    page: Path
    line: int
    info: tuple
    text: str
    size: int

    @property
    def lang(self) -> str:
        return self.info[0] if self.info else ""

    @property
    def file(self) -> str | None:
        """The examples/ file (``path`` or ``path#region``) the block includes, or None."""
        return next((w for w in self.info[1:] if w.startswith("examples/")), None)

    def __str__(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """Every fenced block of a Markdown page, in order."""
    out, lines = [], page.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, start, body = m["fence"], i + 1, []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i][len(m["indent"]):])
            i += 1
        out.append(Block(page, start, tuple(m["info"].split()), "\n".join(body) + "\n", len(body)))
        i += 1
    return out


ALL = [b for p in PAGES for b in blocks(p)]


def included_text(spec: str) -> str:
    """The text a block naming ``spec`` (``examples/x.py`` or ``examples/x.py#region``) must equal."""
    path, _, region = spec.partition("#")
    text = (ROOT / path).read_text()
    if not region:
        return text
    start, end = f"# [docs:{region}]", "# [docs:end]"
    lines = text.splitlines(keepends=True)
    first = next(k for k, s in enumerate(lines) if s.strip() == start)
    last = next(k for k in range(first + 1, len(lines)) if lines[k].strip() == end)
    return textwrap.dedent("".join(lines[first + 1:last]))


# -- the pages and their blocks -----------------------------------------------------------------------------
def test_the_manual_has_its_pages():
    names = {p.name for p in PAGES}
    for page in ("architecture", "scenes", "scene-keys", "python-api", "own-cases", "fem-reference",
                 "performance", "testing", "design-notes"):
        assert f"{page}.md" in names, page
    assert len((ROOT / "README.md").read_text().splitlines()) <= 260


def test_the_readme_lists_every_built_in_case():
    """The README's table of cases has one row per entry of cases/registry.py, in its order, each linking to
    the case's report."""
    from cases import registry

    rows = re.findall(r"^\| \[([\w-]+)\]\(reports/([\w-]+)/report\.md\) \|", (ROOT / "README.md").read_text(), re.M)
    assert [name for name, _ in rows] == list(registry.CASES)
    assert all(name == folder for name, folder in rows)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_relative_links_resolve(page):
    """Every relative link of a page names a file or folder of the repository."""
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
        if "://" not in target:
            assert (page.parent / target).exists(), f"{page.relative_to(ROOT)}: no {target}"


PACKAGES = ("common", "solvers", "materials", "dem", "fem_reference", "geometry", "workbench", "cases", "benchmarks")


def resolves(dotted: str) -> bool:
    """Whether ``pkg.module.name`` is an importable module or an attribute of one."""
    import importlib

    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for name in parts[k:]:
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


def prose(page: Path) -> str:
    """The page without its fenced blocks."""
    lines = page.read_text().splitlines()
    for block in blocks(page):
        for k in range(block.line - 1, block.line + block.size + 1):
            lines[k] = ""
    return "\n".join(lines)


def ignored(path: str) -> bool:
    """Whether git ignores ``path`` (a generated place, such as a report's cache: named, but not in a clone)."""
    return subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT).returncode == 0


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_named_modules_and_files_exist(page):
    """Every ``package.module.name`` and every repository path a page names in inline code exists, so that a
    module that moves takes its pages with it."""
    spans = re.findall(r"`([^`]+)`", prose(page))
    named = (re.match(rf"((?:{'|'.join(PACKAGES)})(?:\.\w+)+)(?:\(|$)", s) for s in spans)  # a name, or a call
    missing = [m[1] for m in named if m and not resolves(m[1])]
    paths = [s for s in spans if re.fullmatch(rf"(?:{'|'.join(PACKAGES)}|tests|examples|docs|reports)/[\w/.-]*", s)
             and "<" not in s]
    missing += [f for f in paths if not (ROOT / f).exists() and not ignored(f)]
    assert not missing, f"{page.relative_to(ROOT)} names what does not exist: {missing}"


@pytest.mark.parametrize("block", ALL, ids=str)
def test_every_block_is_tagged(block):
    assert block.lang in ("python", "sh", "text", "toml"), f"{block}: untagged or unknown block {block.info}"
    if block.lang == "toml":
        assert block.file, f"{block}: a TOML block must be an examples/ file (```toml examples/<x>.toml)"


@pytest.mark.parametrize("block", [b for b in ALL if b.file], ids=str)
def test_included_blocks_are_the_files(block):
    assert block.text == included_text(block.file), f"{block} differs from {block.file}"


# -- shell commands: each one exists ------------------------------------------------------------------------
def commands(block: Block) -> list[list[str]]:
    """The command lines of a ``sh`` block as words: comments and environment assignments dropped."""
    out = []
    for raw in block.text.replace("\\\n", " ").splitlines():
        words = shlex.split(raw, comments=True)
        while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", words[0]):
            words = words[1:]
        if words:
            out.append(words)
    return out


def make_targets() -> set[str]:
    from cases import registry

    phony = next(s for s in (ROOT / "Makefile").read_text().splitlines() if s.startswith(".PHONY:"))
    return {w for w in phony.split()[1:] if not w.startswith("$")} | set(registry.CASES)


class _Parsed(Exception):
    pass


def parse_cli(argv: list[str], monkeypatch) -> argparse.Namespace:
    """``argv`` parsed by the command line's own parser, the command not run (an error exits 2)."""
    from workbench import cli

    parse = argparse.ArgumentParser.parse_args

    def parse_and_stop(self, args=None, namespace=None):
        raise _Parsed(parse(self, args, namespace))

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_and_stop)
    monkeypatch.setenv("NUMPY_MADVISE_HUGEPAGE", os.environ.get("NUMPY_MADVISE_HUGEPAGE", "0"))
    with pytest.raises(_Parsed) as parsed:
        cli.main(argv)
    return parsed.value.args[0]


def is_python(word: str) -> bool:
    return word in ("python", "python3") or word.endswith("/python")


def check_command(words: list[str], monkeypatch, where) -> None:
    head, rest = words[0], words[1:]
    if head == "make":
        unknown = set(rest) - make_targets()
        assert rest and not unknown, f"{where}: no make target {sorted(unknown)}"
    elif head == "demfem" or head.endswith("/demfem"):
        parse_cli(rest, monkeypatch)
    elif is_python(head) and rest[:2] == ["-m", "cases"]:
        parse_cli(rest[2:], monkeypatch)
    elif is_python(head) and rest[:1] == ["-m"]:
        import importlib.util

        assert importlib.util.find_spec(rest[1]) is not None, f"{where}: no module {rest[1]}"
    elif is_python(head) and rest:
        assert (ROOT / rest[0]).is_file(), f"{where}: no file {rest[0]}"
    else:
        pytest.fail(f"{where}: a command the test does not know: {shlex.join(words)}")


@pytest.mark.parametrize("block", [b for b in ALL if b.lang == "sh"], ids=str)
def test_shell_commands_exist(block, monkeypatch):
    assert commands(block), f"{block}: an empty sh block"
    for words in commands(block):
        check_command(words, monkeypatch, block)


def test_a_wrong_command_is_caught(monkeypatch):
    """The checks above would see a misspelt option, subcommand, target or file."""
    for words in (["demfem", "run", "rod", "--sizez", "1000"], ["demfem", "runs", "rod"],
                  ["python", "-m", "cases", "run"]):
        with pytest.raises(SystemExit):
            check_command(words, monkeypatch, "test")
    for words in (["make", "reports"], ["python", "examples/none.py"], ["python", "-m", "benchmarks.none"]):
        with pytest.raises(AssertionError):
            check_command(words, monkeypatch, "test")


# -- Python blocks: executed, a page's blocks in order ------------------------------------------------------
RUN_PAGES = sorted({b.page for b in ALL if b.lang == "python" and not b.file})


@pytest.mark.parametrize("page", RUN_PAGES, ids=lambda p: p.name)
def test_python_blocks_run(page, tmp_path, monkeypatch):
    (tmp_path / "examples").symlink_to(ROOT / "examples")  # the blocks read examples/ as from the repository
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    for block in blocks(page):
        if block.lang == "python" and not block.file:
            exec(compile(block.text, str(block), "exec"), namespace)  # noqa: S102 - the page's own code


# -- the scene-key reference, generated from the code -------------------------------------------------------
def scene_keys_page() -> str:
    """docs/scene-keys.md: the scene-file key listing of ``workbench.scene.file``'s docstring, as a page."""
    from workbench.scene import file

    _, _, rest = file.__doc__.partition("::\n")
    lines = rest.splitlines()[1:]
    n = next((k for k, s in enumerate(lines) if s and not s.startswith("    ")), len(lines))
    listing = textwrap.dedent("\n".join(lines[:n])).strip("\n")
    after = " ".join(s.strip() for s in lines[n:] if s.strip())
    return (
        "# Scene-file keys\n\n"
        "<!-- generated from the docstring of workbench/scene/file.py by `.venv/bin/python tests/test_docs.py`;"
        " tests/test_docs.py fails when this page differs -->\n\n"
        "Every key of a scene file (TOML), in SI units with the unit in the key's name, its default in brackets. "
        "How a scene is declared and what it writes: [scenes.md](scenes.md); a complete file: "
        "[examples/bracket.toml](../examples/bracket.toml).\n\n"
        f"```text\n{listing}\n```\n\n{after}\n"
    )


def test_scene_keys_page_is_generated_from_the_code():
    assert SCENE_KEYS.read_text() == scene_keys_page(), (
        "docs/scene-keys.md differs from the key listing in workbench/scene/file.py: "
        "regenerate it with `.venv/bin/python tests/test_docs.py`")


# -- the README's example commands, in a copy of the repository ---------------------------------------------
QUICK = ["--sizes", "300", "--seeds", "1", "--models", "dem-laguerre", "--quiet"]


def copy_of_the_repository(to: Path) -> Path:
    """The repository's files as a clone of the next commit has them: tracked, or new and not ignored (their
    time stamps kept)."""
    names = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for name in filter(None, names):
        src = ROOT / name
        if src.is_file():  # a tracked file deleted in the working tree is not copied
            (to / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, to / name)
    return to


def example_runs() -> list[tuple[list[str], str]]:
    """The README's commands that run an example: (the command, the path its comment says it writes)."""
    out = []
    for block in blocks(ROOT / "README.md"):
        if block.lang != "sh":
            continue
        for raw in block.text.splitlines():
            words = shlex.split(raw, comments=True)
            if words and any(w.startswith("examples/") for w in words) and words[0] != "make":
                says = re.search(r"->\s*(\S+)", raw.partition("#")[2])
                out.append((words, says[1] if says else ""))
    return out


def test_the_readme_examples_run_from_a_copy(tmp_path):
    """Run as a user would, in a fresh copy of the repository's files (nothing ignored, nothing built: no
    caches, no reports' fields), each example command the README shows: a Python example as shown, a scene file
    through the command line with a small sweep; each must exit 0 and write what its comment says.

    The copy is made afresh each time at one place per checkout, so that numba's compiled kernels, cached
    outside it (``NUMBA_CACHE_DIR``, keyed by each source file's path and time stamp), are compiled once and
    not in every run."""
    runs = example_runs()
    assert any("examples/tour.py" in w for w, _ in runs) and any("examples/bracket.toml" in w for w, _ in runs)
    work = Path(tempfile.gettempdir()) / f"demfem-readme-{hashlib.sha1(str(ROOT).encode()).hexdigest()[:12]}"
    work.mkdir(exist_ok=True)
    with open(work / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one run at a time per checkout
        repo = work / "repo"
        shutil.rmtree(repo, ignore_errors=True)
        copy_of_the_repository(repo)
        env = {**os.environ, "PYTHONPATH": str(repo), "NUMPY_MADVISE_HUGEPAGE": "0",
               "NUMBA_CACHE_DIR": str(work / "numba-cache")}
        for words, says in runs:
            if words[0] == "demfem" or words[1:3] == ["-m", "cases"]:
                args = words[1:] if words[0] == "demfem" else words[3:]
                out = tmp_path / Path(args[1]).stem
                argv = [sys.executable, "-m", "cases", *args, *QUICK, "--out", str(out)]
                written = out.joinpath(*Path(says).parts[2:])  # reports/<name>/... is under --out
            else:
                argv = [sys.executable, *words[1:]]
                written = repo / says
            done = subprocess.run(argv, cwd=repo, env=env, capture_output=True, text=True, timeout=600)
            assert done.returncode == 0, f"{shlex.join(words)}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
            assert says and written.exists(), f"{shlex.join(words)} did not write {says}"


def with_files_included(page: Path) -> str:
    """The page's text with every block that names an examples/ file replaced by that file's text."""
    lines = page.read_text().splitlines(keepends=True)
    for block in reversed(blocks(page)):
        if block.file:
            indent = FENCE.match(lines[block.line - 1])["indent"]
            body = [indent + s if s.strip() else s for s in included_text(block.file).splitlines(keepends=True)]
            lines[block.line:block.line + block.size] = body
    return "".join(lines)


if __name__ == "__main__":  # regenerate the scene-key page and refresh the included examples
    SCENE_KEYS.write_text(scene_keys_page())
    for page in PAGES:
        page.write_text(with_files_included(page))
    print(f"wrote {SCENE_KEYS.relative_to(ROOT)}; refreshed the examples included in {len(PAGES)} pages")
