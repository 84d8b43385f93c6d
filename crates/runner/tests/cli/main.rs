//! The `tddob` binary end to end, one test binary by subject: what a run writes, the bad-input
//! catalogue, size bounds, Rerun's environment, events between samples, regression checks,
//! sweeps and merges, output folders, signals, the files a command reads, who owns an output,
//! staging, output paths and truthful messages. The helpers that spawn the binary are in
//! `support`.

mod bad_input;
mod bounds;
mod check;
mod environment;
mod events;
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
