//! cdpr-rig's reports: latency distributions read back from files (HdrHistogram `.hgrm` and
//! cyclictest histograms), the summary of a soak's run directory, and the PNG plots.

pub mod plot;
pub mod profile;
pub mod soak;
