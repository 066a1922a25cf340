#!/usr/bin/env bash
# Run heavy jobs one after another on one core: scripts/queue.sh WAIT_PID 'cmd1' 'cmd2' ...
# (waits for WAIT_PID first, 0 for none; prints a start and end line per command; each command
# redirects its own output, e.g. 'csac-arm ... > logs/run.log 2>&1').
set -u
wait_pid=$1; shift
while [ "$wait_pid" != 0 ] && kill -0 "$wait_pid" 2>/dev/null; do sleep 20; done
for cmd in "$@"; do
  echo "$(date -u +%FT%TZ) start: $cmd"
  bash -c "$cmd"
  echo "$(date -u +%FT%TZ) end ($?): $cmd"
done
