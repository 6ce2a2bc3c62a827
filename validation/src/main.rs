//! `archmesh-validate`: rerun the paper's demonstrations and check them.
//! Exit 0 when every paper bound and regression figure holds, 1 otherwise.
#![forbid(unsafe_code)]

use archmesh_validation::{validate, write_report, ValidateOptions};
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    name = "archmesh-validate",
    about = "Validate archmesh against the paper's Reichstag and occupant demonstrations"
)]
struct Args {
    /// Case folders with case.toml and reference.json.
    #[arg(default_values = ["cases/reichstag", "cases/occupant"])]
    cases: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/validation")]
    out: PathBuf,
    /// Write this run's figures into each reference.json as the new regression figures.
    #[arg(long)]
    acknowledge: bool,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let opts = ValidateOptions {
        cases: a.cases,
        out: a.out,
        acknowledge: a.acknowledge,
    };
    let result = validate(&opts).and_then(|r| write_report(&r, &opts.out).map(|_| r));
    match result {
        Ok(r) => {
            for case in &r.cases {
                for run in &case.runs {
                    for c in archmesh_validation::checks::failing(&run.checks) {
                        println!(
                            "FAIL {} {}: {} = {} (bound {})",
                            case.case, run.name, c.name, c.ours, c.bound
                        );
                    }
                }
            }
            println!(
                "validation {}: {}",
                if r.passed { "passed" } else { "FAILED" },
                opts.out.join("report.md").display()
            );
            if r.passed {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("archmesh-validate: error: {e}");
            ExitCode::from(1)
        }
    }
}
