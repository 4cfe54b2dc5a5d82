"""The docs cannot drift from the code: every command quoted in README.md and docs/*.md names an
existing module, script, make target or ROS executable, and every long option it passes is one
that program accepts (its source holds the option's string, as argparse's add_argument does).
Relative links and quoted repository paths name files that exist.

Commands are found in fenced code blocks and in inline code spans: `python -m MODULE ...`,
`python PATH.py ...`, `torchrun ... -m MODULE ...`, `make TARGET`, `ros2 run PKG EXE ...`.
Nothing is run, so the test is cheap.
"""
import ast
import importlib.util
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE_ROOTS = {
    "anymal_prior_training": ROOT / "training" / "anymal_prior_training",
    "anymal_prior_sim": ROOT / "src" / "anymal_prior_sim" / "anymal_prior_sim",
    "anymal_prior_policy": ROOT / "src" / "anymal_prior_policy" / "anymal_prior_policy",
}
# Docs that other work adds; links to them are not checked until they exist.
PENDING_DOCS = {"docs/ros.md", "docs/faults.md"}
# Options that no program here defines: ROS's own, and what follows `--`.
ROS_ARGS = ("--ros-args", "--params-file")


def doc_files():
    return [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))


def code_texts(text):
    """Lines of fenced code blocks (continuations joined) and inline code spans."""
    out = []
    fences = re.findall(r"^```[^\n]*\n(.*?)^```", text, flags=re.S | re.M)
    for block in fences:
        out.extend(block.replace("\\\n", " ").splitlines())
    rest = re.sub(r"^```[^\n]*\n.*?^```", "", text, flags=re.S | re.M)
    out.extend(span.replace("\n", " ") for span in re.findall(r"`([^`]+)`", rest))
    return out


def commands(text):
    """(kind, name, argv) of every command quoted in a doc."""
    found = []
    for line in code_texts(text):
        if "$(" in line:
            continue
        line = line.split(" #")[0]
        for seg in re.split(r"&&|\|\||;|\|", line):
            words = seg.split()
            for i, w in enumerate(words):
                if w in ("python", "python3") and i + 1 < len(words):
                    if words[i + 1] == "-m" and i + 2 < len(words):
                        found.append(("module", words[i + 2], words[i + 3:]))
                    elif words[i + 1].endswith(".py"):
                        found.append(("script", words[i + 1], words[i + 2:]))
                elif w == "torchrun" and "-m" in words[i:]:
                    j = words.index("-m", i)
                    if j + 1 < len(words):
                        found.append(("module", words[j + 1], words[j + 2:]))
                elif w == "make" and i + 1 < len(words) and re.fullmatch(r"[a-z][\w-]*", words[i + 1]):
                    found.append(("make", words[i + 1], []))
                elif w == "ros2" and words[i + 1:i + 2] == ["run"] and i + 3 < len(words):
                    found.append(("ros2", f"{words[i + 2]} {words[i + 3]}", words[i + 4:]))
    return found


def long_options(argv):
    opts = []
    for a in argv:
        if a == "--" or a in ROS_ARGS:
            break
        for m in re.finditer(r"(?<![\w-])(--[a-z][a-z0-9-]*)", a):
            opts.append(m.group(1))
    return opts


def module_file(name):
    top = name.split(".")[0]
    if top in PACKAGE_ROOTS:
        base = PACKAGE_ROOTS[top].joinpath(*name.split(".")[1:])
        for cand in (base.with_suffix(".py"), base / "__main__.py", base / "__init__.py"):
            if cand.is_file():
                return cand
        return None
    return "external" if importlib.util.find_spec(top) is not None else None


def imported_package_files(path):
    """The package's own modules a source file imports (where shared parsers live)."""
    files = [path]
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.ImportFrom) and (node.module or node.level):
            mod = node.module or ""
            if node.level:
                parts = path.relative_to(PACKAGE_ROOTS[_top_of(path)].parent).with_suffix("").parts
                pkg = ".".join(parts[:-node.level])
                mod = f"{pkg}.{mod}" if mod else pkg
            names = [mod] + [f"{mod}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for n in names:
            if n.split(".")[0] in PACKAGE_ROOTS:
                f = module_file(n)
                if isinstance(f, pathlib.Path) and f not in files:
                    files.append(f)
    return files


def _top_of(path):
    for top, root in PACKAGE_ROOTS.items():
        if root in path.parents:
            return top
    raise KeyError(path)


def accepted(files, opt):
    return any(re.search(rf"""["']{re.escape(opt)}["'=]""", f.read_text()) for f in files)


def make_targets():
    text = (ROOT / "Makefile").read_text()
    return set(re.findall(r"^([A-Za-z][\w-]*):", text, flags=re.M))


def ros_executables():
    exes = {}
    for setup in (ROOT / "src").glob("*/setup.py"):
        pkg = setup.parent.name
        for exe, target in re.findall(r'"(\w+)\s*=\s*([\w.]+):\w+"', setup.read_text()):
            exes[f"{pkg} {exe}"] = target
    return exes


ALL = [(doc, cmd) for doc in doc_files() for cmd in commands(doc.read_text())]


def test_docs_quote_commands():
    assert len(ALL) > 20, "the command finder found almost nothing: is it broken?"


@pytest.mark.parametrize("doc,cmd", ALL, ids=[f"{d.name}:{c[0]}:{c[1]}" for d, c in ALL])
def test_command_exists_with_its_options(doc, cmd):
    kind, name, argv = cmd
    where = doc.relative_to(ROOT)
    if re.search(r"\b[A-Z]{2,}\b|<", name):
        pytest.skip(f"{name}: a placeholder, not a command")
    if kind == "make":
        assert name in make_targets(), f"{where}: `make {name}`: no such target in the Makefile"
        return
    if kind == "module":
        f = module_file(name)
        assert f is not None, f"{where}: `python -m {name}`: no such module"
        if f == "external":
            return
        files = imported_package_files(f)
    elif kind == "script":
        f = ROOT / name
        assert f.is_file(), f"{where}: `python {name}`: no such script"
        files = [f]
    else:
        exes = ros_executables()
        assert name in exes, f"{where}: `ros2 run {name}`: no such entry point in src/*/setup.py"
        f = module_file(exes[name])
        assert isinstance(f, pathlib.Path), f"{where}: `ros2 run {name}`: {exes[name]} not found"
        files = imported_package_files(f)
    if argv and not argv[0].startswith("-") and any("add_subparsers" in f.read_text() for f in files):
        assert accepted(files, argv[0].strip("`")), f"{where}: `{name}` has no subcommand {argv[0]}"
    for opt in long_options(argv):
        assert accepted(files, opt), f"{where}: `{name}` does not accept {opt}"


def links(text):
    """(path, anchor) of every relative link; path "" for a link within the page."""
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if not re.match(r"[a-z]+:", target):
            path, _, anchor = target.partition("#")
            yield path, anchor


def anchors(md):
    """GitHub's heading anchors of a markdown file."""
    out = set()
    for h in re.findall(r"^#+\s+(.*)$", re.sub(r"^```.*?^```", "", md, flags=re.S | re.M), flags=re.M):
        out.add(re.sub(r"[^a-z0-9 _-]", "", h.strip().lower()).replace(" ", "-"))
    return out


def quoted_paths(text):
    """Repository paths quoted in code spans (generated folders such as runs/ are not checked)."""
    for span in re.findall(r"`([^`\n]+)`", text):
        for word in span.split():
            if re.fullmatch(r"(src|training|tests|scripts|docs)/[\w./+-]*", word) and not re.search(r"[A-Z]{2,}|_N\b|\.\.\.", word):
                yield word.rstrip(".,")


@pytest.mark.parametrize("doc", doc_files(), ids=lambda d: d.name)
def test_links_and_paths_exist(doc):
    text = doc.read_text()
    missing = []
    for target, anchor in links(text):
        path = (doc.parent / target).resolve() if target else doc
        rel = path.relative_to(ROOT).as_posix() if ROOT in path.parents else target
        if not path.exists():
            if rel not in PENDING_DOCS:
                missing.append(f"link {target}")
        elif anchor and path.suffix == ".md" and anchor not in anchors(path.read_text()):
            missing.append(f"link {target}#{anchor}")
    for p in quoted_paths(text):
        if not (ROOT / p).exists() and p not in PENDING_DOCS:
            missing.append(f"path {p}")
    assert not missing, f"{doc.relative_to(ROOT)}: {missing}"


def test_readme_is_short():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n < 250, f"README.md has {n} lines; reference material belongs in docs/"


SESSION_WORDS = re.compile(
    r"(first|second|third|[a-z]+th|[0-9]+(st|nd|rd|th)|this|last|next|earlier|later) sessions?|sessions? [0-9]+",
    re.I)


def test_docs_tell_no_session_history():
    files = doc_files() + [ROOT / "CHANGELOG.md"] + sorted((ROOT / "training" / "artifacts").glob("*/LINEAGE.md"))
    bad = [f"{f.relative_to(ROOT)}:{i}" for f in files if f.exists()
           for i, line in enumerate(f.read_text().splitlines(), 1) if SESSION_WORDS.search(line)]
    assert not bad, f"work-session history in the docs: {bad}"
