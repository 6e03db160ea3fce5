//! Print a summary of each log given on the command line: `cargo run --example log_info -- FILE...`

fn main() {
    let mut failed = false;
    for path in std::env::args().skip(1) {
        match navfuse_logs::read_log(&path) {
            Ok(log) => println!("== {path}\n{}", navfuse_logs::info(&log)),
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}
