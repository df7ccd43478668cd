"""MkDocs hooks: the pages that are generated from the code at build time, so they cannot drift from it.

- cli.md: every `rrrt` command's usage, description and options, from the argparse parsers that
  `rrrt_runtime.cli.build_parser` builds (the same ones `rrrt COMMAND --help` prints);
- api.md: a mkdocstrings directive per public name of `rrrt_runtime` (its `_EXPORTS` table), each
  pointing at the module that defines it today, so the page survives modules moving;
- gallery.md: the figures found in out/figures (written by `make demo`) beside the page's own text;
  none found (a clean clone) is a note on the page, not an error.
- any page's image of `figures/NAME.png` (a figure of `make demo`) that out/figures lacks becomes a note
  naming the command that draws it, so that a clean clone's build has no broken image.

Docstrings' doctest lines (`>>> ...`) are fenced as Python sessions; Markdown would read them as quotes.
"""
import argparse
import html
import inspect
import re
from pathlib import Path

from markdown.extensions import Extension
from markdown.preprocessors import Preprocessor
from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "out" / "figures"


class _Doctests(Preprocessor):
    """Wraps each run of doctest lines (a `>>>` line, its `...` continuations and the output up to a
    blank line) outside fenced code in a pycon fence."""

    def run(self, lines):
        out, in_fence, in_doctest = [], False, False
        for line in lines:
            stripped = line.lstrip()
            if stripped.startswith(("```", "~~~")) and not in_doctest:
                in_fence = not in_fence
            elif not in_fence and not in_doctest and stripped.startswith(">>>"):
                out += ["", "```pycon"]
                in_doctest = True
            elif in_doctest and not stripped:
                out.append("```")
                in_doctest = False
            out.append(line)
        return out + (["```"] if in_doctest else [])


class _DoctestExtension(Extension):
    def extendMarkdown(self, md):
        md.preprocessors.register(_Doctests(md), "rrrt_doctests", 40)  # before fenced code (25)


@event_priority(100)  # before mkdocstrings reads the extensions
def on_config(config):
    config.markdown_extensions.append(_DoctestExtension())
    return config


def _text(value):
    """argparse help as Markdown text: HTML-escaped, Markdown's emphasis and link characters escaped."""
    return re.sub(r"([\\`*_\[\]])", r"\\\1", html.escape(" ".join(value.split()), quote=False))


def _option(action, formatter):
    if action.option_strings:
        metavar = "" if action.nargs == 0 else " " + formatter._format_args(action, action.dest.upper())
        names = ", ".join(f"{name}{metavar}" for name in action.option_strings)
    else:
        names = formatter._format_args(action, action.dest)
    help_text = _text(formatter._expand_help(action)) if action.help else ""
    if action.choices is not None and action.metavar is not None:  # else the usage shows them
        help_text += f" (choices: {', '.join(f'`{c}`' for c in action.choices)})"
    return f"- `{names}`: {help_text}"


def cli_page():
    from rrrt_runtime.cli import COMMANDS, build_parser

    lines = ["# Command line reference", "",
             "Generated from the parsers of `rrrt_runtime.cli` when the documentation is built: it is what "
             "`rrrt COMMAND --help` prints. Conventions every command shares (units, `--json`, errors, output "
             "files) are in [Files, environment and cache](files.md) and [Conventions](conventions.md); "
             "the tutorials show the commands at work.", ""]
    program = build_parser([])
    lines += _parser_section("rrrt", program, skip=argparse._SubParsersAction)
    for name in COMMANDS:
        lines += _parser_section(f"rrrt {name}", build_parser([name]).commands[name])
    return "\n".join(lines)


def _parser_section(title, parser, skip=()):
    """A parser's usage, description and options by group (actions of type `skip` left out)."""
    formatter = parser._get_formatter()
    lines = [f"## {title}", "", "```text", parser.format_usage().strip(), "```", ""]
    if parser.description:
        lines += [_text(parser.description), ""]
    for group in parser._action_groups:
        actions = [a for a in group._group_actions if a.help is not argparse.SUPPRESS and not isinstance(a, skip)]
        if actions:
            lines += [f"**{_text(group.title)}**", ""] + [_option(a, formatter) for a in actions] + [""]
    return lines


def _defined_at(module, name):
    """The dotted path griffe reads `name` from: the module that defines a function or class, else the
    module `_EXPORTS` names (constants have no __module__)."""
    import rrrt_runtime

    value = getattr(rrrt_runtime, name)
    if (inspect.isclass(value) or inspect.isfunction(value)) and value.__module__.startswith("rrrt_runtime."):
        return f"{value.__module__}.{value.__qualname__}"
    return f"rrrt_runtime.{module}.{name}"


def api_page():
    import rrrt_runtime

    lines = ["# Python API reference", "",
             "Every public name is importable from the package root: `import rrrt_runtime as rrrt`, then "
             "`rrrt.inverse_kinematics(...)`. Generated from the docstrings when the documentation is built; "
             "the sections follow the package's layers.", ""]
    for module, names in rrrt_runtime._EXPORTS.items():
        lines += [f"## {module.rsplit('.', 1)[-1].capitalize()}", ""]
        for name in names:
            lines += [f"::: {_defined_at(module, name)}", ""]
    return "\n".join(lines)


def on_files(files, config):
    files.append(File.generated(config, "cli.md", content=cli_page()))
    files.append(File.generated(config, "api.md", content=api_page()))
    for png in sorted(FIGURES.glob("*.png")):
        files.append(File.generated(config, f"figures/{png.name}", abs_src_path=str(png)))
    return files


#: An image of a demo figure on a page: ![caption](figures/NAME.png)
_FIGURE = re.compile(r"!\[([^\]]*)\]\(figures/([^)/]+\.png)\)")


def _missing_figure(match):
    if (FIGURES / match.group(2)).exists():
        return match.group(0)
    return (f"!!! note \"Figure not built: {match.group(2)}\"\n    `make demo` draws it into `out/figures`; build the "
            "documentation again (`make docs`) to show it here.")


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri != "gallery.md":
        return _FIGURE.sub(_missing_figure, markdown)
    figures = sorted(FIGURES.glob("*.png"))
    if not figures:
        return markdown + ("\n!!! note \"No figures yet\"\n    `make demo` writes the demo's figures into "
                           "`out/figures`; build the documentation again (`make docs`) to show them here.\n")
    return markdown + "\n".join(f"\n### {png.stem}\n\n![{png.stem}](figures/{png.name})\n" for png in figures)
