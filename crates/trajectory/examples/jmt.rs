//! Jerk-minimal trajectory from the command line: the quintic from `--start s,v,a` to
//! `--end s,v,a` over `--duration T` seconds, printed as its six coefficients (with `--json`,
//! the last line is `{"coefficients": [a0, ..., a5]}`).
//!
//! `cargo run --release -p drive-stack-trajectory --example jmt -- --start 0,10,0 --end 10,10,0 --duration 1 --json`
//! A duration that is not positive and finite, or a malformed state, exits with code 2.

use clap::Parser;
use std::process::ExitCode;
use trajectory::jmt::{AxisState, Polynomial, jerk_squared_integral};

/// Arguments.
#[derive(Debug, Parser)]
#[command(about = "Jerk-minimal quintic between two (position, velocity, acceleration) states")]
struct Args {
    /// Start state `s,v,a` (metres, m/s, m/s^2).
    #[arg(long, value_parser = parse_state, allow_hyphen_values = true)]
    start: [f64; 3],
    /// End state `s,v,a`.
    #[arg(long, value_parser = parse_state, allow_hyphen_values = true)]
    end: [f64; 3],
    /// Duration, seconds (positive and finite).
    #[arg(long, allow_hyphen_values = true)]
    duration: f64,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn parse_state(text: &str) -> Result<[f64; 3], String> {
    let values: Vec<&str> = text.split(',').map(str::trim).collect();
    let [s, v, a] = values.as_slice() else {
        return Err(format!("expected three comma-separated numbers `s,v,a`, got `{text}`"));
    };
    let number = |field: &str, value: &str| {
        value
            .parse::<f64>()
            .map_err(|error| format!("{field} `{value}` is not a number: {error}"))
            .and_then(|x| if x.is_finite() { Ok(x) } else { Err(format!("{field} must be finite, got {x}")) })
    };
    Ok([number("position", s)?, number("velocity", v)?, number("acceleration", a)?])
}

fn main() -> ExitCode {
    let args = Args::parse();
    let start = AxisState::new(args.start[0], args.start[1], args.start[2]);
    let end = AxisState::new(args.end[0], args.end[1], args.end[2]);
    let polynomial = match Polynomial::quintic(start, end, args.duration) {
        Ok(polynomial) => polynomial,
        Err(error) => {
            eprintln!("error: --duration {}: {error}", args.duration);
            return ExitCode::from(2);
        }
    };
    let c = polynomial.coefficients;
    println!("s(t) = {} + {} t + {} t^2 + {} t^3 + {} t^4 + {} t^5", c[0], c[1], c[2], c[3], c[4], c[5]);
    println!("integrated squared jerk over [0, {}] s: {}", args.duration, jerk_squared_integral(&polynomial));
    if args.json {
        println!("{}", serde_json::json!({ "coefficients": c }));
    }
    ExitCode::SUCCESS
}
