//! Writing the reports to standard output without panicking when the reader goes away.
//!
//! `println!` panics when stdout is closed (`armcal run … | head`: "failed printing to stdout:
//! Broken pipe"). The program's output goes through [`outln!`] and [`out!`] instead: a closed
//! pipe ends the program quietly with success (the reader has what it wanted, as `head` and
//! `grep -q` expect), any other write error ends it with the error on stderr.

use std::fmt;
use std::io::{ErrorKind, Write};

/// Writes `args` to stdout; see the [module documentation](self).
pub fn write(args: fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) {
        if e.kind() == ErrorKind::BrokenPipe {
            std::process::exit(0);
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
