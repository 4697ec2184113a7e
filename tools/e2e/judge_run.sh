#!/usr/bin/env bash
# Was a recorded loop run the discrete system it is compared with? Reads the run's own evidence and
# prints one line: "NAME: clean: ..." (exit 0) or "NAME: SPOILED by timing: ..." (exit 1), with the
# figures. A spoiled run says nothing about the controller: its table must not be presented as the
# product's result (tools/demo.sh and tests/e2e/check_e2e.sh call this first).
#   tools/e2e/judge_run.sh [--faults] PREFIX RATE_HZ DURATION_S NAME
# PREFIX.stats.json (pdrd --stats-json), PREFIX.trace.csv (pdrd --trace), PREFIX.plant.log (pdr-plant's
# summary line). Criteria (docs/vcan_harness.md, "Spoiled runs"):
#   - pdrd ran every cycle: cycles = DURATION_S x RATE_HZ, no overrun, no skipped cycle, no cycle
#     whose execution took longer than the period, no trace record dropped;
#   - after start-up (the first controlled cycle) every cycle had its encoder answer (trace flag
#     fresh) and none was in the safe state: in lockstep the plant answers each SYNC within the
#     cycle, so a missing answer means a process did not get the CPU in time;
#   - start-up took safety.recovery_cycles (20) + 1 cycles at most: the plant answered from pdrd's
#     first SYNC on;
#   - the plant received every SYNC pdrd sent and answered each (plant time = pdrd's time).
# --faults (the fault-injection run, whose encoder is lost on purpose): only the daemon's own
# cycles are judged (overruns, skipped, execution, dropped records). DURATION_S 0: pdrd was stopped
# by a signal, so the number of cycles is not checked.
set -u
faults=0
if [[ ${1:-} == --faults ]]; then faults=1; shift; fi
prefix=$1 rate=$2 duration=$3 name=$4
stats=$prefix.stats.json trace=$prefix.trace.csv plant=$prefix.plant.log
num() { grep -o "\"$1\": [-0-9.e+]*" "$stats" | head -1 | awk '{print $2}'; }
if [[ ! -s $stats ]]; then
  echo "$name: SPOILED: no statistics ($stats): pdrd did not finish"
  exit 1
fi
cycles=$(num cycles) overruns=$(num overruns) skipped=$(num skipped_cycles) over=$(num exec_over_period)
wake_max=$(num max_us)  # the first histogram is wake_latency
dropped=$(num records_dropped) sync_sent=$(num sync_sent) valid=$(num encoder_valid)
expected=$((duration * rate))
where=""  # guest_runs.sh records where the processes ran: in the qemu guest, times are virtual
[[ $(cat "$(dirname "$prefix")/harness" 2>/dev/null) == qemu ]] && where=" (guest time)"
bad=()
# DURATION_S 0: pdrd was stopped by a signal (the fault run), so no cycle count is expected.
if ((duration > 0)); then
  [[ ${cycles:-0} -eq $expected ]] || bad+=("$cycles cycles, $expected expected")
else
  expected="any"
fi
[[ ${overruns:-1} -eq 0 ]] || bad+=("$overruns overruns")
[[ ${skipped:-1} -eq 0 ]] || bad+=("$skipped skipped cycles")
[[ ${over:-1} -eq 0 ]] || bad+=("$over cycles executed longer than the period")
[[ ${dropped:-1} -eq 0 ]] || bad+=("$dropped trace records dropped")
figures="$cycles cycles ($expected expected), $overruns overruns, $skipped skipped, $over over budget, wake-up max ${wake_max} us$where"
if ((faults == 0)); then
  # Trace columns: t_s ... flags (11th): bit 0 fresh, bit 1 safe, bit 4 controlled.
  read -r rows start late safe <<<"$(awk -F, 'NR == 1 { next }
      { f = int($11); fresh = f % 2; sf = int(f / 2) % 2; ctl = int(f / 16) % 2; n++ }
      ctl && !started { started = 1; start = n - 1 }
      started && !fresh { late++ }
      started && sf { safe++ }
      END { printf "%d %d %d %d\n", n, started ? start : -1, late, safe }' "$trace" 2>/dev/null)"
  answered=$(grep -o 'SYNCs answered [0-9]* (received [0-9]*' "$plant" 2>/dev/null | tail -1 | awk '{print $3, $5}')
  read -r p_answered p_received <<<"${answered:-x x}"
  [[ ${rows:-0} -eq ${cycles:-0} ]] || bad+=("trace has ${rows:-0} rows for $cycles cycles")
  if [[ ${start:--1} -lt 0 ]]; then
    bad+=("the controller never took over")
  else
    [[ $start -le 21 ]] || bad+=("start-up took $start cycles (21 at most)")
    [[ ${late:-1} -eq 0 ]] || bad+=("$late cycles after start-up without their encoder answer")
    [[ ${safe:-1} -eq 0 ]] || bad+=("$safe safe cycles after start-up")
  fi
  [[ $p_received == "${sync_sent:-}" ]] || bad+=("the plant received $p_received SYNCs of $sync_sent sent")
  [[ $p_answered == "$p_received" ]] || bad+=("the plant answered $p_answered of $p_received SYNCs")
  figures="$figures; start-up $start cycles, then $late late encoder answers and $safe safe cycles; SYNCs $sync_sent sent, $p_received received and $p_answered answered by the plant; $valid valid encoder frames"
fi
if ((${#bad[@]} > 0)); then
  msg=$(printf '%s; ' "${bad[@]}")
  echo "$name: SPOILED by timing: ${msg%; } [$figures]"
  exit 1
fi
echo "$name: clean: $figures"
