#!/usr/bin/env bash
# End-to-end check of `regocal serve` with curl: submit, poll, result; an identical resubmission
# served from the cache; cancel; bad requests; SIGKILL mid-job, restart on the same database, the
# job finishes and no evaluation is repeated, with a run files directory per stored run and no
# partial one; the client (`regocal submit`, `regocal jobs`, no
# curl): a job file with a config_file reference submitted and followed to result.json and its
# plots, listed, shown and cancelled; SIGTERM exits 0.
#
# usage: tests/service/integration.sh [path/to/regocal]     (needs curl and jq)
set -euo pipefail

REGOCAL=${1:-build/service/regocal}
[[ -x "$REGOCAL" ]] || { echo "no regocal binary at '$REGOCAL'" >&2; exit 2; }
REGOCAL="$(cd "$(dirname "$REGOCAL")" && pwd)/$(basename "$REGOCAL")"  # the client step runs from another folder
ROOT_DIR="$(cd "$(dirname "$0")/../.." && pwd)"
source "$(dirname "${BASH_SOURCE[0]}")/client_helpers.sh"
make_scratch_dir
export REGOCAL_TOKEN=integration-token
AUTH=(-H "Authorization: Bearer $REGOCAL_TOKEN")
DB="$tmp/store.db"
run=0

fail() { echo "FAIL: $*" >&2; for f in "$tmp"/err.*; do echo "--- $f" >&2; cat "$f" >&2; done; exit 1; }
ok() { echo "ok: $*"; }

start_server() {
  run=$((run + 1))
  # The first server starts without OMP_WAIT_POLICY: the CLI must choose a policy itself (main.cpp).
  local envargs=()
  [[ $run == 1 ]] && envargs=(-u OMP_WAIT_POLICY)
  env "${envargs[@]}" "$REGOCAL" serve --db "$DB" --port 0 --workers 1 --threads-per-job 1 >"$tmp/out.$run" 2>"$tmp/err.$run" &
  pid=$!
  for _ in $(seq 1 100); do
    [[ -s "$tmp/out.$run" ]] && break
    sleep 0.1
  done
  url=$(head -n 1 "$tmp/out.$run")
  [[ "$url" == http://127.0.0.1:* ]] || fail "server did not print its URL (got '$url')"
}

# GET a path, print the body; fail on a non-200 status.
get() { curl -sS -f "$url$1"; }

# Polls a job until jq filter $2 is true (timeout $3 s).
wait_job() {
  local path=$1 filter=$2 timeout=${3:-120} j
  for _ in $(seq 1 $((timeout * 10))); do
    j=$(get "$path")
    if [[ $(jq -r "$filter" <<<"$j") == "true" ]]; then echo "$j"; return 0; fi
    sleep 0.1
  done
  fail "timed out on $path ($filter): $j"
}

stored_runs() { "$REGOCAL" runs list --db "$DB" --limit 10000 2>/dev/null | wc -l; }

# A tiny calibration: 60 particles settling for $4 s (default 0.1) per evaluation (the kinetic
# energy threshold is never reached, so every evaluation runs that long), friction
# against a packing fraction of $3 (default 0.5; 0.9 is never reached, so the job does not
# converge early and runs long enough to be cancelled or killed).
job() { settle_job "integration settle" "$2" "$1" "${3:-0.5}" "${4:-0.1}"; }

submit() {  # prints "status body"
  curl -sS -o "$tmp/body" -w '%{http_code}' "${AUTH[@]}" -H 'Content-Type: application/json' --data-binary "$1" "$url/v1/jobs"
}

start_server
[[ $(get /v1/health | jq -r .status) == ok ]] || fail health
ok "server up at $url"
# Its choice (engine/evaluator/concurrency.hpp): a bounded spin on an idle machine, PASSIVE when
# anything else is runnable (here, usually: the other tests).
policy=$(tr '\0' '\n' < "/proc/$pid/environ" | grep -x -e 'OMP_WAIT_POLICY=PASSIVE' -e 'GOMP_SPINCOUNT=10000000' || true)
[[ -n $policy ]] || fail "started without OMP_WAIT_POLICY, the server set neither PASSIVE nor its bounded spin"
ok "started without OMP_WAIT_POLICY, the server re-executed itself with $policy (same PID)"

# --- submit, poll, result ---
code=$(submit "$(job 3 itest)")
[[ $code == 202 ]] || fail "submit: $code $(cat "$tmp/body")"
job1=$(jq -r .url "$tmp/body")
j=$(wait_job "$job1" '.state == "succeeded" or .state == "failed"')
[[ $(jq -r .state <<<"$j") == succeeded ]] || fail "job 1: $j"
sim1=$(jq .result.evaluations_simulated <<<"$j")
[[ $sim1 -ge 2 && $(stored_runs) -eq $sim1 ]] || fail "job 1 simulated $sim1, stored $(stored_runs)"
ok "job 1 succeeded: $sim1 evaluations simulated, friction $(jq .result.parameters.sliding_friction.value <<<"$j")"

# --- identical resubmission: all from the cache ---
code=$(submit "$(job 3 itest)")
[[ $code == 202 ]] || fail "resubmit: $code"
j=$(wait_job "$(jq -r .url "$tmp/body")" '.state == "succeeded" or .state == "failed"')
[[ $(jq .result.evaluations_simulated <<<"$j") == 0 && $(jq .result.evaluations_cached <<<"$j") == "$sim1" ]] || fail "resubmission: $j"
ok "identical resubmission: 0 simulated, $sim1 cached"

# --- bad requests: 4xx, server keeps serving ---
expect() {  # expect CODE curl-args...
  local want=$1; shift
  local got
  got=$(curl -sS -o "$tmp/err_body" -w '%{http_code}' "$@")
  [[ $got == "$want" ]] || fail "expected $want, got $got for $*: $(cat "$tmp/err_body")"
  jq -e '.error.message' "$tmp/err_body" >/dev/null || fail "no JSON error body for $*"
}
expect 401 -H 'Content-Type: application/json' --data-binary "$(job 3 x)" "$url/v1/jobs"
expect 401 -H 'Authorization: Bearer wrong' -H 'Content-Type: application/json' --data-binary "$(job 3 x)" "$url/v1/jobs"
expect 415 "${AUTH[@]}" -H 'Content-Type: text/plain' --data-binary "$(job 3 x)" "$url/v1/jobs"
expect 400 "${AUTH[@]}" -H 'Content-Type: application/json' --data-binary '{"name": ' "$url/v1/jobs"
expect 400 "${AUTH[@]}" -H 'Content-Type: application/json' --data-binary "$(job 1000 x)" "$url/v1/jobs"
expect 400 "${AUTH[@]}" -H 'Content-Type: application/json' --data-binary "$(job 3 x | jq '.budget = "ten"')" "$url/v1/jobs"
expect 400 "${AUTH[@]}" -H 'Content-Type: application/json' --data-binary "$(job 3 x | jq '.extra = 1')" "$url/v1/jobs"
head -c 2000000 /dev/zero | tr '\0' ' ' >"$tmp/huge.json"
expect 413 "${AUTH[@]}" -H 'Content-Type: application/json' --data-binary @"$tmp/huge.json" "$url/v1/simulations"
expect 404 "$url/v1/nope"
expect 405 -X PUT -H 'Content-Type: application/json' --data-binary '{}' "$url/v1/jobs"
[[ $(get /v1/health | jq -r .status) == ok ]] || fail "health after bad requests"
ok "bad requests: 401 401 415 400 400 400 400 413 404 405, still serving"

# --- cancel a running job ---
code=$(submit "$(job 30 cancel-me 0.9 0.3)")
jc=$(jq -r .url "$tmp/body")
wait_job "$jc" '.state == "running" and (.progress.evaluations_done // 0) >= 1' >/dev/null
code=$(curl -sS -o /dev/null -w '%{http_code}' -X DELETE "${AUTH[@]}" "$url$jc")
[[ $code == 202 ]] || fail "cancel: $code"
j=$(wait_job "$jc" '.state != "running"')
[[ $(jq -r .state <<<"$j") == cancelled ]] || fail "cancel ended as $j"
ok "running job cancelled after $(jq .progress.evaluations_done <<<"$j") evaluations"

# --- SIGKILL mid-job, restart, resume without repeating an evaluation ---
code=$(submit "$(job 12 resume 0.9 0.25)")  # its own configs: nothing cached yet
[[ $code == 202 ]] || fail "submit resume job: $code"
jr=$(jq -r .url "$tmp/body")
before_job=$(stored_runs)
wait_job "$jr" '.progress.stage == "search"' >/dev/null  # past the initial design batch
kill -KILL "$pid"
wait "$pid" 2>/dev/null || true
done_before_kill=$(( $(stored_runs) - before_job ))
ok "SIGKILL with $done_before_kill evaluations of the job committed"
start_server
j=$(wait_job "$jr" '.state == "succeeded" or .state == "failed" or .state == "cancelled"' 180)
[[ $(jq -r .state <<<"$j") == succeeded ]] || fail "resumed job: $j"
sim=$(jq .result.evaluations_simulated <<<"$j")
cached=$(jq .result.evaluations_cached <<<"$j")
total_job_runs=$(( $(stored_runs) - before_job ))
[[ $cached -ge $done_before_kill ]] || fail "restart repeated work: cached $cached < $done_before_kill committed before the kill"
[[ $total_job_runs -eq $((sim + cached)) ]] || fail "stored $total_job_runs runs for the job, expected simulated $sim + cached $cached"
[[ $(jq .attempts <<<"$j") == 2 ]] || fail "attempts: $(jq .attempts <<<"$j")"
ok "resumed after SIGKILL: $cached evaluations from before the kill served cached, $sim simulated, none repeated"
# Run files: a directory per stored run, none half-written (the killed run's partial directory
# went when the server restarted), and the listing and a download over HTTP.
partials=$(find "$DB.files" -mindepth 1 -maxdepth 1 -name '.partial-*' | wc -l)
run_dirs=$(find "$DB.files" -mindepth 1 -maxdepth 1 -type d -regextype egrep -regex '.*/[0-9a-f]{64}' | wc -l)
[[ $partials == 0 && $run_dirs == $(stored_runs) ]] || fail "run files: $partials partial and $run_dirs run directories for $(stored_runs) runs"
rkey=$(get /v1/runs?limit=1 | jq -r '.runs[0].key')
[[ $(get "/v1/simulations/$rkey/files" | jq -r '[.files[].name] | join(",")') == "particles.csv,particles.vtk,walls.vtk" ]] \
  || fail "run $rkey files: $(get "/v1/simulations/$rkey/files")"
get "/v1/simulations/$rkey/files/particles.vtk" > "$tmp/particles.vtk" || fail "download of run $rkey particles.vtk"
head -1 "$tmp/particles.vtk" | grep -q '^# vtk DataFile Version' || fail "run $rkey particles.vtk"
expect 400 --path-as-is "$url/v1/simulations/$rkey/files/../../store.db"
ok "run files: one directory per stored run ($run_dirs), no partial one after the SIGKILL; listed and downloaded"

# --- metrics and SIGTERM ---
get /metrics | grep -q '^regocal_jobs{state="succeeded"} 3$' || fail "metrics after restart: $(get /metrics | head -5)"

# --- the client (no curl): a job file with a config_file reference, submitted as it is ---
mkdir -p "$tmp/jobdir/experiments"
job 3 client 0.5 0.12 | jq '.experiments.settle' >"$tmp/jobdir/experiments/settle.json"
job 3 client 0.5 0.12 | jq '.experiments.settle = {config_file: "experiments/settle.json"}' >"$tmp/jobdir/job.json"
printf '  %s\n' "$REGOCAL_TOKEN" >"$tmp/token"  # padded and with a newline: trimmed
# From another folder: the reference resolves against the job file, as `regocal calibrate` resolves it.
(cd / && env -u REGOCAL_TOKEN "$REGOCAL" submit "$tmp/jobdir/job.json" --server "$url" --token-file "$tmp/token" --wait --out "$tmp/client_out" --poll-s 0.2) \
  >"$tmp/submit.out" 2>"$tmp/err.submit" || fail "submit --wait: $(cat "$tmp/submit.out")"
cid=$(job_id "$tmp/submit.out")
[[ -n "$cid" ]] || fail "submit printed no job id: $(cat "$tmp/submit.out")"
grep -q 'eval [0-9]*/3' "$tmp/err.submit" || fail "submit --wait showed no progress line: $(cat "$tmp/err.submit")"
[[ -s "$tmp/client_out/result.json" && -s "$tmp/client_out/misfit.svg" && -s "$tmp/client_out/targets.svg" ]] \
  || fail "submit --wait left $(ls "$tmp/client_out" | tr '\n' ' ')"
jq -e '.plots | index("misfit.svg")' "$tmp/client_out/result.json" >/dev/null || fail "result.json lists no plots"
grep -q '<svg' "$tmp/client_out/misfit.svg" || fail "misfit.svg is not an SVG"
"$REGOCAL" jobs show "$cid" --server "$url" >"$tmp/show.json" 2>>"$tmp/err.submit" || fail "jobs show $cid"
[[ $(jq -r .state "$tmp/show.json") == succeeded && $(jq .result.misfit "$tmp/show.json") == $(jq .misfit "$tmp/client_out/result.json") ]] \
  || fail "jobs show and result.json disagree: $(jq -c .result.misfit "$tmp/show.json") vs $(jq .misfit "$tmp/client_out/result.json")"
ok "submit --wait: job $cid with its config_file inlined, result.json and $(jq '.plots | length' "$tmp/client_out/result.json") plots written, as jobs show reports"
if env -u REGOCAL_TOKEN "$REGOCAL" submit "$tmp/jobdir/job.json" --server "$url" >/dev/null 2>"$tmp/err.notoken"; then fail "submit without a token was accepted"; fi
grep -q "401" "$tmp/err.notoken" || fail "submit without a token: $(cat "$tmp/err.notoken")"
printf ' \n' >"$tmp/blank_token"
if "$REGOCAL" jobs cancel "$cid" --server "$url" --token-file "$tmp/blank_token" >/dev/null 2>"$tmp/err.blank"; then fail "a blank token file was used"; fi
grep -q "token file is empty" "$tmp/err.blank" || fail "blank token file: $(cat "$tmp/err.blank")"
ok "client without a token: refused with the server's 401; a blank token file refused before sending"
# A diagnosis spec whose job refers to the same config file: to /v1/diagnoses, followed, and its
# diagnosis.json, report.md and plots written as `regocal diagnose --out DIR` writes them.
jq -n --slurpfile job "$tmp/jobdir/job.json" '{name: "client gap", simulant: "client", job: ($job[0] | .budget = 4),
  incumbent: {sliding_friction: 0.5}, seeds: 5, effects: ["rolling_resistance"], max_refits: 0}' >"$tmp/jobdir/diagnose.json"
(cd / && "$REGOCAL" submit "$tmp/jobdir/diagnose.json" --server "$url" --wait --out "$tmp/diag_out" --poll-s 0.2) \
  >"$tmp/submit_d.out" 2>>"$tmp/err.submit" || fail "submit --wait of a diagnosis: $(cat "$tmp/submit_d.out")"
[[ -s "$tmp/diag_out/diagnosis.json" && -s "$tmp/diag_out/report.md" && -s "$tmp/diag_out/residual_map.svg" ]] \
  || fail "diagnosis submit --wait left $(ls "$tmp/diag_out" | tr '\n' ' ')"
[[ $(jq -r .plots.residual_map "$tmp/diag_out/diagnosis.json") == "$tmp/diag_out/residual_map.svg" ]] || fail "diagnosis.json plots: $(jq -c .plots "$tmp/diag_out/diagnosis.json")"
grep -q "rolling_resistance" "$tmp/diag_out/report.md" || fail "report.md names no effect"
ok "submit --wait of a diagnosis spec: diagnosis.json, report.md and $(jq '.plots | length' "$tmp/diag_out/diagnosis.json") plots written"
# A long job submitted without --wait, listed, then cancelled with the client.
job 30 client-cancel 0.9 0.3 >"$tmp/long.json"
"$REGOCAL" submit "$tmp/long.json" --server "$url" >"$tmp/submit2.out" 2>>"$tmp/err.submit" || fail "submit long job"
lid=$(job_id "$tmp/submit2.out")
wait_running "$lid"
"$REGOCAL" jobs list --server "$url" >"$tmp/list.out" || fail "jobs list"
grep -Eq "^$lid +running " "$tmp/list.out" || fail "jobs list does not show job $lid running: $(cat "$tmp/list.out")"
grep -Eq "^$cid +succeeded " "$tmp/list.out" || fail "jobs list does not show job $cid succeeded: $(cat "$tmp/list.out")"
"$REGOCAL" jobs cancel "$lid" --server "$url" >"$tmp/cancel.out" || fail "jobs cancel $lid"
for _ in $(seq 1 600); do
  state=$("$REGOCAL" jobs show "$lid" --server "$url" | jq -r .state)
  [[ $state != running ]] && break
  sleep 0.1
done
[[ $state == cancelled ]] || fail "job $lid ended $state after jobs cancel"
ok "jobs list shows $lid running and $cid succeeded; jobs cancel $lid -> cancelled"

# --- SIGTERM in the middle of a long DEM run: exit 0 within 5 s, the job requeued, the run not stored ---
job 3 sigterm 0.9 100 >"$tmp/sigterm.json"  # one evaluation simulates 100 s: minutes of wall time
"$REGOCAL" submit "$tmp/sigterm.json" --server "$url" >"$tmp/submit3.out" 2>>"$tmp/err.submit" || fail "submit sigterm job"
sid=$(job_id "$tmp/submit3.out")
wait_running "$sid"
sleep 1  # into the first evaluation
runs_before=$(stored_runs)
t0=$(date +%s%3N)
kill -TERM "$pid"
if wait "$pid"; then status=0; else status=$?; fi
took_ms=$(( $(date +%s%3N) - t0 ))
[[ $status == 0 ]] || fail "SIGTERM mid-run: exit status $status"
(( took_ms < 5000 )) || fail "SIGTERM mid-run took $took_ms ms to exit (limit 5 s)"
[[ $(stored_runs) == "$runs_before" ]] || fail "the interrupted run was stored ($runs_before -> $(stored_runs))"
[[ -z $(find "$DB.files" -mindepth 1 -maxdepth 1 -name '.partial-*') ]] || fail "the interrupted run left a partial files directory"
start_server
j=$("$REGOCAL" jobs show "$sid" --server "$url")
[[ $(jq -r .state <<<"$j") =~ ^(queued|running)$ && $(jq .attempts <<<"$j") -ge 1 ]] || fail "job $sid after the SIGTERM restart: $j"
for _ in $(seq 1 600); do
  j=$("$REGOCAL" jobs show "$sid" --server "$url")
  [[ $(jq -r .state <<<"$j") == running && $(jq .attempts <<<"$j") == 2 ]] && break
  sleep 0.1
done
[[ $(jq .attempts <<<"$j") == 2 ]] || fail "job $sid was not run again after the restart: $j"
t0=$(date +%s%3N)
"$REGOCAL" jobs cancel "$sid" --server "$url" >/dev/null || fail "jobs cancel $sid"
for _ in $(seq 1 100); do
  state=$("$REGOCAL" jobs show "$sid" --server "$url" | jq -r .state)
  [[ $state != running ]] && break
  sleep 0.1
done
took2_ms=$(( $(date +%s%3N) - t0 ))
[[ $state == cancelled ]] || fail "job $sid ended $state after a cancel mid-run"
ok "SIGTERM mid-run: exit 0 after $took_ms ms, the run not stored, job $sid requeued and run again (attempt 2); cancelled mid-run in $took2_ms ms"

kill -TERM "$pid"
if wait "$pid"; then status=0; else status=$?; fi
pid=""
[[ $status == 0 ]] || fail "SIGTERM exit status $status"
ok "SIGTERM: exit 0"
# --- a blank token is no token: serving beyond loopback with one is refused (exit 3) ---
if REGOCAL_TOKEN="   " "$REGOCAL" serve --db "$tmp/blank.db" --bind 0.0.0.0 --port 0 >/dev/null 2>"$tmp/blank.err"; then status=0; else status=$?; fi
[[ $status == 3 ]] && grep -q "REGOCAL_TOKEN" "$tmp/blank.err" || fail "serve with a blank REGOCAL_TOKEN on 0.0.0.0: exit $status, $(cat "$tmp/blank.err")"
if env -u REGOCAL_TOKEN "$REGOCAL" serve --db "$tmp/blank.db" --bind 127.evil.example --port 0 >/dev/null 2>"$tmp/bind.err"; then status=0; else status=$?; fi
[[ $status == 3 ]] && grep -q "not a loopback address" "$tmp/bind.err" || fail "serve on 127.evil.example without a token: exit $status, $(cat "$tmp/bind.err")"
ok "serve refuses a blank REGOCAL_TOKEN and a '127.' name that is not a loopback address"
# --- regocal report: a JSON that is not a diagnosis result is refused (exit 3), naming the file ---
echo '{"runs": []}' > "$tmp/not_a_diagnosis.json"
if "$REGOCAL" report "$tmp/not_a_diagnosis.json" > /dev/null 2> "$tmp/report.err"; then status=0; else status=$?; fi
[[ $status == 3 ]] && grep -q "not_a_diagnosis.json is not a diagnosis result" "$tmp/report.err" \
  || fail "report of a non-diagnosis: exit $status, $(cat "$tmp/report.err")"
ok "report refuses a non-diagnosis JSON with exit 3"
# --- regocal diagnose --transfer-from: refused before any DEM run when it cannot be used (exit 2) ---
if "$REGOCAL" diagnose "$ROOT_DIR/configs/jobs/diagnose_lhs1_quick.json" --db "$tmp/t.db" --out "$tmp/t" --transfer-from "$tmp/not_a_diagnosis.json" \
  > /dev/null 2> "$tmp/transfer.err"; then status=0; else status=$?; fi
[[ $status == 2 ]] && grep -q "the spec has no 'transfers'" "$tmp/transfer.err" || fail "transfer without transfers: exit $status, $(cat "$tmp/transfer.err")"
if "$REGOCAL" diagnose "$ROOT_DIR/configs/jobs/diagnose_lms1_quick.json" --db "$tmp/t.db" --out "$tmp/t" --transfer-from "$tmp/not_a_diagnosis.json" \
  > /dev/null 2> "$tmp/transfer.err"; then status=0; else status=$?; fi
[[ $status == 2 ]] && grep -q "not a diagnosis report" "$tmp/transfer.err" || fail "transfer from a non-report: exit $status, $(cat "$tmp/transfer.err")"
ok "diagnose --transfer-from refuses a spec without transfers and a non-report (exit 2)"
# --- regocal sweep --param seed: refused (every point runs at --seeds), not eight copies of one run ---
if "$REGOCAL" sweep "$ROOT_DIR/configs/experiments/box_settle.json" --param seed --values 1,2 --out "$tmp/sweep_seed" \
  > /dev/null 2> "$tmp/sweep.err"; then status=0; else status=$?; fi
[[ $status == 2 ]] && grep -q "use --seeds" "$tmp/sweep.err" && [[ ! -e "$tmp/sweep_seed" ]] \
  || fail "sweep --param seed: exit $status, $(cat "$tmp/sweep.err")"
ok "sweep --param seed is refused naming --seeds (exit 2), nothing written"
# --- a number option out of its range: refused naming the option, what it counts and its range (exit 2) ---
if "$REGOCAL" design --magnitude 0 > /dev/null 2> "$tmp/num.err"; then status=0; else status=$?; fi
[[ $status == 2 ]] && grep -qF -- "--magnitude must be a number of sigma in [0.01, 20], got '0'" "$tmp/num.err" \
  || fail "design --magnitude 0: exit $status, $(cat "$tmp/num.err")"
if "$REGOCAL" submit "$tmp/jobdir/job.json" --server "$url" --poll-s 2x > /dev/null 2> "$tmp/num.err"; then status=0; else status=$?; fi
[[ $status == 2 ]] && grep -qF -- "--poll-s must be a number of seconds in [0.05, 60], got '2x'" "$tmp/num.err" \
  || fail "submit --poll-s 2x: exit $status, $(cat "$tmp/num.err")"
if "$REGOCAL" serve --db "$tmp/never.db" --request-deadline-s 0 > /dev/null 2> "$tmp/num.err"; then status=0; else status=$?; fi
[[ $status == 2 ]] && grep -qF -- "--request-deadline-s must be a number in [0.1, 3600], got '0'" "$tmp/num.err" && [[ ! -e "$tmp/never.db" ]] \
  || fail "serve --request-deadline-s 0: exit $status, $(cat "$tmp/num.err")"
ok "number options out of range (design --magnitude, submit --poll-s, serve --request-deadline-s) refused with their range (exit 2)"
# --- regocal diagnose-twin --engine: a missing design (exit 2) and a bad one (exit 3, naming the field), nothing written ---
if "$REGOCAL" diagnose-twin --engine --spec "$tmp/no_design.json" --out "$tmp/et" > /dev/null 2> "$tmp/et.err"; then status=0; else status=$?; fi
[[ $status == 2 ]] && grep -qF -- "--spec $tmp/no_design.json: no such file" "$tmp/et.err" && [[ ! -e "$tmp/et" ]] \
  || fail "diagnose-twin --engine without a design: exit $status, $(cat "$tmp/et.err")"
jq --arg x "$ROOT_DIR/configs/experiments" '.twin.hidden = ["rolling_resistance", "fairy_dust"]
  | .job.experiments.repose.config_file = ($x + "/repose_quick.json") | .job.experiments.pin.config_file = ($x + "/pin_on_disc_quick.json")' \
  "$ROOT_DIR/configs/jobs/engine_twin_design.json" > "$tmp/bad_twin_design.json"
if "$REGOCAL" diagnose-twin --engine --spec "$tmp/bad_twin_design.json" --out "$tmp/et" > /dev/null 2> "$tmp/et.err"; then status=0; else status=$?; fi
[[ $status == 3 ]] && grep -qF "twin.hidden[1]" "$tmp/et.err" && grep -qF "fairy_dust" "$tmp/et.err" && [[ ! -e "$tmp/et" ]] \
  || fail "diagnose-twin --engine with an unknown hidden effect: exit $status, $(cat "$tmp/et.err")"
ok "diagnose-twin --engine refuses a missing design (exit 2) and an unknown hidden effect naming twin.hidden[1] (exit 3), nothing written"

# --- a new simulant from its sheet: the jobs built and written (--plan), a bad sheet refused naming the field (exit 3) ---
"$REGOCAL" calibrate --simulant "$ROOT_DIR/configs/simulants/lms1.json" --plan --out "$tmp/plan" > "$tmp/plan.out" 2> "$tmp/err.plan" \
  || fail "calibrate --simulant --plan: $(cat "$tmp/err.plan")"
[[ $(jq '.parameters | length' "$tmp/plan/job.json") == 3 && $(jq '.targets | length' "$tmp/plan/job.json") == 3 ]] \
  && grep -q "not a target: pin lift" "$tmp/plan.out" || fail "the LMS-1 job from its sheet: $(cat "$tmp/plan.out")"
"$REGOCAL" diagnose --simulant "$ROOT_DIR/configs/simulants/lms1.json" --plan --out "$tmp/dplan" > "$tmp/dplan.out" 2> "$tmp/err.dplan" \
  || fail "diagnose --simulant --plan: $(cat "$tmp/err.dplan")"
[[ $(jq '.job.targets | length' "$tmp/dplan/diagnosis_spec.json") == 8 && $(jq '.holdouts | length' "$tmp/dplan/diagnosis_spec.json") == 1 ]] \
  || fail "the LMS-1 diagnosis spec from its sheet: $(cat "$tmp/dplan.out")"
jq '.measurements[0].operator = "photo_tangent"' "$ROOT_DIR/configs/simulants/lms1.json" > "$tmp/bad_sheet.json"
if "$REGOCAL" calibrate --simulant "$tmp/bad_sheet.json" --plan --out "$tmp/badplan" > /dev/null 2> "$tmp/badplan.err"; then status=0; else status=$?; fi
[[ $status == 3 ]] && grep -q "measurements\[0\].operator" "$tmp/badplan.err" && grep -q "known: bottom_slope, h_over_r, top_slope" "$tmp/badplan.err" \
  || fail "a sheet with an unknown operator: exit $status, $(cat "$tmp/badplan.err")"
if "$REGOCAL" calibrate "$ROOT_DIR/configs/jobs/lms1_quick.json" --plan --out "$tmp/badplan" > /dev/null 2> "$tmp/badplan.err"; then status=0; else status=$?; fi
[[ $status == 2 ]] || fail "--plan with a job file: exit $status"
ok "calibrate/diagnose --simulant --plan write the LMS-1 job (3 parameters, 3 targets) and spec (8 targets, 1 hold-out); an unknown operator exits 3 naming the field"

echo "integration: all passed"
