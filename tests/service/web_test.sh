#!/usr/bin/env bash
# The web page of `regocal serve` in headless Chromium: it lists jobs and past runs (each with
# its downloads of the engine's VTK and CSV files), opens a finished job whose plots render (screenshot saved in OUT) and a finished diagnosis whose report
# renders, and an action without the token is refused by the server (the job keeps running).
#
# usage: tests/service/web_test.sh path/to/regocal [OUT]   (needs chromium and jq; exit 77 = skipped)
set -euo pipefail

REGOCAL=${1:-build/service/regocal}
OUT=${2:-build/web_test}
[[ -x "$REGOCAL" ]] || { echo "no regocal binary at '$REGOCAL'" >&2; exit 2; }
CHROMIUM=$(command -v chromium || command -v chromium-browser || true)
if [[ -z "$CHROMIUM" ]]; then
  echo "SKIP: no chromium (Debian package 'chromium', installed by scripts/setup.sh where apt can install it)"
  exit 77
fi
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
source "$(dirname "${BASH_SOURCE[0]}")/client_helpers.sh"
make_scratch_dir
fail() { echo "FAIL: $*" >&2; [[ -f "$tmp/err" ]] && cat "$tmp/err" >&2; exit 1; }
ok() { echo "ok: $*"; }

export REGOCAL_TOKEN=web-token
"$REGOCAL" serve --db "$tmp/store.db" --port 0 --workers 1 --threads-per-job 1 >"$tmp/out" 2>"$tmp/err" &
pid=$!
for _ in $(seq 1 100); do [[ -s "$tmp/out" ]] && break; sleep 0.1; done
url=$(head -n 1 "$tmp/out")
[[ "$url" == http://127.0.0.1:* ]] || fail "server did not print its URL (got '$url')"

# A tiny calibration (60 grains settling for T s per evaluation), submitted with the client.
job() { settle_job "web settle" web-test "$1" "$2" "$3"; }
job 4 0.5 0.1 >"$tmp/done.json"
"$REGOCAL" submit "$tmp/done.json" --server "$url" --wait --out "$tmp/done" --poll-s 0.2 >"$tmp/s1" 2>>"$tmp/err" || fail "finished job"
done_id=$(job_id "$tmp/s1")
# A finished diagnosis of the same job (one worker: before the long job takes it).
jq -n --slurpfile job "$tmp/done.json" '{name: "web gap", simulant: "web-test", job: $job[0], incumbent: {sliding_friction: 0.5},
  seeds: 5, effects: ["rolling_resistance"], max_refits: 0}' >"$tmp/diag.json"
"$REGOCAL" submit "$tmp/diag.json" --server "$url" --wait --out "$tmp/diag" --poll-s 0.2 >"$tmp/s3" 2>>"$tmp/err" || fail "diagnosis"
diag_id=$(job_id "$tmp/s3")
job 30 0.9 100 >"$tmp/long.json"  # 30 evaluations simulating 100 s each: it runs while the pages are looked at
"$REGOCAL" submit "$tmp/long.json" --server "$url" >"$tmp/s2" 2>>"$tmp/err" || fail "long job"
long_id=$(job_id "$tmp/s2")
for _ in $(seq 1 300); do
  [[ $("$REGOCAL" jobs show "$long_id" --server "$url" | jq -r .state) == running ]] && break
  sleep 0.1
done
ok "server at $url: job $done_id and diagnosis $diag_id succeeded, job $long_id running"

# Headless Chromium: the DOM after the page's scripts ran (virtual time lets fetches and images finish).
page() {  # page HASH FILE
  timeout 60 "$CHROMIUM" --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --user-data-dir="$tmp/profile" \
    --virtual-time-budget=10000 --dump-dom "$url/$1" >"$2" 2>>"$tmp/chromium.log" || fail "chromium on $1: $(tail -5 "$tmp/chromium.log")"
  grep -q 'data-ready="yes"' "$2" || fail "the page $1 did not finish: $(head -c 2000 "$2")"
}

page "#jobs" "$tmp/jobs.html"
grep -q "data-job=\"$done_id\"" "$tmp/jobs.html" && grep -q "data-job=\"$long_id\"" "$tmp/jobs.html" || fail "jobs list: $(grep -o '<table id="jobs".*</table>' "$tmp/jobs.html" | head -c 2000)"
grep -q 'state-succeeded">succeeded' "$tmp/jobs.html" && grep -q 'state-running">running' "$tmp/jobs.html" || fail "jobs list states"
grep -q "data-cancel-job=\"$long_id\"" "$tmp/jobs.html" || fail "no cancel button for the running job"
ok "jobs page lists job $done_id succeeded and job $long_id running with a cancel button"

page "#runs" "$tmp/runs.html"
stored=$("$REGOCAL" runs list --db "$tmp/store.db" --limit 10000 2>/dev/null | wc -l)
listed=$(grep -o 'href="#run/[0-9a-f]*"' "$tmp/runs.html" | wc -l)
[[ $listed -ge 1 && $listed -eq $stored ]] || fail "runs page lists $listed runs, the store holds $stored"
key=$(grep -o 'href="#run/[0-9a-f]*"' "$tmp/runs.html" | head -1 | sed 's/.*#run\/\([0-9a-f]*\)"/\1/')
page "#run/$key" "$tmp/run.html"
grep -q '<h3>Inputs</h3>' "$tmp/run.html" && grep -q 'packing_fraction' "$tmp/run.html" || fail "run page $key"
# Every listed run has a files link; the server simulated these, so the run page offers its engine files.
files_links=$(grep -o 'data-files="[0-9a-f]*"' "$tmp/runs.html" | wc -l)
[[ $files_links -eq $stored ]] || fail "runs page: $files_links files links for $stored runs"
page "#run/$key/files" "$tmp/run_files.html"
for f in particles.vtk walls.vtk particles.csv; do
  grep -q "href=\"/v1/simulations/$key/files/$f\" download=\"\" data-run-file=\"$f\"" "$tmp/run_files.html" \
    || fail "run page $key: no download of $f: $(grep -o '<table id="run-files".*</table>' "$tmp/run_files.html" | head -c 2000)"
done
ok "runs page has a files link per run; run $key offers particles.vtk, walls.vtk and particles.csv for download"
page "#runs?experiment=repose" "$tmp/runs_none.html"
[[ $(grep -o 'href="#run/' "$tmp/runs_none.html" | wc -l) == 0 ]] || fail "search by experiment=repose listed box_settle runs"
ok "runs page lists the $stored stored runs, opens one, and a search by experiment narrows them"

page "#job/$done_id" "$tmp/job.html"
for id in parameters targets misfit-history plots; do grep -q "id=\"$id\"" "$tmp/job.html" || fail "job page has no #$id"; done
grep -q 'sliding_friction' "$tmp/job.html" || fail "job page: no parameter row"
plots=$(grep -o 'data-plot="[^"]*"' "$tmp/job.html" | wc -l)
rendered=$(grep -o 'data-rendered="yes"' "$tmp/job.html" | wc -l)
[[ $plots -ge 2 && $rendered -eq $plots ]] || fail "job page: $rendered of $plots plots rendered: $(grep -o '<img[^>]*>' "$tmp/job.html")"
timeout 60 "$CHROMIUM" --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --user-data-dir="$tmp/profile" --hide-scrollbars \
  --window-size=1280,2400 --virtual-time-budget=10000 --screenshot="$OUT/job_$done_id.png" "$url/#job/$done_id" >>"$tmp/chromium.log" 2>&1 \
  || fail "screenshot"
[[ -s "$OUT/job_$done_id.png" ]] || fail "no screenshot"
ok "job page shows parameters, targets, misfit history, ridge report and $rendered rendered plots; screenshot $OUT/job_$done_id.png"

# A finished diagnosis: its report.md rendered, its plots drawn.
page "#diagnosis/$diag_id" "$tmp/diagnosis.html"
grep -q 'id="report"' "$tmp/diagnosis.html" && grep -q '<table>' "$tmp/diagnosis.html" && grep -q 'rolling_resistance' "$tmp/diagnosis.html" \
  || fail "diagnosis page: $(head -c 2000 "$tmp/diagnosis.html")"
dplots=$(grep -o 'data-plot="[^"]*"' "$tmp/diagnosis.html" | wc -l)
drendered=$(grep -o 'data-rendered="yes"' "$tmp/diagnosis.html" | wc -l)
[[ $dplots -ge 2 && $drendered -eq $dplots ]] || fail "diagnosis page: $drendered of $dplots plots rendered"
page "#diagnoses" "$tmp/diagnoses.html"
grep -q "href=\"#diagnosis/$diag_id\"" "$tmp/diagnoses.html" || fail "diagnoses list"
ok "diagnosis $diag_id: listed, its report.md rendered with tables and $drendered plots drawn"

# The cancel action with no token in the page's memory: it goes without one, the server refuses
# it, and the page asks for the token.
page "#job/$long_id/cancel" "$tmp/cancel.html"
grep -q 'refused by the server: 401' "$tmp/cancel.html" && grep -q 'id="token-input"' "$tmp/cancel.html" \
  || fail "cancel without a token: $(grep -o '<div id="notice".*</div>' "$tmp/cancel.html" | head -c 1000)"
j=$("$REGOCAL" jobs show "$long_id" --server "$url")
[[ $(jq -r .state <<<"$j") == running && $(jq -r .cancel_requested <<<"$j") == false ]] || fail "the job changed: $j"
ok "cancel without a token refused (401), job $long_id still running"
"$REGOCAL" jobs cancel "$long_id" --server "$url" >/dev/null
kill -TERM "$pid"
wait "$pid" || fail "server exit"
pid=""
echo "web: all passed"
