# Shell helpers the rig's scripts share (sourced, not run).

# build_rig [DEBIAN_PACKAGE...]: installs what the machine lacks (scripts/setup.sh, plus the
# packages named), builds the release binaries, sets $bin to their directory and keeps
# iceoryx2 quiet unless IOX2_LOG_LEVEL says otherwise.
build_rig() {
  scripts/setup.sh "$@"
  cargo build --release --locked -q --bins
  bin=target/release
  export IOX2_LOG_LEVEL="${IOX2_LOG_LEVEL:-Error}"
}

# batch_lanes: episodes per lane group (cdpr_model::batch::LANES), as the episodes example
# (built by the caller) says.
batch_lanes() {
  target/release/examples/episodes --lanes
}
