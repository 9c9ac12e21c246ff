# Shell helpers the rig's scripts share (sourced, not run).

# rig_config FILE PLANT_CPU CONTROLLER_CPU FIFO_PRIORITY: a [rig] section with this placement
# and locked memory.
rig_config() {
  cat > "$1" <<TOML
[rig]
plant-cpu = $2
controller-cpu = $3
fifo-priority = $4
lock-memory = true
TOML
}

# end_peers PID...: after the plant ended, its end-of-run sample stops the other processes;
# gives them 5 s, then sends Ctrl-C, and waits for them. The first failure's exit code goes
# into $status if it is still 0.
end_peers() {
  local p rc
  for p in "$@"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -INT "$p" 2>/dev/null || true
  done
  for p in "$@"; do
    rc=0; wait "$p" || rc=$?
    [ "$status" -ne 0 ] || status=$rc
  done
}

# build_rig [DEBIAN_PACKAGE...]: installs what the machine lacks (scripts/setup.sh, plus the
# packages named), builds the release binaries, sets $bin to their directory and keeps
# iceoryx2 quiet unless IOX2_LOG_LEVEL says otherwise.
build_rig() {
  scripts/setup.sh "$@"
  cargo build --release --locked -q --bins
  bin=target/release
  export IOX2_LOG_LEVEL="${IOX2_LOG_LEVEL:-Error}"
}

# batch_lanes: episodes per lane group (cdpr_model::batch::LANES), read from the source.
batch_lanes() {
  sed -n 's/^pub const LANES: usize = \([0-9]*\);/\1/p' shared/model/src/batch.rs
}
