# Sourced by tools/e2e/pair.sh and faults.sh: pdr-plant in lockstep with pdrd's SYNC, at pdrd's rate.
#   start_plant BUILD IFACE RATE_HZ PREFIX [pdr-plant args...]   sets $plant (its pid); 1 on failure
#   stop_plant                                                   SIGTERM, then waits for it
#   demote_plant                                                 back to SCHED_OTHER (before a kill)
# start_plant returns once the plant has opened its bus (it prints its description line after that),
# not after a fixed sleep: a SYNC sent before the plant listens would be lost, and the plant's time
# would lag pdrd's by a cycle for good.
start_plant() {
  local build=$1 iface=$2 rate=$3 prefix=$4
  shift 4
  local root
  root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
  if ((1000000 % rate != 0)); then
    echo "plant.sh: RATE_HZ $rate must divide 1000000 (one plant step per SYNC of a whole number of us)" >&2
    return 1
  fi
  local log="$prefix.plant.log" before
  touch "$log"
  before=$(wc -l <"$log")
  "$build/tools/plant_emulator/pdr-plant" --config "$root/config/plant/manipulator.yaml" \
    --set bus.interface="$iface" --set timing=sync --set sample_rate_hz="$rate" \
    --set sync_period_us="$((1000000 / rate))" "$@" >>"$log" 2>&1 &
  plant=$!
  until tail -n +"$((before + 1))" "$log" | grep -q 'per SYNC'; do
    if ! kill -0 "$plant" 2>/dev/null; then
      echo "plant.sh: pdr-plant on $iface exited before it was ready:" >&2
      tail -n +"$((before + 1))" "$log" >&2
      return 1
    fi
    sleep 0.02
  done
  # The plant stands for the encoder and valve hardware, which answer at once: its loop (the main
  # thread only, not its CSV writer) runs SCHED_FIFO 70, below pdrd's RT thread (80), where that is
  # allowed, so it is not the emulator's scheduling that is measured. Only now: its start-up at
  # FIFO 70 would hold off another plant of the same priority on a single CPU (the guest's).
  chrt -f -p 70 "$plant" >/dev/null 2>&1 || true
}
# Back to SCHED_OTHER first: a process's exit runs at its own priority and would hold off the other
# plants for as long as its teardown takes.
demote_plant() {
  chrt -o -p 0 "$plant" >/dev/null 2>&1 || true
}
stop_plant() {
  demote_plant
  kill "$plant" 2>/dev/null
  wait "$plant" 2>/dev/null
}
