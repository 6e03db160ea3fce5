//! The plain speed CSV reader: what it accepts and how it reports what it does not.

use navfuse_baseline::read_speed_csv;
use std::io::Write;

fn file(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::NamedTempFile::new().expect("temp file");
    f.write_all(text.as_bytes()).expect("write");
    f
}

#[test]
fn accepts_comments_spaces_and_extra_columns() {
    let f = file("# speed log\nfix, t_s , speed_mps\n3, 0.0, 1.5\n\n3, 1.0 , 2.5\n");
    let s = read_speed_csv(f.path()).expect("reads");
    assert_eq!(s, vec![(0.0, 1.5), (1.0, 2.5)]);
}

#[test]
fn bad_cell_names_file_and_line() {
    let f = file("t_s,speed_mps\n0,1\n1,fast\n");
    let e = read_speed_csv(f.path()).expect_err("bad cell").to_string();
    let want = format!("{}:3:", f.path().display());
    assert!(
        e.starts_with(&want) && e.contains("speed_mps") && e.contains("fast"),
        "{e}"
    );
}

#[test]
fn time_going_back_names_the_line() {
    let f = file("t_s,speed_mps\n0,1\n2,1\n1,1\n");
    let e = read_speed_csv(f.path()).expect_err("time back").to_string();
    assert!(e.contains(":4:") && e.contains("not after"), "{e}");
}

#[test]
fn missing_column_and_empty_file_are_format_errors() {
    let f = file("t_s,speed_kmh\n0,1\n");
    let e = read_speed_csv(f.path())
        .expect_err("no speed_mps")
        .to_string();
    assert!(e.contains("speed_mps"), "{e}");
    let f = file("t_s,speed_mps\n");
    let e = read_speed_csv(f.path()).expect_err("no rows").to_string();
    assert!(e.contains("no data rows"), "{e}");
}

#[test]
fn ragged_row_names_the_line() {
    let f = file("t_s,speed_mps\n0,1\n1,2,3\n");
    let e = read_speed_csv(f.path()).expect_err("ragged").to_string();
    assert!(e.contains(":3:"), "{e}");
}

#[test]
fn missing_file_names_the_file() {
    let e = read_speed_csv(std::path::Path::new("/nonexistent/speeds.csv"))
        .expect_err("missing")
        .to_string();
    assert!(e.contains("/nonexistent/speeds.csv"), "{e}");
}
