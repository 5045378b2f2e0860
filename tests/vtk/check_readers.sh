#!/usr/bin/env bash
# VTK's own reader and meshio read a small run's snapshots written in ASCII and in compressed
# binary (`--vtk-encoding`), and must get the same values from both, bit for bit
# (check_readers.py). The Python packages go into a venv cached under target/vtk-check/ (about
# 20 s to install the first time). The checker first proves itself on a copy of the ASCII
# series with one value changed in its last bit, which it must flag.
set -euo pipefail
cd "$(dirname "$0")/../.."
start=$(date +%s)

out="$PWD/target/vtk-check"
venv="$out/venv"
mkdir -p "$out"
if ! "$venv/bin/python" -c "import vtkmodules.vtkIOXML, meshio" 2>/dev/null; then
    echo "vtk readers: installing vtk and meshio into $venv"
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check vtk==9.7.2 meshio==5.3.5 numpy==2.4.6
fi
py="$venv/bin/python"

rm -rf "$out/ascii" "$out/binary" "$out/altered"
shatter=(cargo run --release --quiet --)
# Snapshots at 0, 3 and 6 us: at rest (no broken bond: empty arrays), then breaking.
for enc in ascii binary; do
    "${shatter[@]}" impact --radius-mm 1.5 --velocity-m-s 150 --max-time-us 6 \
        --snapshot-every-us 3 --vtk-encoding "$enc" -o "$out/$enc" >/dev/null
done

# Self-test: the last snapshot's first radius, one bit away, must be caught.
cp -r "$out/ascii" "$out/altered"
"$py" - "$out/altered/vtk/particles_000002.vtu" <<'PY'
import sys
import numpy as np
path = sys.argv[1]
lines = open(path).read().split("\n")
k = next(i for i, l in enumerate(lines) if 'Name="radius"' in l) + 1
lines[k] = repr(float(np.nextafter(float(lines[k]), np.inf)))
open(path, "w").write("\n".join(lines))
PY
if "$py" tests/vtk/check_readers.py "$out/altered/vtk" "$out/binary/vtk" >"$out/self-test.log" 2>&1 \
    || ! grep -q "radius differs" "$out/self-test.log"; then
    cat "$out/self-test.log" >&2
    echo "vtk readers: the checker failed to flag a value changed by one bit" >&2
    exit 1
fi
echo "vtk readers, self-test: a value one bit off is flagged ($(grep -c 'radius differs' "$out/self-test.log") reader(s))"

status=0
"$py" tests/vtk/check_readers.py "$out/ascii/vtk" "$out/binary/vtk" || status=1
echo "vtk readers: $(( $(date +%s) - start )) s"
exit $status
