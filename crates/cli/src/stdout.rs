//! Writing the reports to standard output without panicking when the reader goes away.
//!
//! `println!` panics when stdout is closed (`armcal run … | head`: "failed printing to stdout:
//! Broken pipe"). The program's output goes through [`outln!`] and [`out!`] instead: after a
//! closed pipe the rest of the report is dropped quietly, but the program goes on, so the
//! files it was asked for (`--json`, `--out`) are still written, and it ends with success (the
//! reader has what it wanted, as `head` and `grep -q` expect); any other write error ends it
//! with the error on stderr.

use std::fmt;
use std::io::{ErrorKind, Write};
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once the reader has closed standard output.
static CLOSED: AtomicBool = AtomicBool::new(false);

/// Writes `args` to stdout; see the [module documentation](self).
pub fn write(args: fmt::Arguments<'_>) {
    if CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) {
        if e.kind() == ErrorKind::BrokenPipe {
            CLOSED.store(true, Ordering::Relaxed);
            return;
        }
        eprintln!("error: writing to standard output: {e}");
        std::process::exit(1);
    }
}

/// `println!` to stdout that does not panic on a closed pipe.
macro_rules! outln {
    () => {
        $crate::stdout::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` to stdout that does not panic on a closed pipe.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!($($arg)*))
    };
}
