#!/usr/bin/env bash
# Stand-in for `systemd-analyze security --offline=yes --threshold=N UNIT` in the self-tests of
# check_unit.sh: reports the exposure $PDR_FAKE_EXPOSURE in systemd 252's format and, like systemd,
# exits 1 when it is above the threshold (tenths).
set -euo pipefail
threshold=100
for a in "$@"; do
  [[ $a == --threshold=* ]] && threshold=${a#--threshold=}
done
exposure=${PDR_FAKE_EXPOSURE:?}
echo "✗ PrivateNetwork=                                             Service has access to the host's network                                                                        0.5"
echo
echo "→ Overall exposure level for pdrd.service: $exposure OK 🙂"
awk -v e="$exposure" -v t="$threshold" 'BEGIN { exit !(e * 10 > t + 1e-9) }' && exit 1
exit 0
