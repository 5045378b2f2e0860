#!/usr/bin/env bash
# Browser check of `shatter report`: a small run is rendered and reported, a tiny campaign is
# analysed and reported, and both pages are opened in headless Chromium (Debian's `chromium`,
# installed if missing).
#
# Method:
# 1. `chromium --headless --screenshot` renders each page to target/browser-check/report.png and
#    campaign.png.
# 2. A copy of the page gets a probe script: one at the top of <head> records every error event
#    (script errors, and resource load errors, caught in the capture phase) and every
#    console.error call; one at the end of <body> waits for the load event and writes
#    "SHATTER-CHECK images=N broken=B errors=E" into the DOM, counting an image as broken unless
#    it is complete with naturalWidth > 0. `chromium --headless --dump-dom` prints the DOM after
#    the page settles (--virtual-time-budget) and the marker is read back from it.
# 3. Chromium's own log (--enable-logging=stderr) must hold no CONSOLE line from the page: the
#    report has no script, so any console message is a problem.
# The checker first proves itself on a deliberately broken page (a corrupt image and a
# console.error), which it must flag.
set -euo pipefail
cd "$(dirname "$0")/../.."
start=$(date +%s)

if ! command -v chromium >/dev/null 2>&1; then
    echo "browser check: installing Debian's chromium"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi

out="$PWD/target/browser-check"
rm -rf "$out"
mkdir -p "$out"
shatter=(cargo run --release --quiet --)
"${shatter[@]}" impact --radius-mm 1.5 --velocity-m-s 150 --max-time-us 12 --snapshot-every-us 4 \
    -o "$out/run" >/dev/null
"${shatter[@]}" render "$out/run" --time-us 4 >/dev/null
"${shatter[@]}" report "$out/run" >/dev/null
# Two energies x two realizations of the same small ball: enough for K_c and every figure.
cat >"$out/campaign.toml" <<'TOML'
seed = 1
realizations = 2
max_time_us = 15
[[samples]]
kind = "crystalline"
radius_mm = 1.5
energies_j = [0.05, 0.2, 0.4]
TOML
"${shatter[@]}" campaign "$out/campaign.toml" --out "$out/campaign" >/dev/null 2>&1
"${shatter[@]}" report "$out/campaign" >/dev/null

browser=(chromium --headless --no-sandbox --disable-gpu --no-first-run --hide-scrollbars
    --disable-extensions --allow-file-access-from-files --user-data-dir="$out/profile")

# Inserts the probe into a copy of page $1 as $2.
probe() {
    python3 - "$1" "$2" <<'PY'
import sys
page = open(sys.argv[1], encoding="utf-8").read()
head = """<script>window.__shatterErrors=0;
window.addEventListener('error',function(){window.__shatterErrors++;},true);
var __ce=console.error;console.error=function(){window.__shatterErrors++;__ce.apply(console,arguments);};
</script>"""
tail = """<script>window.addEventListener('load',function(){
var imgs=Array.prototype.slice.call(document.images);
var broken=imgs.filter(function(i){return !(i.complete&&i.naturalWidth>0);}).length;
var p=document.createElement('pre');
p.textContent='SHATTER-CHECK images='+imgs.length+' broken='+broken+' errors='+window.__shatterErrors;
document.body.appendChild(p);});</script>"""
page = page.replace("<head>", "<head>\n" + head, 1).replace("</body>", tail + "\n</body>", 1)
open(sys.argv[2], "w", encoding="utf-8").write(page)
PY
}

# Prints the marker line of page $1; its browser log goes to $2.
marker() {
    timeout 120 "${browser[@]}" --enable-logging=stderr --v=0 --virtual-time-budget=10000 \
        --dump-dom "file://$1" 2>"$2" | grep -o 'SHATTER-CHECK images=[0-9]* broken=[0-9]* errors=[0-9]*' || true
}

# Self-test: a corrupt image and a console error must be caught.
cat >"$out/broken.html" <<'HTML'
<!DOCTYPE html><html><head><meta charset="utf-8"><title>broken</title></head><body>
<img src="data:image/png;base64,AAAA" alt="corrupt"><script>console.error("boom");</script>
</body></html>
HTML
probe "$out/broken.html" "$out/broken_probe.html"
bad=$(marker "$out/broken_probe.html" "$out/broken.log")
echo "browser check, self-test on a broken page: $bad"
if [[ "$bad" != "SHATTER-CHECK images=1 broken=1 errors="[1-9]* ]] || ! grep -q CONSOLE "$out/broken.log"; then
    echo "browser check: the checker failed to flag a broken page" >&2
    exit 1
fi

# Each page: a screenshot, then every image loaded and no error. A run report holds the pictures
# of render/ and its own figures in report/; a campaign report the figures of analysis/.
status=0
check_page() { # name, page, expected image count
    timeout 120 "${browser[@]}" --window-size=1280,4000 --screenshot="$out/$1.png" \
        "file://$2" 2>"$out/$1-screenshot.log"
    test -s "$out/$1.png" || { echo "browser check: no screenshot of $1" >&2; status=1; return; }
    probe "$2" "$out/$1_probe.html"
    local got
    got=$(marker "$out/$1_probe.html" "$out/$1.log")
    echo "browser check, $1: $got"
    if [[ "$got" != "SHATTER-CHECK images=$3 broken=0 errors=0" ]]; then
        echo "browser check: expected $3 loaded images and no error in $1" >&2
        status=1
    fi
    if grep CONSOLE "$out/$1.log"; then
        echo "browser check: console messages from $1 (above)" >&2
        status=1
    fi
}
n_run=$(find "$out/run/render" "$out/run/report" -name '*.png' | wc -l)
n_campaign=$(find "$out/campaign/analysis" -name '*.png' | wc -l)
if [[ $n_run -lt 6 || $n_campaign -lt 5 ]]; then
    echo "browser check: expected 3 pictures and 3 figures of the run and 5 or more campaign figures; found $n_run and $n_campaign" >&2
    status=1
fi
check_page report "$out/run/report.html" "$n_run"
check_page campaign "$out/campaign/report.html" "$n_campaign"
echo "browser check: screenshots $out/report.png and campaign.png, $(( $(date +%s) - start )) s"
if [[ $status -eq 0 ]]; then echo "browser check: passed"; else echo "browser check: FAILED"; fi
exit $status
