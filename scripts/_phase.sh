# phase EXPERIMENT METHODS TASKS SEEDS: one `mp1bench sweep` per (seed, task, method), so a
# second worker started beside the first takes the next run (run locks keep two off one run).
# A sweep stopped by a signal (exit 3) stops the script; any other failure goes on to the
# next run. Sourced by the compute scripts; needs PY and PROFILE.
phase() {
  for seed in $4; do for task in $3; do for method in $2; do
    echo "== $(date -u +%FT%TZ) $method $task s$seed"
    "$PY" -m mp1bench sweep "$1" --profile "$PROFILE" --methods "$method" --tasks "$task" \
      --seeds "$seed" --jobs 1 \
      || { rc=$?; echo "== $method $task s$seed: sweep exited $rc"; [ "$rc" = 3 ] && exit 3; }
  done; done; done
}
