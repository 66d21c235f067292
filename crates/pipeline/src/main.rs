//! The `pipeline` command line: `pipeline validate FILE` checks a scenario (the closed-loop run is
//! work in progress; see the pipeline issue).

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.as_slice() {
        [command, file] if command == "validate" => match pipeline::scenario::load(std::path::Path::new(file)) {
            Ok(loaded) => {
                println!("{file}: ok ({})", loaded.scenario.name);
                ExitCode::SUCCESS
            }
            Err(errors) => {
                for error in errors {
                    eprintln!("{error}");
                }
                ExitCode::from(2)
            }
        },
        _ => {
            eprintln!("usage: pipeline validate FILE (the closed-loop run is not implemented yet)");
            ExitCode::from(2)
        }
    }
}
