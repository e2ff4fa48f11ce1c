"""A fuzzing campaign as the hardening issue ran it: mutated files of every format and hostile
argument sets, each case in a child process under a 4 GiB address-space limit and a 20 s
timeout; counts every outcome. ``python -m fuzz.campaign [FILES] [API_CASES] [SEED]``."""

from __future__ import annotations

import json
import os
import random
import re
import resource
import select
import shutil
import struct
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
LIMIT_BYTES = 4 << 30
TIMEOUT_S = 20.0
EDGE = [
    0.0,
    -1.0,
    1.0,
    0.5,
    1e-300,
    1e300,
    float("nan"),
    float("inf"),
    -float("inf"),
    1e-9,
    255.0,
    1e9,
    2.0**64,
    -(2.0**63),
    3.0,
    1e38,
    -1e-7,
]
HOSTILE_FIELDS = [
    "99999999999",
    "-1",
    "nan",
    "1e308",
    "0",
    "3.0",
    "-99999999999999999999",
    "inf",
    "",
    "4 4",
    "1 2 3 4 5 6 7 8 9",
    "x",
]
HOSTILE_PATHS = [
    "../../../../etc/passwd",
    "/etc/hostname",
    "/dev/zero",
    "/dev/urandom",
    "x" * 5000,
    "",
    ".",
    "..",
    "LIST",
    "missing.raw",
    "/",
    "%d.raw",
]


def _mutate_text(data: bytes, rnd: random.Random) -> bytes:
    """Edits a text header: a number set to a hostile value, or the data file pointed elsewhere."""
    head, sep, body = data.partition(b"\n\n") if data.startswith(b"NRRD") else (data, b"", b"")
    lines = head.split(b"\n")
    i = rnd.randrange(len(lines))
    line = lines[i].decode("latin-1")
    if re.search(r"(data file|ElementDataFile)", line) and rnd.random() < 0.6:
        key = line.split("=" if "=" in line else ":", 1)[0]
        sepc = " = " if "=" in line else ": "
        line = key.rstrip() + sepc + rnd.choice(HOSTILE_PATHS)
    elif re.search(r"-?\d", line):
        line = re.sub(
            r"-?\d+(\.\d+)?", lambda m: rnd.choice(HOSTILE_FIELDS), line, count=rnd.randint(1, 3)
        )
    else:
        line = line + " " + rnd.choice(HOSTILE_FIELDS)
    lines[i] = line.encode("latin-1")
    return b"\n".join(lines) + sep + body


def mutate(data: bytes, text: bool, rnd: random.Random) -> bytes:
    k = rnd.random()
    if text and k < 0.5:
        return _mutate_text(data, rnd)
    b = bytearray(data)
    if k < 0.7 and b:
        for _ in range(rnd.randint(1, 8)):
            j = rnd.randrange(len(b))
            b[j] ^= 1 << rnd.randrange(8)
    elif k < 0.85:
        b = b[: rnd.randrange(len(b) + 1)]
    elif b:
        j = rnd.randrange(len(b))
        b[j : j + 4] = struct.pack("<i", rnd.choice([-1, 2**31 - 1, -(2**31), 0, 65535, 10**9]))
    return bytes(b)


def api_bytes(rnd: random.Random) -> bytes:
    pick = bytes([rnd.randrange(8)])
    vals = [rnd.choice(EDGE) if rnd.random() < 0.7 else rnd.uniform(-2, 300) for _ in range(8)]
    return pick + struct.pack("<8d", *vals)


def _limits():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))


def worker():
    """Reads cases (JSON lines) and writes one outcome line each."""
    import warnings

    warnings.simplefilter("ignore")
    from . import targets

    for line in sys.stdin:
        case = json.loads(line)
        try:
            if case["target"] == "api":
                out = targets.api_case(bytes.fromhex(case["data"]))
            else:
                data = Path(case["path"]).read_bytes()
                out = targets.load_bytes(case["target"], data, Path(case["path"]).parent)
        except targets.Finding as e:
            out = f"finding: {e}"
        except MemoryError:
            out = "out of memory"
        except Exception as e:  # noqa: BLE001 (what the campaign counts)
            out = f"other {type(e).__name__}: {str(e)[:200]}"
        sys.stdout.write(json.dumps(out) + "\n")
        sys.stdout.flush()


class Child:
    def __init__(self):
        self.p = subprocess.Popen(
            [sys.executable, "-m", "fuzz.campaign", "--worker"],
            cwd=HERE.parent,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            preexec_fn=_limits,
            # (a header may claim what this machine could hold: a lower ceiling here)
            env={**os.environ, "VOXRAY_MAX_BYTES": str(1 << 30)},
        )

    def run(self, case) -> str:
        self.p.stdin.write(json.dumps(case) + "\n")
        self.p.stdin.flush()
        ready, _, _ = select.select([self.p.stdout], [], [], TIMEOUT_S)
        if not ready:
            self.p.kill()
            return "hang"
        line = self.p.stdout.readline()
        if not line:
            code = self.p.wait()
            return f"crash (signal {-code})" if code < 0 else f"crash (exit {code})"
        return json.loads(line)

    def close(self):
        if self.p.poll() is None:
            self.p.stdin.close()
            self.p.wait(timeout=10)


def campaign(n_files: int, n_api: int, seed: int = 1) -> Counter:
    from .seeds import SUFFIXES, write_corpus

    rnd = random.Random(seed)
    root = Path(tempfile.mkdtemp(prefix="voxray-campaign-"))
    seeds = write_corpus(root / "seeds")
    work = root / "cases"
    work.mkdir()
    kinds = sorted(seeds)
    counts: Counter = Counter()
    examples: dict[str, str] = {}
    child = Child()

    def run(case, label):
        nonlocal child
        out = child.run(case)
        kind = out if out in ("loaded", "refused", "ok") else out.split(":")[0]
        counts[(label, kind)] += 1
        if kind not in ("loaded", "refused", "ok"):
            examples.setdefault(f"{label}/{kind}", f"{out} <- {case.get('path', case.get('data'))}")
            if child.p.poll() is not None or out == "hang":
                child = Child()

    for i in range(n_files):
        target = kinds[i % len(kinds)]
        src = rnd.choice(seeds[target])
        folder = work / f"{i % 64}"
        if not folder.exists():
            folder.mkdir()
            for t in ("nhdr", "metaimage"):
                for f in (root / "seeds" / t).iterdir():
                    if f.suffix in (".raw", ".zraw"):
                        shutil.copy(f, folder / f.name)
        data = mutate(src.read_bytes(), target in ("nhdr", "metaimage", "nrrd", "mha"), rnd)
        p = folder / f"input{SUFFIXES[target]}"
        p.write_bytes(data)
        keep = folder / f"case{i}{SUFFIXES[target]}"
        shutil.copy(p, keep)
        run({"target": target, "path": str(p)}, target)
        keep.unlink()
    for _ in range(n_api):
        run({"target": "api", "data": api_bytes(rnd).hex()}, "api")
    child.close()
    shutil.rmtree(root, ignore_errors=True)
    counts["_examples"] = examples  # type: ignore[assignment]
    return counts


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--worker"]:
        worker()
        return 0
    n_files = int(argv[0]) if argv else 20000
    n_api = int(argv[1]) if len(argv) > 1 else 8000
    seed = int(argv[2]) if len(argv) > 2 else 1
    counts = campaign(n_files, n_api, seed)
    examples = counts.pop("_examples")
    by_kind: Counter = Counter()
    for (label, kind), n in sorted(counts.items()):
        by_kind[kind] += n
        print(f"{label:10s} {kind:28s} {n}")
    print("total:", dict(by_kind))
    for k, v in examples.items():
        print(f"  {k}: {v[:300]}")
    bad = {k: v for k, v in by_kind.items() if k not in ("loaded", "refused", "ok")}
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
