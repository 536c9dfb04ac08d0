"""mkdocs hooks (mkdocs.yml ``hooks:``): repository files that the docs pages link to.

The generated reports link to files outside ``docs/`` (the thesis figures in ``figures/``, an
example template), which mkdocs does not see. Each such link is rewritten to a copy of the file
under ``repo/`` in the site, and the file is added to the build: the sources stay where they are,
the site holds the same bytes, and the strict build checks every such link as it checks the others.
"""
from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File, InclusionLevel

SITE_DIR = "repo"                                        # where the copies go in the site
_LINK = re.compile(r"(\]\()([^)\s]+)((?:\s+\"[^\"]*\")?\))")   # [text](target) and ![alt](target "title")
_outside: dict[str, str] = {}                            # page src_uri + target -> repository path


def _repo_path(docs_dir: Path, page_uri: str, target: str) -> str | None:
    """The repository-relative path of a link target outside docs/, or None."""
    if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", target) or target.startswith(("#", "/")):
        return None
    path = target.split("#", 1)[0]
    if not path:
        return None
    full = (docs_dir / posixpath.dirname(page_uri) / path).resolve()
    root = docs_dir.parent.resolve()
    if full.is_relative_to(docs_dir.resolve()) or not full.is_relative_to(root) or not full.is_file():
        return None
    return full.relative_to(root).as_posix()


def on_files(files, config):
    docs_dir = Path(config["docs_dir"])
    needed = set()
    for f in files.documentation_pages():
        for m in _LINK.finditer(Path(f.abs_src_path).read_text(encoding="utf-8")):
            rel = _repo_path(docs_dir, f.src_uri, m.group(2))
            if rel is not None:
                _outside[f.src_uri + "\0" + m.group(2)] = rel
                needed.add(rel)
    for rel in sorted(needed):
        files.append(File.generated(config, f"{SITE_DIR}/{rel}", abs_src_path=str(docs_dir.parent.resolve() / rel),
                                    inclusion=InclusionLevel.INCLUDED))   # also where exclude_docs matches (*.py)
    return files


def on_page_markdown(markdown, page, config, files):
    def rewrite(m):
        rel = _outside.get(page.file.src_uri + "\0" + m.group(2))
        if rel is None:
            return m.group(0)
        here = posixpath.dirname(page.file.src_uri)
        return m.group(1) + posixpath.relpath(f"{SITE_DIR}/{rel}", here or ".") + m.group(3)
    return _LINK.sub(rewrite, markdown)
