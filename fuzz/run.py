"""Coverage-guided fuzzing with atheris: ``python -m fuzz.run TARGET [SECONDS]`` (``make fuzz``
runs every target), or ``--runs N`` for a repeatable run of N inputs (``make test``'s smoke). A crash (an exception other than voxray's, a non-finite image) stops the
run with the input saved under ``fuzz/findings/``; turn each into a regression test."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
TARGETS = ("nrrd", "nhdr", "metaimage", "mha", "nifti", "numpy", "npz", "tiff", "dicom", "api")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # `--runs N` (with libFuzzer's seed fixed) makes a run repeatable: what `make test` runs
    runs = None
    if "--runs" in argv:
        i = argv.index("--runs")
        runs = int(argv[i + 1])
        del argv[i : i + 2]
    target, seconds = argv[0], int(argv[1]) if len(argv) > 1 else 60
    if target not in TARGETS:
        raise SystemExit(f"unknown fuzz target {target!r}; choose one of {', '.join(TARGETS)}")
    import os

    # (a header may claim what this machine could hold; the fuzzer's ceiling is 4 GiB)
    os.environ.setdefault("VOXRAY_MAX_BYTES", str(1 << 30))
    import atheris

    with atheris.instrument_imports():
        import voxray  # noqa: F401

        from . import targets
        from .seeds import write_corpus

    corpus = HERE / "corpus"
    if not (corpus / "nrrd").exists():
        write_corpus(corpus)
    folder = targets.temp_folder()
    seeds = corpus / target
    if target in ("nhdr", "metaimage"):  # (their seeds' detached data files beside the input)
        for f in seeds.iterdir():
            if f.suffix in (".raw", ".zraw"):
                shutil.copy(f, folder / f.name)

    def one(data: bytes):
        if target == "api":
            targets.api_case(data)
        else:
            targets.load_bytes(target, data, folder)

    findings = HERE / "findings"
    findings.mkdir(exist_ok=True)
    dirs = [str(seeds)] if seeds.exists() else []
    atheris.Setup(
        [
            sys.argv[0],
            *([f"-runs={runs}", "-seed=1"] if runs is not None else [f"-max_total_time={seconds}"]),
            "-timeout=20",
            "-rss_limit_mb=4096",
            f"-artifact_prefix={findings}/{target}-",
            "-print_final_stats=1",
            *dirs,
        ],
        one,
    )
    atheris.Fuzz()
    return 0


if __name__ == "__main__":
    sys.exit(main())
