#!/usr/bin/env bash
# The MPI evaluation farm (service/common/mpi_farm.hpp, docs/scale_out.md) on a tiny calibration
# (60 settling grains, 2 common seeds per point, 2 points per batch):
#  (a) `mpirun -np 3` (rank 0 + 2 workers) gives bitwise the numbers of result.json of a single
#      process, and stores the same runs, each exactly once;
#  (b) with one worker killed (kill -9) in the middle of the job, the job goes on (its run is
#      retried on the other rank) and the result is still the single process's;
#  (c) `regocal serve` under `mpirun -np 3` runs a submitted job on its worker ranks: the same
#      result and runs again.
#
# usage: tests/service/mpi_farm_test.sh path/to/regocal   (needs mpirun and jq; exit 77 = skipped)
set -euo pipefail

REGOCAL=${1:-build/service/regocal}
[[ -x "$REGOCAL" ]] || { echo "no regocal binary at '$REGOCAL'" >&2; exit 2; }
REGOCAL=$(cd "$(dirname "$REGOCAL")" && pwd)/$(basename "$REGOCAL")
if ! command -v mpirun >/dev/null; then
  echo "SKIP: no mpirun (Debian package openmpi-bin, installed by scripts/setup.sh)"
  exit 77
fi
# (grep without -q: under pipefail an early-exiting grep -q can SIGPIPE ldd and read as "no match")
if ! ldd "$REGOCAL" | grep libmpi >/dev/null; then
  echo "SKIP: $REGOCAL was built without MPI (libopenmpi-dev was missing at configure time)"
  exit 77
fi
tmp=$(mktemp -d)
mpirun_pid=""
export REGOCAL_TOKEN=mpi-token
cleanup() {
  if [[ -n "$mpirun_pid" ]] && kill -0 "$mpirun_pid" 2>/dev/null; then kill -KILL "$mpirun_pid"; fi
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; for f in "$tmp"/*.err; do [[ -f $f ]] && { echo "--- $f" >&2; tr '\r' '\n' <"$f" | tail -n 30 >&2; }; done; exit 1; }
ok() { echo "ok: $*"; }

# --enable-recovery and orte_abort_on_non_zero_status 0: a rank that dies does not end the others
# (Open MPI 4.1; without them mpirun aborts the job). A short liveness timeout so the lost rank is
# noticed in seconds; the ranks run one thread each.
export OMP_WAIT_POLICY=PASSIVE REGOCAL_FARM_LIVENESS_S=3
MPIRUN=(mpirun --oversubscribe --allow-run-as-root --enable-recovery --mca orte_abort_on_non_zero_status 0 --bind-to none)

source "$(dirname "${BASH_SOURCE[0]}")/client_helpers.sh"
# Budget 6 points in batches of 2, each point 2 common seeds (q x S = 4 single runs per batch);
# 0.9 packing is never reached, so the whole budget runs. 0.3 s of settling per run.
settle_job "mpi farm" mpi-test 6 0.9 0.3 |
  jq '.batch_size = 2 | .experiments.settle.replicates = {count: 2}' >"$tmp/job.json"

# The numbers of a result.json: every number in it but how each run was done, its wall-clock time
# (`wall_s`) and the threads it had (`threads`: a worker's share of its node's cores), which
# change nothing else (docs/engine.md). (mpirun --enable-recovery exits 0 whatever rank 0
# returned: the result file is the evidence.)
numbers() {
  [[ -f "$1/result.json" ]] || fail "no $1/result.json"
  jq -S '[paths(numbers) as $p | select(($p | index("wall_s")) == null and ($p | index("threads")) == null)
          | {key: ($p | map(tostring) | join(".")), value: getpath($p)}]' "$1/result.json"
}
# The keys of the stored runs, one a line, sorted (a key twice would show as a repeated line).
stored() { "$REGOCAL" runs list --db "$1" --limit 10000 | jq -r .key | sort; }

"$REGOCAL" calibrate "$tmp/job.json" --db "$tmp/single.db" --out "$tmp/single" --threads 1 >"$tmp/single.out" 2>"$tmp/single.err" ||
  fail "single-process calibration failed"
numbers "$tmp/single" >"$tmp/single.numbers"
[[ $(jq length "$tmp/single.numbers") -gt 10 ]] || fail "too few numbers in the single process's result.json"
stored "$tmp/single.db" >"$tmp/single.keys"
runs=$(wc -l <"$tmp/single.keys")
[[ $runs -ge 12 ]] || fail "the single process stored $runs runs, expected at least 12 (6 points x 2 seeds)"

# (a) three ranks.
"${MPIRUN[@]}" -np 3 "$REGOCAL" calibrate "$tmp/job.json" --db "$tmp/farm.db" --out "$tmp/farm" >"$tmp/farm.out" 2>"$tmp/farm.err" ||
  fail "3-rank calibration failed"
grep -q "ranks 2 busy" "$tmp/farm.err" || fail "the progress line never showed two ranks busy"
numbers "$tmp/farm" >"$tmp/farm.numbers"
diff "$tmp/single.numbers" "$tmp/farm.numbers" >&2 || fail "3-rank result.json numbers differ from the single process's"
stored "$tmp/farm.db" >"$tmp/farm.keys"
diff "$tmp/single.keys" "$tmp/farm.keys" >&2 || fail "3-rank run cache holds other runs than the single process's"
[[ $(uniq -d "$tmp/farm.keys" | wc -l) -eq 0 ]] || fail "a run is stored twice"
ok "3 ranks: result.json numbers bitwise equal to a single process ($(jq length "$tmp/farm.numbers") numbers), the same $runs runs stored once each"

# (b) three ranks, worker rank 1 killed once it runs something.
"${MPIRUN[@]}" -np 3 "$REGOCAL" calibrate "$tmp/job.json" --db "$tmp/kill.db" --out "$tmp/kill" >"$tmp/kill.out" 2>"$tmp/kill.err" &
mpirun_pid=$!
victim=""
for _ in $(seq 1 300); do
  victim=$(sed -n 's/.*farm: rank 1 ready (pid \([0-9]*\).*/\1/p' "$tmp/kill.err" | head -n 1)
  [[ -n $victim ]] && tr '\r' '\n' <"$tmp/kill.err" | grep "ranks 2 busy" >/dev/null && break
  sleep 0.1
done
[[ -n $victim ]] || fail "rank 1 never said it was ready"
kill -KILL "$victim"
wait "$mpirun_pid" || fail "the job ended with an error after worker rank 1 (pid $victim) was killed"
mpirun_pid=""
grep -q "farm: rank 1 .* lost" "$tmp/kill.err" || fail "the lost rank was not reported"
numbers "$tmp/kill" >"$tmp/kill.numbers"
diff "$tmp/single.numbers" "$tmp/kill.numbers" >&2 || fail "result.json numbers after the killed rank differ from the single process's"
stored "$tmp/kill.db" >"$tmp/kill.keys"
diff "$tmp/single.keys" "$tmp/kill.keys" >&2 || fail "after the killed rank the run cache holds other runs than the single process's"
ok "worker rank 1 killed mid-job: reported ($(grep -o 'farm: rank 1 [^;]*lost[^$]*' "$tmp/kill.err" | head -n 1)), the job went on, the same result and runs"

# (c) the server under mpirun: its job's runs go to the worker ranks.
"${MPIRUN[@]}" -np 3 "$REGOCAL" serve --db "$tmp/serve.db" --port 0 --workers 1 >"$tmp/serve.out" 2>"$tmp/serve.err" &
mpirun_pid=$!
for _ in $(seq 1 300); do [[ -s "$tmp/serve.out" ]] && break; sleep 0.1; done
url=$(head -n 1 "$tmp/serve.out")
[[ "$url" == http://127.0.0.1:* ]] || fail "the server under mpirun did not print its URL (got '$url')"
"$REGOCAL" submit "$tmp/job.json" --server "$url" --wait --poll-s 0.2 --out "$tmp/served" >"$tmp/submit.out" 2>"$tmp/submit.err" || fail "the served job failed"
grep -q "farm: rank 2 ready" "$tmp/serve.err" || fail "the server had no worker ranks"
numbers "$tmp/served" >"$tmp/served.numbers"
diff "$tmp/single.numbers" "$tmp/served.numbers" >&2 || fail "the served job's result.json numbers differ from the single process's"
stored "$tmp/serve.db" >"$tmp/serve.keys"
diff "$tmp/single.keys" "$tmp/serve.keys" >&2 || fail "the server's run cache holds other runs than the single process's"
kill -TERM "$mpirun_pid"
wait "$mpirun_pid" || true  # mpirun exits 1 after a SIGTERM it passed on; the server's log says how it stopped
mpirun_pid=""
grep -q "regocal serve: stopped" "$tmp/serve.err" || fail "the server under mpirun did not stop cleanly on SIGTERM"
ok "serve under mpirun -np 3: the submitted job ran on the worker ranks, the same result and runs; SIGTERM stopped it cleanly"
