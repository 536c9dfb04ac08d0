"""A griffe extension (mkdocs.yml, mkdocstrings ``extensions:``): the package's docstrings as Markdown.

The docstrings are written for Python's ``help()`` and doctest: numpy-style sections, Sphinx roles
(``:class:`~stridemap.core.model.Model```), doctest blocks after an ``Example`` heading and units in
brackets ("a box [lower, upper] [rad]"). Before mkdocstrings renders them, this extension

* renames ``Example`` headings to the numpy ``Examples`` section, so doctests render as code;
* fences every other doctest block (``>>>`` to the next blank line) as ``pycon`` code;
* turns Sphinx roles into optional cross-references: a link where the target is documented on
  the site, the plain name in code where it is not (a private helper, numpy, CasADi);
* writes ``name: text`` parameter and attribute lists (not numpy's ``name : type``) as lists;
* turns other underlined headings (``Schemes``, ``Cache design``) into bold paragraphs, so they do
  not become headings of the API page;
* escapes ``] [`` and ``][`` in prose, which Markdown would read as a reference link.

The source files are not changed: only what the site shows.
"""
from __future__ import annotations

import re

import griffe

_NUMPY_SECTIONS = {"parameters", "other parameters", "params", "arguments", "args", "deprecated",
                   "raises", "exceptions", "warns", "warnings", "examples", "returns", "yields",
                   "receives", "attributes", "functions", "methods", "classes", "modules", "notes",
                   "see also", "references", "type aliases", "type parameters"}
_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|exc|obj|const|func):`([^`]+)`")
_FENCE = re.compile(r"^\s*(```|~~~)")


_ITEM_SECTIONS = {"parameters", "other parameters", "attributes", "returns", "raises"}
_COLON_ITEM = re.compile(r"^(\S[^:]{0,120}?):(?:\s+(.*))?$")


def _colon_style(lines: list[str], start: int) -> bool:
    """A section written as ``name: text`` lines rather than numpy's ``name : type``."""
    first = next((ln.strip() for ln in lines[start:] if ln.strip()), "")
    return bool(_COLON_ITEM.match(first)) and " : " not in first


def _colon_items(lines: list[str], i: int, indent: str, out: list[str]) -> int:
    """``name: text`` lines as a Markdown list, up to the first blank line; returns the next index."""
    while i < len(lines) and not lines[i].strip():
        i += 1
    while i < len(lines) and lines[i].strip():
        line = lines[i]
        body = line[len(indent):] if line.startswith(indent) else line.lstrip()
        m = _COLON_ITEM.match(body) if not body.startswith(" ") else None
        if m and "`" not in m.group(1):
            out.append(f"{indent}- `{m.group(1)}`: {m.group(2) or ''}".rstrip())
        elif m:
            out.append(f"{indent}- {body}")
        else:
            out.append(f"{indent}  {body.strip()}")
        i += 1
    out.append("")
    return i


def _heading(lines: list[str]) -> list[str]:
    out, i = [], 0
    while i < len(lines):
        a = lines[i]
        b = lines[i + 1] if i + 1 < len(lines) else ""
        title = a.strip()
        if title and re.fullmatch(r"\s*-{3,}\s*", b) and len(b.strip()) == len(title) and not title.startswith(">>>"):
            indent = a[: len(a) - len(a.lstrip())]
            if title == "Example":
                out += [f"{indent}Examples", f"{indent}--------"]
            elif title.lower() in _ITEM_SECTIONS and _colon_style(lines, i + 2):
                out += [f"{indent}**{title}**", ""]
                i = _colon_items(lines, i + 2, indent, out)
                continue
            elif title.lower() in _NUMPY_SECTIONS:
                out += [a, b]
            else:
                out += [f"{indent}**{title}**", ""]
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _fence_doctests(lines: list[str], in_examples_ok: bool = True) -> list[str]:
    """Fence doctest blocks that are not already in a fence or in a numpy Examples section."""
    out, i, fenced, section = [], 0, False, ""
    while i < len(lines):
        line = lines[i]
        if _FENCE.match(line):
            fenced = not fenced
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if not fenced and line.strip() and re.fullmatch(r"\s*-{3,}\s*", nxt):
            section = line.strip().lower()
        if not fenced and section != "examples" and line.lstrip().startswith(">>>"):
            indent = line[: len(line) - len(line.lstrip())]
            block = []
            while i < len(lines) and lines[i].strip():
                block.append(lines[i][len(indent):] if lines[i].startswith(indent) else lines[i].lstrip())
                i += 1
            out += [f"{indent}```pycon", *[indent + b for b in block], f"{indent}```"]
            continue
        out.append(line)
        i += 1
    return out


def _resolve(root: griffe.Module, obj: griffe.Object, target: str) -> str | None:
    target = target.lstrip(".")
    prefix = root.path + "."
    scopes = [target] if target.startswith(prefix) or target == root.path else []
    scope = obj
    while scope is not None:
        scopes.append(f"{scope.path}.{target}")
        scope = scope.parent
    for path in scopes:
        if not path.startswith(prefix) and path != root.path:
            continue
        try:
            found = root[path[len(prefix):]] if path != root.path else root
            return found.canonical_path if not found.is_alias or found.resolved else found.target_path
        except Exception:  # noqa: BLE001 - not found or an unresolvable alias: leave it plain
            continue
    return None


def _roles(root: griffe.Module, obj: griffe.Object, text: str) -> str:
    def repl(m: re.Match) -> str:
        raw = m.group(1).strip()
        explicit = re.fullmatch(r"(.+?)\s*<([^>]+)>", raw)
        if explicit:
            title, target = explicit.group(1), explicit.group(2)
        else:
            target = raw.lstrip("~")
            title = target.rsplit(".", 1)[-1] if raw.startswith("~") else target
        ident = _resolve(root, obj, target) or target.lstrip(".")
        return f'<autoref identifier="{ident}" optional><code>{title}</code></autoref>'
    return _ROLE.sub(repl, text)


def _escape_brackets(lines: list[str]) -> list[str]:
    out, fenced = [], False
    for line in lines:
        if _FENCE.match(line):
            fenced = not fenced
        if fenced or line.lstrip().startswith(">>>"):
            out.append(line)
            continue
        parts = re.split(r"(`+[^`]*`+)", line)            # leave code spans alone
        out.append("".join(p if p.startswith("`") else re.sub(r"\](\s?)\[", r"]\1\\[", p) for p in parts))
    return out


def _join_summary(lines: list[str]) -> list[str]:
    """The first paragraph on one line: Markdown renders it the same, and the API summary tables,
    which show a docstring's first line, then show the whole first sentence."""
    i = 0
    while i < len(lines) and not lines[i].strip():
        i += 1
    j = i
    while (j < len(lines) and lines[j].strip() and not re.fullmatch(r"\s*-{3,}\s*", lines[j])
           and not lines[j].lstrip().startswith((">>>", "```", "- ", "* ", "|"))):
        j += 1
    if j - i < 2 or (j < len(lines) and re.fullmatch(r"\s*-{3,}\s*", lines[j])):
        return lines
    return lines[:i] + [" ".join(ln.strip() for ln in lines[i:j])] + lines[j:]


def markdown_docstring(root: griffe.Module, obj: griffe.Object, text: str) -> str:
    lines = _heading(_join_summary(text.split("\n")))
    lines = _fence_doctests(lines)
    lines = _escape_brackets(lines)
    return _roles(root, obj, "\n".join(lines))


class MarkdownDocstrings(griffe.Extension):
    """Rewrite every docstring of a loaded package (see the module docstring)."""

    def on_package(self, *, pkg: griffe.Module, **kwargs) -> None:
        seen = set()

        def walk(obj):
            if id(obj) in seen or obj.is_alias:
                return
            seen.add(id(obj))
            if obj.docstring is not None:
                obj.docstring.value = markdown_docstring(pkg, obj, obj.docstring.value)
            for member in obj.members.values():
                walk(member)

        walk(pkg)
