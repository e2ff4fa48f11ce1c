#!/usr/bin/env bash
# The wheel `make wheel` builds, installed into a fresh venv with no Rust toolchain on PATH,
# renders from the command line and from Python: what a user who runs `pip install` gets.
set -euo pipefail
wheel=$(ls target/wheels/voxray-*-abi3-*.whl | head -1)
python=${PYTHON:-python3}
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
"$python" -m venv "$d/venv"
"$d/venv/bin/pip" install --quiet --disable-pip-version-check -c requirements/runtime.txt "$wheel"
cd "$d"
env -i HOME="$HOME" PATH="$d/venv/bin:/usr/bin:/bin" bash -euo pipefail -c '
  if command -v cargo >/dev/null || command -v rustc >/dev/null; then
    echo "wheel test: a Rust toolchain is on PATH" >&2; exit 1
  fi
  voxray --version
  voxray render phantom:ct:32 --size 32x24 -o out.png
  python - <<PY
import pathlib, voxray
assert "site-packages" in voxray.__file__, voxray.__file__
from PIL import Image
assert Image.open("out.png").size == (32, 24)
img = voxray.render(voxray.datasets.phantom("ct", 24), size=(16, 16))
assert img.shape == (16, 16, 4) and img[..., 3].max() > 0
# the viewer serves its page and modules from the installed package
import urllib.request
v = voxray.view(voxray.datasets.phantom("ct", 16))
page = urllib.request.urlopen(v.url).read()
assert b"main.js" in page, page[:200]
js = urllib.request.urlopen(v.url.replace("/?", "/main.js?")).read()
assert b"import" in js
v.close()
try:
    import voxray_bench
except ImportError:
    pass
else:
    raise SystemExit("the wheel must not ship the benchmarks")
print("wheel: 1 passed, 0 failed")
PY
'
