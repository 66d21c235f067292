//! The command line's jobs: one run with its summary and report files ([`run`]), a sweep over
//! many seeds ([`sweep`]), a sweep over a folder of CommonRoad scenarios ([`commonroad_sweep`])
//! and the merge of a sweep's shards ([`sweep_merge`]). `main.rs` parses the arguments and calls
//! these.

pub mod commonroad_sweep;
pub mod run;
pub mod sweep;
pub mod sweep_merge;

pub use run::{Outputs, run_once, run_with_outputs};

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// `println!` for the command line's summaries, without its panic on a closed standard output:
/// `pipeline scenarios/X.ron | head -3` used to end in "failed printing to stdout: Broken pipe"
/// with a backtrace. See [`write_line`].
#[macro_export]
macro_rules! outln {
    () => {
        $crate::cli::write_line(format_args!(""))
    };
    ($($arg:tt)*) => {
        $crate::cli::write_line(format_args!($($arg)*))
    };
}

/// Writes one line to standard output. A closed pipe drops the line and the job goes on (its
/// report files are still written, its exit code is unchanged); any other write error is said
/// once on standard error.
pub fn write_line(args: std::fmt::Arguments<'_>) {
    static WARNED: AtomicBool = AtomicBool::new(false);
    if let Err(error) = writeln!(std::io::stdout().lock(), "{args}")
        && error.kind() != std::io::ErrorKind::BrokenPipe
        && !WARNED.swap(true, Ordering::Relaxed)
    {
        eprintln!("warning: cannot write to standard output: {error}");
    }
}
