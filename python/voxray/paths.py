"""Where output goes: one rule for every writer, in Python and on the command line."""

from __future__ import annotations

from pathlib import Path


def output_path(path, *, overwrite: bool = False, parents: bool = False) -> Path:
    """`path`, checked before anything is written to it: an existing file is refused unless
    `overwrite`, and a missing folder unless `parents` (then it is made). The messages name the
    keywords; the command line gives them as its flags (`--force`, `--parents`)."""
    p = Path(path)
    if p.exists() and not overwrite:
        raise FileExistsError(f"{p}: already exists; pass overwrite=True to replace it")
    folder = p.parent
    if not folder.exists():
        if not parents:
            raise FileNotFoundError(
                f"{p}: the folder {folder} does not exist; pass parents=True to create it"
            )
        folder.mkdir(parents=True, exist_ok=True)
    return p


def write_json(
    d, path=None, indent: int = 2, *, overwrite: bool = False, parents: bool = False
) -> str:
    """`d` as JSON text, also written to `path` when one is given (by the rule above)."""
    import json

    text = json.dumps(d, indent=indent)
    if path is not None:
        output_path(path, overwrite=overwrite, parents=parents).write_text(text + "\n")
    return text
