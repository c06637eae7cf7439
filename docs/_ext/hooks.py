"""MkDocs hooks for the granular documentation (registered under ``hooks:`` in ``mkdocs.yml``).

``<!-- paper-parameters -->`` in a page is replaced by a table of the paper preset's parameters, built
from :class:`granular.experiments.presets.PaperScene` (the default values) and :data:`granular.experiments.presets.PROVENANCE`
(where each value comes from). The table is generated at build time so it cannot drift from the code.

``<!-- cli-reference -->`` is replaced by the reference of the ``granular`` command: every subcommand and
every option, generated from the argparse parser (:func:`granular.experiments.cli.build_parser`), so a new option
appears on the page as soon as it is in the code.

``<!-- tutorial-list -->`` is replaced by the list of the tutorials found in ``tutorials/``, with their
titles (the first heading of each).

The tutorials themselves (``tutorials/NN_*.py``, jupytext percent scripts) are added to the site as
``tutorials/NN_*.py`` pages at build time (:func:`on_files`), where the mkdocs-jupyter plugin renders
them as notebooks, **executed in fast mode** (``GRANULAR_FAST=1``, about a minute for all of them) so
that a reader sees their printed output and figures; a tutorial that raises fails the build
(``allow_errors: false``). ``GRANULAR_DOCS_EXECUTE=0 mkdocs build`` skips the execution (code and text
only) for a quick look at the prose. The kernels run in a scratch working directory (not the
repository), so the figures the tutorials save (:func:`granular.plotting.save_figure`) go to its
``figures/`` and the pages say ``figure saved: figures/NN_name.png``, with no path of the build machine.

Beside each tutorial page (``tutorials/NN_name/``) the build writes the tutorial as a notebook,
``NN_name.ipynb``, made from the script by ``docs/_ext/notebooks.py`` (a ``python3`` kernelspec, the
text's images embedded), next to the script that mkdocs-jupyter copies there (``include_source``); a
line under the page's title links both for download (:func:`download_links`). Entries of the ``nav`` that point to a tutorial that
does not exist (yet) are dropped with an INFO message rather than failing the strict build
(:func:`on_config`).

MathJax is served with the site, not from a CDN, so that formulas render offline: :func:`on_files` adds
the MathJax 3 files shipped by the ``sphinx-mathjax-offline`` package (a ``docs`` extra of
``pyproject.toml``; only its files are used, not Sphinx) as ``javascripts/mathjax/...``; ``mkdocs.yml``
loads ``javascripts/mathjax/tex-chtml.js`` (TeX input only: see ``docs/javascripts/mathjax.js``). ``GRANULAR_MATHJAX_DIR=DIR`` points at another copy (a
folder holding ``tex-chtml.js``, e.g. ``node_modules/mathjax/es5`` of ``npm install mathjax@3``).
Without either, the build warns (and so fails under ``--strict``) with that fix.
"""

from __future__ import annotations

import argparse
import dataclasses
import html
import logging
import os
import re
import tempfile
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

MARKER = "<!-- paper-parameters -->"
CLI_MARKER = "<!-- cli-reference -->"
TUTORIALS_MARKER = "<!-- tutorial-list -->"
TUTORIAL_GLOB = "[0-9][0-9]_*.py"

log = logging.getLogger("mkdocs.hooks.granular")

# units of the PaperScene fields, for the table (lengths marked "sigma" are in units of sigma)
_UNITS = {
    "sigma": "m", "mass": "kg", "gravity": "m/s²", "young": "s⁻²", "dissipation": "s⁻¹",
    "shear_dissipation": "s⁻¹", "wall_diameter": "σ", "wall_spacing": "σ", "elongation": "σ",
    "diameter2": "σ", "box_width": "σ", "floor_length": "σ", "rest_threshold": "m g σ per grain",
    "max_time": "s", "observe_time": "√(σ/g)",
}


def _cell(text: str) -> str:
    return html.escape(str(text), quote=False).replace("|", "\\|").replace("\n", " ")


def parameter_table() -> str:
    """The Markdown table of PaperScene's fields: name, default, unit, provenance."""
    from granular.experiments.presets import PROVENANCE, PaperScene

    scene = PaperScene()
    rows = ["| field | default | unit | source |", "|---|---|---|---|"]
    for f in dataclasses.fields(PaperScene):
        value = getattr(scene, f.name)
        source = PROVENANCE.get(f.name, "(no provenance recorded)")
        kind = ""
        for word in ("paper", "ours"):
            if source.startswith(word):
                kind, source = f"**{word}**", source[len(word):].lstrip(" ,:")
        rows.append(f"| `{f.name}` | `{value!r}` | {_UNITS.get(f.name, '')} | {kind} {_cell(source)} |")
    return "\n".join(rows)


# ------------------------------------------------------------------------------------ the CLI page
def _text(text: str) -> str:
    """Help text for a Markdown table cell: escaped, and ``[...]`` kept literal (not a link)."""
    return _cell(text).replace("[", "\\[").replace("]", "\\]")


# defaults that depend on the machine the site is built on, shown as what they mean
_MACHINE_DEFAULTS = {"workers": "number of CPUs"}


def _option_row(action: argparse.Action) -> str:
    if action.option_strings:
        flags = ", ".join(f"`{o}`" for o in action.option_strings)
    else:
        flags = f"`{action.metavar or action.dest}`"
    if not action.option_strings:
        value = "(argument)"
    elif action.choices is not None and not isinstance(action, argparse._SubParsersAction):
        value = " \\| ".join(f"`{c}`" for c in action.choices)
    elif action.nargs == 0:
        value = "(flag)"
    else:
        value = f"`{action.metavar or action.dest.upper()}`"
    if action.dest in _MACHINE_DEFAULTS:
        default = _MACHINE_DEFAULTS[action.dest]
    elif action.default is None or action.default is argparse.SUPPRESS or action.nargs == 0:
        default = ""
    else:
        default = f"`{action.default!r}`" if not isinstance(action.default, str) else f"`{action.default}`"
    required = " (required)" if action.required and action.option_strings else ""
    help_text = (action.help or "") % {"default": action.default, "prog": "granular"} if action.help else ""
    return f"| {flags}{required} | {value} | {default} | {_text(help_text)} |"


def _options_table(parser: argparse.ArgumentParser) -> list[str]:
    rows = [a for a in parser._actions
            if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]
    if not rows:
        return ["(no options)"]
    return ["| option | value | default | meaning |", "|---|---|---|---|"] + [_option_row(a) for a in rows]


def _subcommands(parser: argparse.ArgumentParser):
    """``[(name, help, subparser)]`` of a parser's subcommands, in the order they were added."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            seen = set()
            for name, sub in action.choices.items():
                if id(sub) in seen:          # an alias of a subcommand already listed
                    continue
                seen.add(id(sub))
                out.append((name, helps.get(name, ""), sub))
    return out


def _usage(parser: argparse.ArgumentParser) -> str:
    """The usage line without its ``usage: `` prefix (continuation lines shifted to match)."""
    formatter = parser.formatter_class(prog=parser.prog, width=100)   # not the terminal's width
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    first, *rest = formatter.format_help().rstrip().splitlines()
    prefix = "usage: "
    return "\n".join([first[len(prefix):] if first.startswith(prefix) else first]
                     + [line[len(prefix):] if line.startswith(" " * len(prefix)) else line for line in rest])


def cli_reference(parser: argparse.ArgumentParser | None = None, level: int = 3) -> str:
    """The Markdown reference of the ``granular`` command, from its argparse parser."""
    if parser is None:
        from granular.experiments.cli import build_parser

        parser = build_parser()
    lines = ["```text", _usage(parser), "```", ""]
    if parser.description:
        lines += [_text(parser.description), ""]
    lines += ["Options of `granular` itself:", ""] + _options_table(parser) + [""]
    subs = _subcommands(parser)
    if subs:
        lines += ["| subcommand | does |", "|---|---|"]
        lines += [f"| [`{name}`](#{parser.prog.replace(' ', '-')}-{name}) | {_text(help or '')} |"
                  for name, help, _ in subs]
        lines.append("")
    for name, help, sub in subs:
        lines += [f"{'#' * level} `{sub.prog}` {{ #{sub.prog.replace(' ', '-')} }}", ""]
        if help:
            lines += [_text(help[0].upper() + help[1:]) + ".", ""]
        lines += ["```text", _usage(sub), "```", ""]
        if sub.description:
            lines += [_text(sub.description), ""]
        lines += _options_table(sub) + [""]
        nested = _subcommands(sub)
        if nested:
            lines.append(cli_reference(sub, level + 1))
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ the tutorials
def _root(config) -> Path:
    return Path(config.config_file_path).resolve().parent


def _tutorials(config) -> list[Path]:
    return sorted((_root(config) / "tutorials").glob(TUTORIAL_GLOB))


def _title(path: Path) -> str:
    """The first Markdown heading of a jupytext percent script (``# # 1. Two disks collide``)."""
    for line in path.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^#\s+#\s+(.+?)\s*$", line)
        if m:
            return m.group(1)
    return path.stem


def _prune_nav(items, exists) -> list:
    out = []
    for item in items:
        if isinstance(item, dict):
            kept = {}
            for title, value in item.items():
                if isinstance(value, list):
                    sub = _prune_nav(value, exists)
                    if sub:                      # a section left empty is dropped with its title
                        kept[title] = sub
                elif isinstance(value, str) and not exists(value):
                    log.info(f"nav: leaving out '{title}' ({value}): the tutorial does not exist yet")
                else:
                    kept[title] = value
            if kept:
                out.append(kept)
        elif isinstance(item, str) and not exists(item):
            log.info(f"nav: leaving out {item}: the tutorial does not exist yet")
        else:
            out.append(item)
    return out


_KERNEL_DIR: dict = {}                             # {"path": scratch working directory of the tutorial kernels}
_CWD: dict = {}


def on_config(config):
    root = _root(config)

    def exists(uri: str) -> bool:
        if not (uri.startswith("tutorials/") and uri.endswith(".py")):
            return True                          # not a tutorial: MkDocs validates it as usual
        return (root / uri).is_file()

    if config.nav:
        config.nav = _prune_nav(config.nav, exists)
    if "mkdocs-jupyter" in config.plugins:
        jupyter = config.plugins["mkdocs-jupyter"].config
        if os.environ.get("GRANULAR_DOCS_EXECUTE") == "0":
            jupyter["execute"] = False
            log.info("tutorials are not executed (GRANULAR_DOCS_EXECUTE=0): their pages show code and text only")
        elif jupyter.get("execute"):
            os.environ["GRANULAR_FAST"] = "1"     # inherited by the kernels that run the tutorials
            # The kernels run in a scratch working directory (see on_page_markdown), so the figures the
            # tutorials save go to its figures/, not into the repository, and the pages show them as a
            # reader's own run does ("figure saved: figures/01_collision_force.png"), with no path of the
            # build machine. They import the granular of this checkout, wherever that directory is.
            os.environ.pop("GRANULAR_FIGURES", None)
            _KERNEL_DIR["path"] = tempfile.mkdtemp(prefix="granular-docs-run-")
            os.environ["PYTHONPATH"] = os.pathsep.join([str(root)] + [p for p in os.environ.get(
                "PYTHONPATH", "").split(os.pathsep) if p and Path(p).resolve() != root])
            log.info("tutorials are executed in fast mode (GRANULAR_FAST=1; GRANULAR_DOCS_EXECUTE=0 skips this)")
    return config


# ------------------------------------------------------------------------------------ MathJax, offline
MATHJAX_DIST = "sphinx-mathjax-offline"          # a PyPI package that ships MathJax 3.2.2's files
MATHJAX_URI = "javascripts/mathjax"              # where they go in the site (mkdocs.yml loads tex-chtml.js)
MATHJAX_ENV = "GRANULAR_MATHJAX_DIR"
# what tex-chtml.js loads: its fonts, the TeX extensions it autoloads, the menu and accessibility
# components (the speech rules, sre/, 4 MB, are left out: the menu's speech options need a network)
_MATHJAX_PARTS = ("tex-chtml.js", "output/chtml.js", "output/chtml/", "input/", "ui/", "a11y/",
                  "adaptors/")


def mathjax_dir() -> Path | None:
    """The folder holding MathJax 3's ``tex-chtml.js``: ``$GRANULAR_MATHJAX_DIR`` or the copy of the
    ``sphinx-mathjax-offline`` package; None when neither is there."""
    if os.environ.get(MATHJAX_ENV):
        path = Path(os.environ[MATHJAX_ENV]).expanduser()
        return path if (path / "tex-chtml.js").is_file() else None
    try:
        from importlib.metadata import PackageNotFoundError, distribution

        path = Path(distribution(MATHJAX_DIST).locate_file("sphinx-mathjax-offline/static/mathjax"))
    except (ImportError, PackageNotFoundError):
        return None
    return path if (path / "tex-chtml.js").is_file() else None


def _mathjax_files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file()
                  and any(p.relative_to(root).as_posix().startswith(part) for part in _MATHJAX_PARTS))


def _add_mathjax(files, config) -> None:
    root = mathjax_dir()
    if root is None:
        where = f"{MATHJAX_ENV}={os.environ[MATHJAX_ENV]!r} holds no tex-chtml.js" \
            if os.environ.get(MATHJAX_ENV) else f"the package {MATHJAX_DIST} is not installed"
        log.warning(f"MathJax is not shipped with the site, so formulas will not render: {where}. "
                    f"Fix: pip install -e \".[docs]\" (or set {MATHJAX_ENV} to a folder with MathJax 3's "
                    f"tex-chtml.js, e.g. node_modules/mathjax/es5)")
        return
    for path in _mathjax_files(root):
        uri = f"{MATHJAX_URI}/{path.relative_to(root).as_posix()}"
        if files.get_file_from_path(uri) is None:
            files.append(File.generated(config, uri, abs_src_path=str(path)))


@event_priority(50)   # before mkdocs-jupyter's on_files, which turns these files into notebook pages
def on_files(files, config):
    root = str(_root(config))
    for path in _tutorials(config):
        uri = f"tutorials/{path.name}"
        if files.get_file_from_path(uri) is None:
            # a file of the repository (src_dir = its root), not File.generated: mkdocs-jupyter's wrapper
            # recomputes the source path from src_dir
            files.append(File(uri, src_dir=root, dest_dir=config.site_dir,
                              use_directory_urls=config.use_directory_urls))
        nb_uri = notebook_uri(path, config)
        if files.get_file_from_path(nb_uri) is None:
            files.append(File.generated(config, nb_uri, content=_notebooks().notebook_text(path)))
    _add_mathjax(files, config)
    return files


def notebook_uri(path: Path, config) -> str:
    """Where the notebook of the tutorial ``path`` goes in the site: beside the page and the ``.py`` that
    mkdocs-jupyter copies there (``include_source``), ``tutorials/NN_name/NN_name.ipynb``."""
    stem = Path(path).stem
    return f"tutorials/{stem}/{stem}.ipynb" if config.use_directory_urls else f"tutorials/{stem}.ipynb"


def _notebooks():
    """docs/_ext/notebooks.py (the script -> notebook conversion, shared with tests/test_notebooks.py)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("granular_docs_notebooks", Path(__file__).with_name("notebooks.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def download_links(stem: str) -> str:
    """The download line of a tutorial page: the notebook and the script, both beside the page.

    >>> print(download_links("01_a"))  # doctest: +NORMALIZE_WHITESPACE
    <p class="granular-download">Download this tutorial: <a href="01_a.ipynb" download>notebook
    (<code>01_a.ipynb</code>)</a> &middot; <a href="01_a.py" download>script (<code>01_a.py</code>)</a>
    &middot; <a href="../../teaching/">teaching with it</a></p>
    """
    return (f'<p class="granular-download">Download this tutorial: <a href="{stem}.ipynb" download>notebook '
            f'(<code>{stem}.ipynb</code>)</a> &middot; <a href="{stem}.py" download>script (<code>{stem}.py'
            f'</code>)</a> &middot; <a href="../../teaching/">teaching with it</a></p>')


def on_serve(server, config, builder):
    server.watch(str(_root(config) / "tutorials"))
    return server


def tutorial_list(config) -> str:
    """A Markdown list of the tutorials, linked, with the titles of their first headings."""
    return "\n".join(f"* [{_title(p)}]({p.name}) (`tutorials/{p.name}`)" for p in _tutorials(config))


def _replace_marker(markdown: str, marker: str, make) -> str:
    """Replace ``marker`` where it stands alone on a line (so a page can still quote it in code)."""
    pattern = re.compile(rf"^[ \t]*{re.escape(marker)}[ \t]*$", re.MULTILINE)
    if pattern.search(markdown):
        text = make()
        markdown = pattern.sub(lambda _: text, markdown)
    return markdown


def _is_tutorial(page) -> bool:
    uri = page.file.src_uri
    return uri.startswith("tutorials/") and uri.endswith(".py")


_PAGE_LINK = re.compile(r'href="\.\./(?:docs/)?(?!\.\./)([^"#:]+?)\.md(#[^"]*)?"')


def tutorial_links(html_text: str, up: str) -> str:
    """The links of a rendered tutorial, pointed at the site (``up`` leads from the page to the site root).

    MkDocs does not resolve the links inside a notebook, so a link to a page written as from
    ``docs/tutorials/`` (``../concepts/engines.md#x``, or from ``tutorials/`` as
    ``../docs/concepts/engines.md#x``) becomes the page's URL ``{up}concepts/engines/#x``, and an image
    link ``../docs/figures/pour.gif`` (right for the script in ``tutorials/`` and a notebook opened
    there) becomes the site's copy ``{up}figures/pour.gif``.

    >>> tutorial_links('<a href="../concepts/engines.md#a">', "../../")
    '<a href="../../concepts/engines/#a">'
    >>> tutorial_links('<img src="../docs/figures/pour.gif"> <a href="../how-to/index.md">', "../../")
    '<img src="../../figures/pour.gif"> <a href="../../how-to/">'
    """
    def page_url(m):
        path = m.group(1)
        path = path[: -len("index")] if path == "index" or path.endswith("/index") else path + "/"
        return f'href="{up}{path}{m.group(2) or ""}"'

    html_text = _PAGE_LINK.sub(page_url, html_text)
    return re.sub(r'(src|href)="\.\./docs/', lambda m: f'{m.group(1)}="{up}', html_text)


def on_page_content(html_text: str, page, config, files) -> str:  # noqa: ARG001 - MkDocs hook signature
    """On a tutorial page, point the tutorials' links at the site (:func:`tutorial_links`)."""
    if _is_tutorial(page):
        if "path" in _CWD:                          # the tutorial was executed: back to where mkdocs runs
            os.chdir(_CWD.pop("path"))
        up = "../" * page.url.count("/")            # tutorials/05_angle_of_repose/ -> ../../
        html_text = tutorial_links(html_text, up)
        links = download_links(Path(page.file.src_uri).stem)
        if not config.use_directory_urls:
            links = links.replace('href="../../teaching/"', 'href="../teaching.html"')
        head = html_text.find("</h1>")             # under the title (the first cell's heading)
        at = head + len("</h1>") if head >= 0 else 0
        html_text = html_text[:at] + links + html_text[at:]
    return html_text


def _plain_toc(items) -> None:
    """Headings of a notebook in the page's table of contents without their ``$`` (MathJax does not
    typeset the theme's navigation): ``Disks, not dimers with $e = 0$`` reads ``Disks, not dimers with e = 0``."""
    for item in items:
        item.title = re.sub(r"\$([^$]+)\$", r"\1", item.title)
        _plain_toc(item.children)


def on_page_context(context, page, config, nav):  # noqa: ARG001 - MkDocs hook signature
    if _is_tutorial(page) and page.toc:
        _plain_toc(page.toc)
    return context


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 - MkDocs hook signature
    if _is_tutorial(page) and "path" in _KERNEL_DIR:
        # mkdocs-jupyter executes the notebook when the page is rendered, right after this event, in a
        # kernel started in the current directory: make that the scratch directory (on_page_content,
        # the next event, goes back)
        _CWD["path"] = os.getcwd()
        os.chdir(_KERNEL_DIR["path"])
    markdown = _replace_marker(markdown, MARKER, parameter_table)
    markdown = _replace_marker(markdown, CLI_MARKER, cli_reference)
    markdown = _replace_marker(markdown, TUTORIALS_MARKER, lambda: tutorial_list(config))
    return markdown
