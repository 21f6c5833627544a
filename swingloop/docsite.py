"""The documentation site's MkDocs hooks (``mkdocs.yml``: ``hooks``).

The pages are written to read on GitHub: ``README.md`` and ``BENCHMARKS.md`` at the root,
the user guide under ``docs/``, links relative to each file. The site is ``docs/`` plus
those two files (the README as its home page), so a link written for GitHub
(``docs/guide/scenarios.md`` in the README, ``../../BENCHMARKS.md`` in a guide page) is
rewritten to the site's own path. A link to anything else outside ``docs/`` is left as it
is, and MkDocs reports it as not found (``mkdocs build --strict`` fails on it): the pages
name source files in code spans, never as links.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
# repository files served as pages besides docs/: repository path -> path in the site
EXTRA_PAGES = {"README.md": "index.md", "BENCHMARKS.md": "BENCHMARKS.md"}

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)((?:\s+\"[^\"]*\")?\))")
CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)*?\1", re.S)


def site_path(repo_path: str) -> str | None:
    """The site path of a repository file (posix, relative to the root), or None when the
    site does not hold it."""
    if repo_path in EXTRA_PAGES:
        return EXTRA_PAGES[repo_path]
    if repo_path.startswith("docs/"):
        return repo_path[len("docs/"):]
    return None


def _rewrite(target: str, page_repo: str, page_site: str) -> str:
    if re.match(r"^[a-z][a-z0-9+.-]*:|^#|^/", target, re.I):
        return target  # a URL, an anchor on this page, or an absolute path (left to MkDocs)
    path, sep, anchor = target.partition("#")
    repo = posixpath.normpath(posixpath.join(posixpath.dirname(page_repo), path))
    site = site_path(repo)
    if site is None:
        return target
    rel = posixpath.relpath(site, posixpath.dirname(page_site) or ".")
    return rel + sep + anchor


def rewrite_links(markdown: str, page_repo: str) -> str:
    """``markdown`` of the repository file ``page_repo`` with its relative links rewritten
    to the site's paths (fenced code and code spans untouched; a link's text may span
    lines)."""
    page_site = site_path(page_repo) or page_repo
    out: list[str] = []
    prose: list[str] = []
    fence = ""
    for line in markdown.splitlines(keepends=True):
        m = FENCE.match(line)
        if fence:
            out.append(line)
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence):
                fence = ""
            continue
        if m:
            out.append(_prose("".join(prose), page_repo, page_site))
            prose, fence = [], m.group(1)
            out.append(line)
            continue
        prose.append(line)
    out.append(_prose("".join(prose), page_repo, page_site))
    return "".join(out)


def _prose(text: str, page_repo: str, page_site: str) -> str:
    parts, last = [], 0
    for span in CODE_SPAN.finditer(text):  # links outside code spans only
        parts.append(_links(text[last:span.start()], page_repo, page_site))
        parts.append(span.group(0))
        last = span.end()
    parts.append(_links(text[last:], page_repo, page_site))
    return "".join(parts)


def _links(text: str, page_repo: str, page_site: str) -> str:
    return LINK.sub(lambda m: m.group(1) + _rewrite(m.group(2), page_repo, page_site)
                    + m.group(3), text)


def repo_path_of(page: Any) -> str:
    """The repository path of a MkDocs page (its source file relative to the root)."""
    return Path(page.file.abs_src_path).resolve().relative_to(ROOT).as_posix()


def on_files(files: Any, config: Any) -> Any:
    """Add the root pages (README as the home page, BENCHMARKS) to the site's files."""
    from mkdocs.structure.files import File

    for repo, site in EXTRA_PAGES.items():
        files.append(File.generated(config, site, abs_src_path=str(ROOT / repo)))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Every page's relative links rewritten from repository paths to the site's."""
    return rewrite_links(markdown, repo_path_of(page))
