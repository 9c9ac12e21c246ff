//! cdpr-rig's reports: latency distributions read back from files (HdrHistogram `.hgrm` and
//! cyclictest histograms), the summary of a soak's run directory, the PNG plots, and the
//! picture of a run (`run_figure`).

pub mod plot;
pub mod profile;
pub mod run_figure;
pub mod soak;
