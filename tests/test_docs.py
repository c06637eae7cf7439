"""The documentation: it builds with ``mkdocs build --strict``, covers the public API, and its examples run.

* ``test_mkdocs_build_strict`` builds the site into a temporary directory (skipped when MkDocs, the
  Material theme, mkdocstrings or mkdocs-jupyter is not installed: ``pip install -e ".[test]"`` installs them).
* ``test_public_names_have_an_api_block`` (always) and ``test_public_names_are_rendered`` (after the
  build) check that every name in ``granular.__all__`` is documented on an API page.
* ``test_every_subpackage_has_an_api_page`` keeps the API reference in step with the package layout.
* ``test_docs_examples_run`` executes the ```python blocks of every page, in order, one namespace per
  page (a block preceded by ``<!-- docs-test: skip -->`` is not run, e.g. one importing a user's module);
  the how-to guides (``docs/how-to/``) are among them, and ``test_how_to_guides_end_with_their_check``
  makes sure each one runs the conformance check it promises.
* ``test_every_tutorial_is_in_the_nav``, ``test_tutorials_are_rendered`` and
  ``test_cli_reference_is_complete`` keep the Tutorials section and the generated CLI page in step with
  ``tutorials/`` and ``granular.experiments.cli.build_parser``; ``test_nav_leaves_out_missing_tutorials`` checks the
  hook that lets the nav name a tutorial before it is written.
* ``test_tutorial_pages_show_outputs_and_figures`` (no path of the build machine on them) and
  ``test_tutorial_pages_offer_the_notebook_and_the_script`` (the download line, a notebook with a
  kernelspec and the script's code) check the executed tutorials; ``test_no_page_counts_the_tutorials_wrongly``
  the prose about them.

The site is built once per test run by the ``site`` fixture of ``tests/conftest.py`` (shared with
``tests/test_site_browser.py``, which loads it in headless Chromium); without the docs tools it skips.
"""

from __future__ import annotations

import importlib.util
import inspect
import io
import re
from contextlib import redirect_stdout
from pathlib import Path

import pytest

import granular

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
API = DOCS / "api"
PAGES = sorted(p for p in DOCS.rglob("*.md") if "_ext" not in p.parts)

_DIRECTIVE = re.compile(r"^::: +([\w.]+)\s*$")
_FENCE = re.compile(r"^```python\s*$")
_SKIP = "<!-- docs-test: skip -->"


def _api_blocks() -> dict[str, list[tuple[str, bool]]]:
    """``{page: [(identifier, renders_members), ...]}`` for the ``:::`` blocks of the API pages."""
    out = {}
    for page in sorted(API.glob("*.md")):
        lines = page.read_text(encoding="utf-8").splitlines()
        blocks = []
        for k, line in enumerate(lines):
            m = _DIRECTIVE.match(line)
            if not m:
                continue
            options = []
            for nxt in lines[k + 1:]:
                if nxt.strip() and not nxt.startswith(" "):
                    break
                options.append(nxt.strip())
            blocks.append((m.group(1), "members: false" not in options))
        out[page.name] = blocks
    return out


def _documented_module(name: str) -> str | None:
    """The module that defines the public object ``granular.<name>`` (None for plain values)."""
    obj = getattr(granular, name)
    if inspect.isclass(obj) or inspect.isfunction(obj):
        return obj.__module__
    return None


# ---------------------------------------------------------------------------------------- coverage
def test_public_names_have_an_api_block():
    """Every public class and function is defined in a module rendered (with members) by a ``:::`` block."""
    rendered = {ident for blocks in _api_blocks().values() for ident, members in blocks if members}
    text = "\n".join(p.read_text(encoding="utf-8") for p in PAGES)
    missing = []
    for name in granular.__all__:
        module = _documented_module(name)
        if module is None:            # a plain value such as __version__: mentioned in the prose
            if f"granular.{name}" not in text:
                missing.append(f"granular.{name} (not mentioned on any page)")
            continue
        if module not in rendered:
            missing.append(f"{name} (defined in {module}, which no API page renders with '::: {module}')")
    assert not missing, "public names missing from the API reference: " + "; ".join(missing)


def test_every_subpackage_has_an_api_page():
    """Each subpackage (and each of its public submodules) appears in some ``:::`` block."""
    idents = {ident for blocks in _api_blocks().values() for ident, _ in blocks}
    pkg = Path(granular.__file__).parent
    expected = set()
    for init in pkg.glob("*/__init__.py"):
        sub = init.parent
        expected.add(f"granular.{sub.name}")
        expected |= {f"granular.{sub.name}.{f.stem}" for f in sub.glob("*.py") if not f.stem.startswith("_")}
    missing = sorted(expected - idents)
    assert not missing, f"modules without an API block (add '::: name' to a page in docs/api/): {missing}"


# ---------------------------------------------------------------------------------------- the build
# The ``site`` fixture (tests/conftest.py) builds the site once per test run, shared by the xdist workers.


def test_mkdocs_build_strict(site):
    out, proc = site
    log = (proc.stdout + proc.stderr)[-4000:]
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{log}"
    assert (out / "index.html").is_file() and (out / "api" / "simulation" / "index.html").is_file()


def test_public_names_are_rendered(site):
    """Every public class and function has its own anchor (``id="module.Name"``) on an API page."""
    out, proc = site
    if proc.returncode != 0:
        pytest.skip("the build failed (reported by test_mkdocs_build_strict)")
    html = "\n".join(p.read_text(encoding="utf-8") for p in (out / "api").rglob("*.html"))
    missing = [f"{module}.{name}" for name in granular.__all__
               if (module := _documented_module(name)) and f'id="{module}.{name}"' not in html]
    assert not missing, f"not rendered on any API page: {missing}"


# ---------------------------------------------------------------------------------------- examples
def _examples(page: Path) -> list[tuple[int, str]]:
    """``[(line, code)]`` of the runnable ```python blocks of a page."""
    lines = page.read_text(encoding="utf-8").splitlines()
    blocks, k = [], 0
    while k < len(lines):
        if _FENCE.match(lines[k]):
            skip = k > 0 and lines[k - 1].strip() == _SKIP
            start = k + 1
            k += 1
            while k < len(lines) and lines[k].strip() != "```":
                k += 1
            if not skip:
                blocks.append((start + 1, "\n".join(lines[start:k])))
        k += 1
    return blocks


@pytest.mark.parametrize("page", [p for p in PAGES if _examples(p)],
                         ids=lambda p: str(p.relative_to(DOCS)))
def test_docs_examples_run(page, tmp_path, monkeypatch):
    """The page's examples run top to bottom without error (their printed output is not compared)."""
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": f"docs_{page.stem.replace('-', '_')}"}
    for line, code in _examples(page):
        try:
            with redirect_stdout(io.StringIO()):
                exec(compile(code, f"{page.relative_to(ROOT)}:{line}", "exec"), namespace)
        except Exception as err:  # noqa: BLE001 - report which block failed
            raise AssertionError(f"the example at {page.relative_to(ROOT)}:{line} failed: "
                                 f"{type(err).__name__}: {err}") from err


# ---------------------------------------------------------------------------------------- how-to guides
HOW_TO = sorted((DOCS / "how-to").glob("write-*.md"))
_CHECK_OF = {"write-a-grain-shape": "check_grain", "write-a-contact-law": "check_contact_law",
             "write-an-integrator": "check_integrator", "write-a-protocol": "check_protocol"}


def test_how_to_guides_end_with_their_check():
    """Each guide has runnable code (executed by test_docs_examples_run) that calls its conformance check."""
    assert {p.stem for p in HOW_TO} == set(_CHECK_OF), "a how-to guide was added or removed: update _CHECK_OF"
    for page in HOW_TO:
        code = "\n".join(block for _, block in _examples(page))
        check = _CHECK_OF[page.stem]
        assert re.search(rf"\b{check}\(", code), f"{page.name}: no runnable example calls {check}(...)"


# ---------------------------------------------------------------------------------------- tutorials, CLI
TUTORIALS = sorted((ROOT / "tutorials").glob("[0-9][0-9]_*.py"))


def _nav_files(items) -> list[str]:
    out = []
    for item in items:
        values = item.values() if isinstance(item, dict) else [item]
        for value in values:
            out += _nav_files(value) if isinstance(value, list) else [value]
    return out


def test_every_tutorial_is_in_the_nav():
    yaml = pytest.importorskip("yaml")

    class Loader(yaml.SafeLoader):    # mkdocs.yml names a Python function (!!python/name:, the mermaid fence)
        pass

    Loader.add_multi_constructor("tag:yaml.org,2002:python/", lambda loader, suffix, node: None)
    config = yaml.load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"), Loader=Loader)
    listed = set(_nav_files(config["nav"]))
    missing = [p.name for p in TUTORIALS if f"tutorials/{p.name}" not in listed]
    assert not missing, f"tutorials not in the Tutorials section of mkdocs.yml's nav: {missing}"


def _hooks():
    spec = importlib.util.spec_from_file_location("granular_docs_hooks", DOCS / "_ext" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_nav_leaves_out_missing_tutorials():
    pytest.importorskip("mkdocs")
    hooks = _hooks()
    nav = [{"Home": "index.md"}, {"Tutorials": ["tutorials/index.md", {"1. A": "tutorials/01_a.py"},
                                                {"2. B": "tutorials/02_b.py"}]}]
    kept = hooks._prune_nav(nav, lambda uri: uri != "tutorials/02_b.py")
    assert kept == [{"Home": "index.md"}, {"Tutorials": ["tutorials/index.md", {"1. A": "tutorials/01_a.py"}]}]


def test_tutorial_links_point_at_the_site():
    """MkDocs does not resolve links inside a notebook: the hook turns a tutorial's ``../concepts/x.md``
    (and ``../docs/...``) links into the site's URLs."""
    pytest.importorskip("mkdocs")
    links = _hooks().tutorial_links
    html = ('<a href="../concepts/reference-step.md#a">p</a> <a href="../api/engine.md">a</a> '
            '<img src="../docs/figures/pour.gif"> <a href="https://example.org/x.md">e</a>')
    assert links(html, "../../") == ('<a href="../../concepts/reference-step/#a">p</a> '
                                     '<a href="../../api/engine/">a</a> <img src="../../figures/pour.gif"> '
                                     '<a href="https://example.org/x.md">e</a>')


def test_tutorials_are_rendered(site):
    out, proc = site
    if proc.returncode != 0:
        pytest.skip("the build failed (reported by test_mkdocs_build_strict)")
    for path in TUTORIALS:
        page = out / "tutorials" / path.stem / "index.html"
        assert page.is_file(), f"{path.name} has no page in the site"
        html = page.read_text(encoding="utf-8")
        assert "jp-Notebook" in html and "jp-CodeCell" in html, f"{path.name} was not rendered as a notebook"
    index = (out / "tutorials" / "index.html").read_text(encoding="utf-8")
    assert all(f'href="{p.stem}/"' in index for p in TUTORIALS), "the tutorial list misses a tutorial"


def test_cli_reference_is_complete(site):
    """The generated CLI page names every subcommand and every option of ``granular``."""
    import argparse

    from granular.experiments.cli import build_parser

    out, proc = site
    if proc.returncode != 0:
        pytest.skip("the build failed (reported by test_mkdocs_build_strict)")
    html = (out / "cli" / "index.html").read_text(encoding="utf-8")
    assert "cli-reference" not in html, "the <!-- cli-reference --> marker was not replaced"
    parser = build_parser()
    expected = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                expected.append(f'id="granular-{name}"')
                expected += [f"<code>{o}</code>" for a in sub._actions for o in a.option_strings
                             if not isinstance(a, argparse._HelpAction)]
    missing = sorted({e for e in expected if e not in html})
    assert not missing, f"the CLI page misses: {missing}"


# ---------------------------------------------------------------------------------------- math, executed tutorials
def test_mathjax_config_processes_tutorial_cells():
    """``ignoreHtmlClass`` must not match the empty class of the <p> inside a notebook's Markdown cell
    (MathJax builds ``(^| )(pattern)(?=[ ]|$)`` from it), but must match the theme's containers."""
    js = (DOCS / "javascripts" / "mathjax.js").read_text(encoding="utf-8")
    ignore = re.search(r'ignoreHtmlClass:\s*"([^"]*)"', js).group(1)
    process = re.search(r'processHtmlClass:\s*"([^"]*)"', js).group(1)
    ignored = re.compile(rf"(^| )({ignore})(?=[ ]|$)")
    assert not ignored.search(""), f"ignoreHtmlClass {ignore!r} skips classless elements (tutorial text)"
    assert ignored.search("md-container") and ignored.search("md-content__inner md-typeset")
    assert {"arithmatex", "jp-RenderedMarkdown"} <= set(process.split("|"))


def test_mathjax_is_served_with_the_site(site):
    """No page loads MathJax from a CDN; the site has its own copy, with the fonts it loads."""
    out, proc = site
    if proc.returncode != 0:
        pytest.skip("the build failed (reported by test_mkdocs_build_strict)")
    mathjax = out / "javascripts" / "mathjax"
    assert (mathjax / "tex-chtml.js").is_file(), "MathJax is not in the built site"
    assert (mathjax / "output" / "chtml" / "fonts" / "woff-v2" / "MathJax_Main-Regular.woff").is_file()
    for page in [out / "index.html", out / "paper" / "index.html",
                 out / "tutorials" / "01_two_disks_collide" / "index.html"]:
        html = page.read_text(encoding="utf-8")
        assert "javascripts/mathjax/tex-chtml.js" in html, f"{page} does not load the site's MathJax"
        assert "tex-mml-chtml.js" not in html, f"{page} loads MathJax's MathML input (formulas typeset twice)"
        assert "cdn.jsdelivr.net/npm/mathjax" not in html, f"{page} loads MathJax from a CDN"


def test_tutorial_pages_show_outputs_and_figures(site):
    """The tutorials are executed at build time: each page has output cells, every page but the ones
    without plots has an inline PNG, and the animations they link resolve inside the site."""
    out, proc = site
    if proc.returncode != 0:
        pytest.skip("the build failed (reported by test_mkdocs_build_strict)")
    for path in TUTORIALS:
        html = (out / "tutorials" / path.stem / "index.html").read_text(encoding="utf-8")
        assert "In&nbsp;[&nbsp;]" not in html and "In [ ]" not in html, f"{path.name}: unexecuted cells"
        assert "jp-OutputArea-output" in html, f"{path.name}: no output on the page"
        assert "data:image/png;base64" in html, f"{path.name}: no figure on the page"
        assert "figure saved: figures/" in html, f"{path.name}: save_figure did not say where the figure went"
        # nothing of the machine that built the site: no scratch folder, home or repository path
        machine = [m.group(0) for m in re.finditer(r"(/tmp/|/home/|/root/|/work/|/Users/)[^\s<\"']*",
                                                       html)]
        machine += [str(ROOT)] if str(ROOT) in html else []
        assert not machine, f"{path.name}: the page shows paths of the build machine: {machine[:3]}"
        assert not re.search(r"Path\('[^']*\.png'\)", html), f"{path.name}: save_figure's path echoed as Out[n]"
        for src in re.findall(r'<img[^>]+src="([^"]+\.gif)"', html):
            target = (out / "tutorials" / path.stem / src).resolve()
            assert target.is_file(), f"{path.name}: the image {src} is not in the site"


def test_pages_agree_with_the_default_time_step():
    """The default step is dt_fraction = 0.02 sqrt 2 of pi/omega_0 for two equal grains meeting: 1/35 of
    the stiffest (grain-grain) contact time, 1/50 of a grain-wall one. No page may call it 1/50 of the
    stiffest contact (the home and paper pages once did)."""
    from granular import Disk, LinearSpringDashpot, Simulation

    law = LinearSpringDashpot(stiffness=1e4)
    sim = Simulation(law=law, gravity=(0.0, 0.0))
    sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0]])
    assert round(law.contact_time(1.0, 1.0) / sim.recommended_dt()) == 35
    wrong = re.compile(r"(1/50|fiftieth) of the (contact time of the )?stiffest", re.IGNORECASE)
    bad = [str(p.relative_to(ROOT)) for p in PAGES + TUTORIALS if wrong.search(p.read_text(encoding="utf-8"))]
    assert not bad, f"pages that call the default step 1/50 of the stiffest contact (it is 1/35): {bad}"


def test_no_control_characters_in_text_files():
    r"""A LaTeX macro written into a non-raw string loses its backslash: ``"\frac"`` is a form feed and
    ``"\tau"`` a tab, and the page shows "rac" or " au". Tabs, form feeds, bells, backspaces, vertical
    tabs and carriage returns have no place in the project's sources, docs and tutorials."""
    bad = re.compile("[\x07\x08\x09\x0b\x0c\x0d]")
    files = [p for d in ("granular", "docs", "tutorials", "benchmarks", "tests", "examples")
             for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".md", ".toml", ".yml")]
    found = []
    for p in files:
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(keepends=False), 1):
            m = bad.search(line)
            if m:
                found.append(f"{p.relative_to(ROOT)}:{n}: {m.group()!r} in {line.strip()[:60]!r}")
    assert not found, "control characters (a lost backslash?):\n" + "\n".join(found)


# ---------------------------------------------------------------------------------------- notebooks
def test_tutorial_pages_offer_the_notebook_and_the_script(site):
    """Each tutorial page links its notebook (built from the script, with a kernelspec) and its script for
    download, both beside the page, and the notebook is the script's: the same cells."""
    import json

    jupytext = pytest.importorskip("jupytext")
    out, proc = site
    if proc.returncode != 0:
        pytest.skip("the build failed (reported by test_mkdocs_build_strict)")
    for path in TUTORIALS:
        folder = out / "tutorials" / path.stem
        html = (folder / "index.html").read_text(encoding="utf-8")
        for name in (f"{path.stem}.ipynb", f"{path.stem}.py"):
            assert f'href="{name}" download' in html, f"{path.name}: its page does not link {name} for download"
            assert (folder / name).is_file(), f"{path.name}: {name} is not beside its page"
        nb = json.loads((folder / f"{path.stem}.ipynb").read_text(encoding="utf-8"))
        assert nb["metadata"]["kernelspec"]["name"] == "python3", f"{path.name}: the notebook has no python3 kernelspec"
        assert "jupytext" not in nb["metadata"], f"{path.name}: the notebook keeps jupytext's pairing metadata"
        script = jupytext.read(path)
        assert [(c["cell_type"], "".join(c["source"]) if isinstance(c["source"], list) else c["source"])
                for c in nb["cells"] if c["cell_type"] == "code"] == \
            [(c.cell_type, c.source) for c in script.cells if c.cell_type == "code"], \
            f"{path.name}: the notebook's code differs from the script's"
        assert all(not c.get("outputs") for c in nb["cells"] if c["cell_type"] == "code"), \
            f"{path.name}: the notebook is handed out with outputs"


def test_no_page_counts_the_tutorials_wrongly():
    """A page that counts the tutorials ("nine tutorials") must give their number; better, none counts."""
    words = {w: k for k, w in enumerate("zero one two three four five six seven eight nine ten eleven twelve "
                                        "thirteen fourteen fifteen sixteen".split())}
    count = re.compile(r"\b(" + "|".join(words) + r"|\d+) (?:worked,? )?(?:tested )?(?:tutorials|notebooks)\b",
                       re.IGNORECASE)
    wrong = []
    for page in PAGES + [ROOT / "README.md"] + TUTORIALS:
        for m in count.finditer(page.read_text(encoding="utf-8")):
            n = words.get(m.group(1).lower(), None) if not m.group(1).isdigit() else int(m.group(1))
            if n != len(TUTORIALS):
                wrong.append(f"{page.relative_to(ROOT)}: {m.group(0)!r} (there are {len(TUTORIALS)})")
    assert not wrong, "pages that miscount the tutorials:\n" + "\n".join(wrong)
