//! The `tddob` binary end to end, one test binary by subject: what a run writes, the bad-input
//! catalogue, regression checks, sweeps and merges, output folders, signals, the files a
//! command reads, who owns an output, staging, output paths and truthful messages. The
//! helpers that spawn the binary are in `support`.

mod bad_input;
mod check;
mod files;
mod messages;
mod outputs;
mod ownership;
mod paths;
mod run;
mod signals;
mod staging;
mod support;
mod sweeps;
