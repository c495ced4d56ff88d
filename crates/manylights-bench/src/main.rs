//! `manylights-bench`: the benchmarks' command line (see the library's docs).

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "manylights-bench",
    version,
    about = "Benchmarks of manylights, each against a baseline measured in the same run"
)]
struct Cli {
    #[command(flatten)]
    args: manylights_bench::BenchArgs,
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = manylights_bench::run(cli.args) {
        let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("error: {}", msg.join(": "));
        std::process::exit(1);
    }
}
