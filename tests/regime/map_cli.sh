#!/usr/bin/env bash
# `regimemap map` and `regimemap classify` as a user runs them: a tiny grid (2 nu x 3 k*, N = 200,
# short runs) whose k* = 10 column fails (overlaps beyond the engine's bound) while the map
# completes; JSON and CSV files; a second run with the same --cache executes nothing; classify
# reuses the map's cached runs; bad input is one line naming the field, exit 2.
# Usage: map_cli.sh path/to/regimemap
set -u
bin=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
py=/usr/bin/python3
# one replica: the run counts below are the grid's (replicas are tested in tests/server/ and
# tests/regime/test_regime_*.cpp)
runopts=(--mu 0.5 --eps 0.7 --particles 200 --max-strain 4 --growth-strain 1 --min-blocks 4
         --replicas 1)
grid=(--mode volume --nu 0.5,0.55 --kstar 10:1e3:3 "${runopts[@]}")

t0=$(date +%s.%N)
"$bin" map "${grid[@]}" --out "$tmp/map.json" --csv "$tmp/map.csv" --cache "$tmp/cache" \
  --jobs 2 2>"$tmp/err1"
rc=$?
t1=$(date +%s.%N)
if [[ $rc -ne 0 ]]; then echo "FAIL: map exited $rc"; cat "$tmp/err1"; fail=1; fi
grep -q "runs done" "$tmp/err1" || { echo "FAIL: no progress on stderr"; cat "$tmp/err1"; fail=1; }
"$py" - "$tmp/map.json" "$tmp/map.csv" <<'PY' || fail=1
import csv, json, sys
m = json.load(open(sys.argv[1]))
for k in ("spec", "values", "kstars", "points", "boundaries", "batch"):
    assert k in m, f"map JSON lacks {k}"
assert m["values"] == [0.5, 0.55], m["values"]
assert [round(k) for k in m["kstars"]] == [10, 100, 1000], m["kstars"]
b = m["batch"]
assert b["runs"] == 6 and b["executed"] == 6 and b["cached"] == 0, b
assert b["failed"] == 2, b  # the k* = 10 column
pts = m["points"]
assert len(pts) == 6
for p in pts:
    for k in ("nu", "kstar", "regime", "candidates", "confidence", "evidence", "reason"):
        assert k in p, f"point lacks {k}"
    if round(p["kstar"]) == 10:
        assert p["regime"] == "failed", p
        assert "overlap" in p["reason"], p["reason"]
    else:
        assert p["regime"] != "failed", p
        ev = p["evidence"]
        assert ev["slope"] is not None and ev["slope_se"] > 0, ev
        assert len(ev["runs"]) >= 2
    if round(p["kstar"]) == 100:  # lower neighbour failed: one-sided
        assert p["evidence"]["method"] == "two_point_upper", p["evidence"]["method"]
        assert any("not used" in n for n in p["evidence"]["notes"]), p["evidence"]["notes"]
for bd in m["boundaries"]:
    assert len(bd["regimes"]) == 2
    for line in bd["polylines"]:
        for c in line:
            assert len(c) == 2 and c[1] > 10, c  # nothing drawn at the failed column
rows = list(csv.reader(open(sys.argv[2])))
head = rows[0]
want = ["nu", "kstar", "regime", "candidates", "confidence", "slope", "slope_se",
        "stress_elastic_scaled_yy", "stress_elastic_scaled_xy", "stress_inertial_scaled_yy",
        "stress_inertial_scaled_xy", "contact_time_ratio", "coordination", "key_lower", "key",
        "key_upper", "reason"]
assert head == want, head
assert len(rows) == 7, len(rows)
for r in rows[1:]:
    assert len(r) == len(head), r
    assert len(r[head.index("key")]) == 64
regimes = {(float(r[0]), round(float(r[1]))): r[2] for r in rows[1:]}
for p in pts:
    assert regimes[(p["nu"], round(p["kstar"]))] == p["regime"]
PY

# the same map again: every run from the cache
"$bin" map "${grid[@]}" --out "$tmp/map2.json" --cache "$tmp/cache" --jobs 2 2>"$tmp/err2"
rc=$?
t2=$(date +%s.%N)
if [[ $rc -ne 0 ]]; then echo "FAIL: second map exited $rc"; cat "$tmp/err2"; fail=1; fi
"$py" - "$tmp/map.json" "$tmp/map2.json" <<'PY' || fail=1
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:3])
assert b["batch"]["executed"] == 0 and b["batch"]["cached"] == 6, b["batch"]
assert [p["regime"] for p in a["points"]] == [p["regime"] for p in b["points"]]
assert [p["evidence"]["slope"] for p in a["points"]] == [p["evidence"]["slope"] for p in b["points"]]
PY
echo "map: first $(echo "$t1 - $t0" | bc) s, cached rerun $(echo "$t2 - $t1" | bc) s"

# classify shares the cache: nu = 0.5, k* = 100 with r = 10 needs k* = 10 (failed) and 1e3
"$bin" classify --mode volume --nu 0.5 --kstar 100 --ratio 10 "${runopts[@]}" \
  --cache "$tmp/cache" --quiet >"$tmp/cl.json" 2>"$tmp/err3"
rc=$?
if [[ $rc -ne 0 ]]; then echo "FAIL: classify exited $rc"; cat "$tmp/err3"; fail=1; fi
"$py" - "$tmp/cl.json" "$tmp/map.json" <<'PY' || fail=1
import json, sys
c, m = (json.load(open(f)) for f in sys.argv[1:3])
assert c["batch"]["executed"] == 0 and c["batch"]["cached"] == 3, c["batch"]
p = [p for p in m["points"] if p["nu"] == 0.5 and round(p["kstar"]) == 100][0]
assert c["regime"] == p["regime"] and c["evidence"]["slope"] == p["evidence"]["slope"], (c, p)
assert c["evidence"]["method"] == "two_point_upper"
assert "thresholds" in c and c["thresholds"]["quasistatic_slope"] == -0.15
PY
# a point whose own run fails: printed with its reason, exit 3
"$bin" classify --mode volume --nu 0.5 --kstar 10 "${runopts[@]}" --cache "$tmp/cache" --quiet \
  >"$tmp/cl2.json" 2>/dev/null
rc=$?
if [[ $rc -ne 3 ]]; then echo "FAIL: classify of a failed point exited $rc (want 3)"; fail=1; fi
grep -q '"regime": "failed"' "$tmp/cl2.json" || { echo "FAIL: no failed regime"; fail=1; }

check_bad() {  # field command args...
  local field=$1; shift
  "$bin" "$@" >"$tmp/out" 2>"$tmp/err"
  local rc=$?
  if [[ $rc -ne 2 ]]; then echo "FAIL: $* -> exit $rc (want 2)"; fail=1; return; fi
  if [[ $(wc -l <"$tmp/err") -ne 1 ]]; then echo "FAIL: $*: error not one line:"; cat "$tmp/err"; fail=1; fi
  if ! grep -q -- "$field" "$tmp/err"; then echo "FAIL: $*: error does not name $field:"; cat "$tmp/err"; fail=1; fi
  if [[ -s "$tmp/out" ]]; then echo "FAIL: $*: printed on stdout"; fail=1; fi
}
m=(map --mode volume --mu 0.5 --eps 0.7 --out "$tmp/x.json")
check_bad nu "${m[@]}" --nu 0.5,0.8 --kstar 1e3:1e5:3
check_bad nu "${m[@]}" --nu 0.5,abc --kstar 1e3:1e5:3
check_bad nu "${m[@]}" --kstar 1e3:1e5:3
check_bad kstar "${m[@]}" --nu 0.5 --kstar 1e5:1e3:3
check_bad kstar "${m[@]}" --nu 0.5 --kstar 1e3:1e5
check_bad kstar "${m[@]}" --nu 0.5 --kstar 1e3:1e5:2.5
check_bad mu map --mode volume --nu 0.5 --kstar 1e3:1e5:3 --mu -1 --eps 0.7
check_bad tstar map --mode stress --kstar 1e3:1e5:3 --mu 0.5 --eps 0.7
check_bad jobs "${m[@]}" --nu 0.5 --kstar 1e3:1e5:3 --jobs -1
check_bad out map --mode volume --nu 0.5 --kstar 1e3:1e5:3 --mu 0.5 --eps 0.7 --out /nonexistent/dir/m.json
check_bad nu classify --mode volume --nu 0.9 --kstar 1e3 --mu 0.5 --eps 0.7
check_bad ratio classify --mode volume --nu 0.5 --kstar 1e3 --mu 0.5 --eps 0.7 --ratio 1
[[ -e "$tmp/x.json" ]] && { echo "FAIL: a rejected map wrote its output"; fail=1; }
if [[ $fail -eq 0 ]]; then echo "map cli: all checks passed"; fi
exit $fail
