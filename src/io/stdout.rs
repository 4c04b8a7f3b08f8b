//! Printing to stdout without panicking when the reader goes away.

/// Prints a line on stdout. When the reader has gone (`stylegestures bench | head -1`), exits
/// quietly with status 141, as a process killed by SIGPIPE would, where `println!` panics.
pub fn print_line(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = writeln!(stdout, "{args}").and_then(|()| stdout.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(141);
        }
        eprintln!("error: cannot write to stdout: {e}");
        std::process::exit(1);
    }
}

/// `println!` for the command lines, through [`print_line`].
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::io::stdout::print_line(format_args!($($arg)*))
    };
}
