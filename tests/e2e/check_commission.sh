#!/usr/bin/env bash
# Commissioning end to end over real SocketCAN (issue 12): tools/e2e/commission.sh — identify the
# emulated manipulator through pdrd (a step test from the operating point a rough first controller
# holds), write the model, check the config, run the proposed controller with it and, beside it, with
# the true model — in the vcan harness (natively where vcan exists, else in the qemu guest, where
# every time is guest time). Judged here:
#   1. the identification completed and its model is near the plant's: K, T within 15 %, L within
#      10 % — a sanity bound, not the accuracy of issue 12's table (tests/app/identifier_test.cpp,
#      tests/analysis/model_fit_test.cpp): the gear disturbance's lines are fitted with the model,
#      but its random part (0.1 rms below 0.3 Hz at the valve) overlaps the step response's band
#      and no fit removes it (measured on the loop's record in model_fit_test: T ± 7.2 %, L ± 27 ms
#      over seeds; docs/commissioning.md);
#   2. both runs were the discrete loop they are judged as (tools/e2e/judge_run.sh);
#   3. the steady ripple (rms of y − r from 40 s) with the identified model is within 10 % of the
#      ripple with the true model, and so is pdr-sim's prediction of it (c_manipulator.yaml).
#   tests/e2e/check_commission.sh BUILD [RATE_HZ] [DURATION_S]
set -u
build=$(cd "$1" && pwd) || { echo "FAIL: no build directory '$1'"; exit 1; }
rate=${2:-250}
duration=${3:-90}
root=$(cd "$(dirname "$0")/../.." && pwd)
out="$build/e2e-commission"
rm -rf "$out"
mkdir -p "$out"
fails=0
pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
t0=$SECONDS
if ! "$root/tools/vcan/run.sh" --ifaces vcan0,vcan1 --writable "$out" --timeout-s $((duration * 2 + 400)) -- \
  "$root/tools/e2e/commission_guest.sh" "$build" "$out" "$rate" "$duration"; then
  echo "FAIL: the vcan harness did not run the processes"
  exit 1
fi
echo "commission e2e: $((SECONDS - t0)) s of wall time ($(cat "$out/harness" 2>/dev/null || echo '?'))"
if ! grep -q "exit 0" "$out/commission.rc" 2>/dev/null; then
  fail "commission.sh: $(cat "$out/commission.rc" 2>/dev/null || echo 'no exit status')"
  tail -20 "$out/commission.steps.log" "$out/axis.identify.pdrctl.log" 2>/dev/null
  exit 1
fi
pass "identify → check → run: every step ran"
sed -n '1,40p' "$out/axis.identify.pdrctl.log"
/usr/bin/python3 - "$out/axis" "$rate" <<'PY' || fails=$((fails + 1))
import csv, json, math, sys
prefix, rate = sys.argv[1], float(sys.argv[2])
ok = True
def check(cond, what):
    global ok
    print(("PASS: " if cond else "FAIL: ") + what)
    ok = ok and cond
res = json.load(open(prefix + ".identify.json"))
m = res["model_fit"]
K, T, L = m["gain"]["value"], m["time_constant_s"]["value"], m["dead_time_s"]["value"]
for name, v, true, tol in (("K", K, 0.3103, 0.15), ("T", T, 0.8681, 0.15), ("L", L, 0.8342, 0.10)):
    check(abs(v - true) <= tol * true, f"identified {name} = {v:.5g} (true {true}, within {tol:.0%}: {100 * (v / true - 1):+.2f} %)")
def ripple(path):
    e = [float(r["y"]) - float(r["r"]) for r in csv.DictReader(open(path)) if float(r["t_s"]) >= 40.0]
    mean = sum(e) / len(e)
    return math.sqrt(sum((x - mean) ** 2 for x in e) / len(e)), len(e)
a, na = ripple(prefix + ".identified.trace.csv")
b, nb = ripple(prefix + ".true.trace.csv")
print(f"steady ripple rms from 40 s: identified model {a:.5f} rad/s ({na} cycles), true model {b:.5f} rad/s ({nb} cycles), ratio {a / b:.4f}")
check(abs(a / b - 1.0) <= 0.10, f"the identified model's ripple within 10 % of the true model's ({100 * (a / b - 1):+.2f} %)")
# pdr-sim's prediction from the same model (its own realization of the disturbance, from t = 60 s).
pa = json.load(open(prefix + ".sim.identified.json"))["ripple_rms"]
pb = json.load(open(prefix + ".sim.true.json"))["ripple_rms"]
print(f"pdr-sim predicted: identified model {pa:.5f} rad/s, true model {pb:.5f} rad/s, ratio {pa / pb:.4f}")
check(abs(pa / pb - 1.0) <= 0.10, f"pdr-sim's prediction with the identified model within 10 % of the true model's ({100 * (pa / pb - 1):+.2f} %)")
sys.exit(0 if ok else 1)
PY
for run in identified true; do
  if line=$("$root/tools/e2e/judge_run.sh" "$out/axis.$run" "$rate" "$duration" "$run"); then pass "$line"
  else fail "$line"; fi
done
((fails == 0)) && echo "commission e2e: passed" || echo "commission e2e: $fails failure(s)"
exit $((fails > 0))
