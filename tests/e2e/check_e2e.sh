#!/usr/bin/env bash
# End-to-end over real SocketCAN (issue 5): pdr-plant + pdrd on vcan, natively where vcan exists,
# else in the qemu guest (tools/vcan/run.sh). The processes run in tools/e2e/guest_runs.sh; this
# script judges what they left behind, against pdr-sim's prediction and the configured limits:
#   0. each run was the discrete system it is compared with (tools/e2e/judge_run.sh: every cycle
#      run, every encoder answer in time, no safe state after start-up); a run spoiled by timing
#      FAILs as such and its figures are not judged as the product's;
#   1. the loop tracks the reference step (both controllers settle on r = 0.8 rad/s), and the
#      disturbance pdr-plant applied is the realization pdr-sim simulates (same samples);
#   2. proposed reduces the steady ripple against astrom by at least 0.9 of the factor pdr-sim
#      predicts for the same scenario, rate and start-up;
#   3. with tau_s: auto the retuner finds f0 = 0.23 Hz (within 1 %) and switches the compensation on;
#   4. killing pdr-plant gives the safe valve command within safety.encoder_timeout_ms of the last
#      valid encoder frame (counted in the daemon's own cycles), and restarting it recovers;
#   5. garbage frames (remote frames on the encoder id included), an error frame and ip link down/up
#      are survived and counted in the statistics;
#   6. candump (an independent peer) sees 0x080, 0x190 and 0x220 at the configured rate (one loop
#      running alone, so that an emulated guest keeps up).
#   7. the cell PLC's set-point PDO (tools/e2e/plc_sender.py via plc.sh): r follows 0.8 then 0.5
#      rad/s through the profile (never faster than 0.5 rad/s per s), the PLC's enable bit clear
#      gives the safe command with r held at y and set again resumes from r = y, y settles on 0.5,
#      the out-of-range and the short frame are rejected by reason, and the PLC's silence latches
#      SetpointStale and ramps r to reference.timeout_value (0).
#   tests/e2e/check_e2e.sh BUILD [DURATION_S] [RATE_HZ]
set -u
build=$(cd "$1" && pwd) || { echo "FAIL: no build directory '$1'"; exit 1; }  # absolute: the guest shares it
duration=${2:-90}
rate=${3:-250}
root=$(cd "$(dirname "$0")/../.." && pwd)
out="$build/e2e"
rm -rf "$out"
mkdir -p "$out"
fails=0
pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
num() { grep -o "\"$2\": [-0-9.e+]*" "$1" | head -1 | awk '{print $2}'; }  # first "key": number in a JSON file
ge() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a + 0 >= b + 0) }'; }

echo "e2e: $duration s per controller at $rate Hz; results in $out"
t0=$SECONDS
# --timeout-s bounds a hang: in the qemu guest it is guest time, which host load does not consume.
if ! "$root/tools/vcan/run.sh" --ifaces vcan0,vcan1,vcan2,vcan3 --writable "$out" --timeout-s $((duration * 3 + 300)) -- \
  "$root/tools/e2e/guest_runs.sh" e2e "$build" "$out" "$duration" "$rate"; then
  echo "FAIL: the vcan harness did not run the processes"
  exit 1
fi
where=$(cat "$out/harness" 2>/dev/null || echo "?")
echo "e2e: the runs took $((SECONDS - t0)) s of wall time ($where)"
[[ $where == qemu ]] && echo "e2e: in the qemu guest time is virtual (-icount): the figures below are guest time, not latency figures of this host"
for r in astrom proposed auto faults plc rate; do
  if grep -q "exit 0" "$out/$r.rc" 2>/dev/null; then pass "$r: pdrd exited 0"; else fail "$r: $(cat "$out/$r.rc" 2>/dev/null || echo 'no exit status')"; tail -5 "$out/$r.pdrd.log" 2>/dev/null; fi
done

# 0: was each run the loop it is judged as? A spoiled run is a failure of the run, not a result.
spoiled=0
judge() {  # [--faults] NAME DURATION_S
  local opt=()
  [[ $1 == --faults ]] && { opt=(--faults); shift; }
  local line
  if line=$("$root/tools/e2e/judge_run.sh" "${opt[@]}" "$out/$1" "$rate" "$2" "$1"); then
    pass "$line"
  else
    fail "$line"
    spoiled=1
  fi
}
judge astrom "$duration"
judge proposed "$duration"
judge auto "$((duration - 10))"
judge rate 14
judge --faults faults 0
if ((spoiled)); then
  echo "SPOILED: at least one run was not the loop it is compared with (figures above); the checks below"
  echo "SPOILED: judge those runs anyway, but their failures are the run's, not necessarily the product's."
fi

# 1-2: metrics of the recorded runs, and pdr-sim's prediction for the same scenario and rate.
steady=$((duration / 2))
if "$build/tools/offline_sim/pdr-report" "$root/config/scenarios/c_manipulator.yaml" \
     --set sample_rate_hz="$rate" --set duration_s="$duration" --set metrics.steady_from_s="$steady" \
     --run astrom="$out/astrom.trace.csv" --run proposed="$out/proposed.trace.csv" --predict \
     --json "$out/report.json" >"$out/report.txt" 2>&1; then
  cat "$out/report.txt"
  for k in astrom proposed; do
    m=$(grep -o "\"measured\": {.*}, \"predicted\"" "$out/report.json" | grep -o "\"$k\": {[^}]*}" | grep -o '"ripple_mean": [-0-9.e+]*' | awk '{print $2}')
    if awk -v m="$m" 'BEGIN { exit !(m != "" && m < 0.02 && m > -0.02) }'; then pass "$k tracks r = 0.8 rad/s (steady mean error $m)"; else fail "$k steady mean error '$m' (|.| < 0.02 expected)"; fi
  done
  fm=$(grep -o '"ripple_factor": {"measured": [0-9.e+-]*' "$out/report.json" | awk '{print $NF}')
  fp=$(grep -o '"predicted": [0-9.e+-]*}}' "$out/report.json" | tr -d '}' | awk '{print $NF}')
  if [[ -n $fm && -n $fp ]] && ge "$fm" "$(awk -v p="$fp" 'BEGIN { print 0.9 * p }')"; then
    pass "ripple astrom/proposed: measured ${fm}x >= 0.9 of pdr-sim's ${fp}x"
  else
    fail "ripple astrom/proposed: measured '${fm}'x, predicted '${fp}'x (need >= 0.9 of it)"
  fi
else
  fail "pdr-report: $(tail -3 "$out/report.txt")"
fi
# The like-with-like premise of 2: pdr-plant (one plant step per SYNC at the loop's rate) applied
# exactly the disturbance samples d(k) pdr-sim generates for the scenario (same seed and rate), the
# random part included. Column d: 4th of the plant's CSV, 5th of pdr-sim's.
if "$build/tools/offline_sim/pdr-sim" "$root/config/scenarios/c_manipulator.yaml" --controller astrom \
     --set sample_rate_hz="$rate" --set duration_s="$duration" --csv "$out/sim.csv" >/dev/null 2>&1; then
  read -r nd dmax <<<"$(awk -F, 'FNR == 1 { next } NR == FNR { d[FNR] = $5; next }
                          (FNR in d) { n++; x = $4 - d[FNR]; if (x < 0) x = -x; if (x > m) m = x }
                          END { printf "%d %.3g\n", n, m }' "$out/sim.csv" "$out/astrom.plant.csv")"
  if [[ ${nd:-0} -ge $((duration * rate - 1)) ]] && awk -v m="$dmax" 'BEGIN { exit !(m < 1e-7) }'; then
    pass "pdr-plant's disturbance is pdr-sim's realization: $nd samples, max |d_plant - d_sim| = $dmax"
  else
    fail "pdr-plant's disturbance differs from pdr-sim's: $nd samples compared, max |difference| $dmax"
  fi
else
  fail "pdr-sim --csv failed"
fi

# 3: the retuner found the gear fundamental.
f0=$(num "$out/auto.stats.json" f0_hz)
switches=$(num "$out/auto.stats.json" switches_started)
if [[ -n $f0 ]] && awk -v f="$f0" 'BEGIN { exit !(f > 0.23 * 0.99 && f < 0.23 * 1.01) }' && ge "${switches:-0}" 1; then
  pass "tau_s: auto found f0 = $f0 Hz (0.23 Hz +-1 %) and switched the compensation on"
else
  fail "tau_s: auto: f0 '${f0}' Hz, switches '${switches}'"
fi

# 4: every loss of the encoder (the link test, then the killed plant) gave the safe command within
#    the timeout, counted in the daemon's own cycles, and control came back after each.
s="$out/faults.stats.json"
if [[ -f $out/faults.trace.csv ]]; then
  # Trace columns: t_s ... flags (11th); bit 0 fresh, bit 1 safe, bit 4 controlled.
  # The loop trips in the cycle in which the silence reaches the timeout: the gap from the last
  # valid frame to the first safe command is at most 0.100 s (1e-6 for floating point).
  awk -F, -v rate="$rate" '
    BEGIN { period = 1.0 / rate; limit = 0.100 + 1e-6 }
    NR == 1 { next }
    { f = int($11); fresh = f % 2; safe = int(f / 2) % 2; ctl = int(f / 16) % 2 }
    { if (prev && $1 - prev > 1.5 * period) skipped = 1; prev = $1 }
    fresh && !safe { last_fresh = $1; skipped = 0 }
    ctl { if (insafe) { resumed++; insafe = 0 } ; was_ctl = 1 }
    safe && was_ctl && !insafe { insafe = 1; was_ctl = 0; n++; gap = $1 - last_fresh;
                                  printf "episode %d: safe at t = %.3f s, %.3f s after the last encoder frame%s\n", n, $1, gap,
                                         skipped ? " (the daemon itself missed cycles: not judged)" : "";
                                  if (!skipped && (gap > limit || gap <= 0)) bad++ }
    END { printf "episodes %d resumed %d bad %d\n", n, resumed, bad }' "$out/faults.trace.csv" >"$out/faults.episodes"
  cat "$out/faults.episodes"
  read -r _ n _ resumed _ bad <<<"$(tail -1 "$out/faults.episodes")"
  if [[ $n -ge 2 && $bad -eq 0 ]]; then
    pass "encoder lost $n times (link down, plant killed): safe command within the 0.100 s timeout each time"
  else
    fail "encoder losses: $n episodes (>= 2 expected), $bad outside the timeout"
  fi
  if [[ $resumed -ge $n && $n -ge 1 ]]; then pass "control resumed after each ($resumed)"; else fail "control resumed $resumed times after $n losses"; fi
else
  fail "no faults trace"
fi
# The peer's view: a safe valve frame after the plant was killed (the start-up wait sends it too, so
# only frames stamped after the kill count; candump -t a and faults.steps share CLOCK_REALTIME).
killed=$(awk '$1 == "plant_killed" { print $2 }' "$out/faults.steps" 2>/dev/null)
after=$(awk -v k="${killed:-0}" '{ t = substr($1, 2, length($1) - 2) + 0 } t > k && $3 == "220#00000000" { n++ } END { print n + 0 }'         "$out/faults.candump.log" 2>/dev/null)
if [[ -n $killed && ${after:-0} -gt 0 ]]; then pass "candump saw $after safe valve frames 220#00000000 after the plant was killed"; else fail "candump saw no safe valve frame after the kill ('$killed')"; fi
rec=$(num "$s" recoveries)
if ge "${rec:-0}" 1; then pass "recoveries counted: $rec"; else fail "recoveries '${rec}'"; fi

# 5: what was survived, as the statistics say it. Remote frames on the encoder id pass pdrd's kernel
# filter (it matches the id and its format, not the RTR bit) and are rejected by reason RemoteFrame.
for reason in DlcTooShort:10 OutOfRange:5 RemoteFrame:5; do
  n=$(num "$s" "${reason%:*}")
  if ge "${n:-0}" "${reason#*:}"; then pass "garbage: $n frames rejected as ${reason%:*}"; else fail "garbage: '$n' rejected as ${reason%:*} (${reason#*:} sent)"; fi
done
e=$(num "$s" rx_error_frames)
if ge "${e:-0}" 1; then pass "error frame counted ($e)"; else fail "error frames '${e}'"; fi
rxd=$(num "$s" rx_enetdown); txd=$(num "$s" tx_enetdown)
down=$(( ${rxd:-0} + ${txd:-0} ))
reopens=$(num "$s" reopens)
if ge "$down" 1 && ge "${reopens:-0}" 1; then pass "link down counted ($down ENETDOWN), socket rebound ($reopens)"; else fail "link down: ENETDOWN '$down', reopens '$reopens'"; fi

# 6: an independent peer's view of the bus.
if [[ -s $out/candump.log ]]; then
  for id in 080 190 220; do
    hz=$(awk -v id="$id" '{ split($3, f, "#"); if (f[1] == id) { t = substr($1, 2, length($1) - 2) + 0; if (!n) t0 = t; t1 = t; n++ } }
                          END { if (n > 1 && t1 > t0) printf "%.1f", (n - 1) / (t1 - t0); else print 0 }' "$out/candump.log")
    if awk -v h="$hz" -v r="$rate" 'BEGIN { exit !(h > 0.95 * r && h < 1.05 * r) }'; then pass "candump: 0x$id at $hz Hz ($rate configured)"; else fail "candump: 0x$id at '$hz' Hz, $rate configured (+-5 %)"; fi
  done
else
  fail "no candump log"
fi

# 7: the PLC's set-point. Judged on the trace's values, not on times (the PLC's start in the guest
#    takes guest time of its own, so the steps do not fall on the nominal seconds).
p="$out/plc.stats.json"
if [[ -f $out/plc.trace.csv ]]; then
  # Columns: t_s r y u spool_percent ... flags (11th); the profile's bound per row is 0.5 rad/s per s
  # times the time since the row before (1/rate, more if cycles were skipped), + 1e-5 for the trace's
  # 6 significant digits. While the PLC's enable bit is clear (flags bit 32, disabled) r is held at
  # y, which moves as the plant does: those rows are not bound by the profile, but the first enabled
  # row after them is (control resumes from r = y).
  read -r maxex saw08 saw05 last_r ymean ny ndis badis <<<"$(awk -F, -v rate="$rate" '
    NR == 1 { next }
    { t = $1 + 0; r = $2 + 0; y = $3 + 0; dis = int($11 / 32) % 2 }
    dis && ($5 + 0 != 0 || r - y > 1e-5 || y - r > 1e-5) { badis++ }
    dis && en { ndis++ }
    !dis { en = 1 }
    NR > 2 && !dis { d = r - pr; if (d < 0) d = -d; ex = d - 0.5 * (t - pt) - 1e-5; if (ex > maxex) maxex = ex }
    { pr = r; pt = t }
    r > 0.8 - 1e-9 && r < 0.8 + 1e-9 { saw08 = 1 }
    saw08 && !dis && r > 0.5 - 1e-9 && r < 0.5 + 1e-9 { saw05 = 1; ys[n05++] = y }
    END { s = 0; k = 0; for (i = int(n05 / 2); i < n05; ++i) { s += ys[i]; k++ }
          printf "%.3g %d %d %.6g %.4f %d %d %d\n", maxex + 0, saw08, saw05, pr, k ? s / k : -1, k, ndis, badis }' "$out/plc.trace.csv")"
  if awk -v m="$maxex" 'BEGIN { exit !(m <= 0) }'; then pass "plc: r moved at most 0.5 rad/s per s while enabled, and from r = y at the enable (worst excess $maxex)"; else fail "plc: r moved faster than the profile allows (excess $maxex rad/s)"; fi
  # 3 s of frames with the enable bit clear: >= 2.5 s of disabled cycles after the first enabled one
  # (before the PLC's first frame the axis is disabled too), each the safe command with r = y.
  if ge "$ndis" "$((rate * 5 / 2))" && [[ $badis -eq 0 ]]; then
    pass "plc: the PLC's enable bit clear: $ndis disabled cycles, each the safe command (spool 0 %) with r held at y"
  else
    fail "plc: $ndis disabled cycles (>= $((rate * 5 / 2)) expected), $badis of them not the safe command with r = y"
  fi
  if [[ $saw08 -eq 1 && $saw05 -eq 1 ]]; then pass "plc: r followed the PLC's 0.8, then 0.5 rad/s"; else fail "plc: r reached 0.8: $saw08, then 0.5: $saw05"; fi
  if awk -v m="$ymean" 'BEGIN { exit !(m > 0.47 && m < 0.53) }'; then pass "plc: y settled on 0.5 rad/s (mean $ymean over the second half, $ny cycles)"; else fail "plc: y mean '$ymean' over the second half of r = 0.5 (0.5 +- 0.03 expected)"; fi
  if awk -v r="$last_r" 'BEGIN { exit !(r > -1e-9 && r < 1e-9) }' && grep -q "fault SetpointStale" "$out/plc.pdrd.log"; then
    pass "plc: the PLC's silence latched SetpointStale and r ramped to the timeout value 0"
  else
    fail "plc: last r '$last_r' (0 expected after SetpointStale); $(grep -c SetpointStale "$out/plc.pdrd.log") SetpointStale lines"
  fi
  for reason in OutOfRange DlcTooShort; do
    n=$(grep -o "\"setpoint_rejected_by_reason\": {[^}]*}" "$p" | grep -o "\"$reason\": [0-9]*" | awk '{print $2}')
    if [[ ${n:-0} -eq 1 ]]; then pass "plc: the $reason set-point frame rejected and counted"; else fail "plc: '$n' set-point frames counted as $reason (1 sent)"; fi
  done
  v=$(num "$p" setpoint_valid); st=$(num "$p" setpoint_stale_events)
  if ge "${v:-0}" 100 && [[ ${st:-0} -eq 1 ]]; then pass "plc: $v valid set-point frames, $st stale event"; else fail "plc: valid '$v', stale events '$st' (>= 100, 1)"; fi
else
  fail "no plc trace"
fi

echo "e2e: $fails failure(s); logs in $out"
[[ $fails -eq 0 ]]
