//! `manylights bench`: the figures the issues ask for, each against a baseline measured in
//! the same run. (Filled in per issue; see README "Benchmarks".)

use anyhow::Result;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Which benchmark: pt (path-tracing throughput)
    #[arg(default_value = "pt")]
    pub which: String,
}

pub fn run(_a: BenchArgs) -> Result<()> {
    anyhow::bail!("no benchmarks yet")
}
