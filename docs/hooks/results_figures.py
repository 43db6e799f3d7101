"""MkDocs hook: files committed outside ``docs/`` that the site shows (the figures of ``results/``,
the recording format of ``recordings/README.md``)."""

from __future__ import annotations

from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files


def on_files(files: Files, *, config: MkDocsConfig) -> Files:
    """Add every ``results/**/*.png`` beside the pages, so that a page's image
    ``results/RUN/NAME.png`` is checked and shown like a file of ``docs/``."""
    results = Path(config.docs_dir).parent / "results"
    for png in sorted(results.rglob("*.png")):
        uri = f"results/{png.relative_to(results).as_posix()}"
        files.append(File.generated(config, uri, abs_src_path=str(png)))
    readme = Path(config.docs_dir).parent / "recordings" / "README.md"
    files.append(File.generated(config, "recording-format.md", abs_src_path=str(readme)))
    return files
