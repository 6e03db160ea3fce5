//! Issue 21: `navfuse replay LOG... --out-dir DIR` writes the batch summary table as
//! `DIR/summary.csv` and `DIR/summary.parquet` (the Python fleet's table): one row per log in
//! the batch's order, the printed figures, a failed log a row with its error, the two files
//! equal cell for cell.

mod common;
use common::*;
use navfuse_io::batch_table::COLUMNS;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::Field;
use std::path::PathBuf;

/// A cell of either file, for comparing them.
#[derive(Debug, PartialEq)]
enum Value {
    Null,
    Text(String),
    Int(i64),
    Float(f64),
}

fn parquet_rows(path: &std::path::Path) -> (Vec<String>, Vec<Vec<Value>>) {
    let reader = SerializedFileReader::new(std::fs::File::open(path).expect("summary.parquet"))
        .expect("a Parquet file");
    let names = reader
        .metadata()
        .file_metadata()
        .schema()
        .get_fields()
        .iter()
        .map(|f| f.name().to_string())
        .collect();
    let rows = reader
        .get_row_iter(None)
        .expect("rows")
        .map(|r| {
            r.expect("row")
                .get_column_iter()
                .map(|(_, f)| match f {
                    Field::Null => Value::Null,
                    Field::Str(s) => Value::Text(s.clone()),
                    Field::Long(i) => Value::Int(*i),
                    Field::Double(x) => Value::Float(*x),
                    other => panic!("unexpected Parquet field {other:?}"),
                })
                .collect()
        })
        .collect();
    (names, rows)
}

/// The CSV's cells typed as the Parquet's (an empty cell is a null, except in the warnings
/// column, whose empty text is a value in both).
fn csv_rows(path: &std::path::Path, like: &[Vec<Value>]) -> (Vec<String>, Vec<Vec<Value>>) {
    let mut r = csv::Reader::from_path(path).expect("summary.csv");
    let names = r
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    let rows = r
        .records()
        .zip(like)
        .map(|(rec, want)| {
            rec.expect("record")
                .iter()
                .zip(want)
                .map(|(cell, w)| match w {
                    Value::Null if cell.is_empty() => Value::Null,
                    Value::Int(_) => Value::Int(cell.parse().expect("an integer")),
                    Value::Float(_) => Value::Float(cell.parse().expect("a float")),
                    _ => Value::Text(cell.to_string()),
                })
                .collect()
        })
        .collect();
    (names, rows)
}

#[test]
fn batch_writes_the_summary_table_as_csv_and_parquet() {
    let Some(data) = shared_data() else { return };
    let dir = scratch("batch-table");
    let mut logs: Vec<PathBuf> = [
        "px4_sitl_mission/px4_sitl_mission.ulg",
        "ap_copter_cuavv5_a/ap_copter_cuavv5_a.bin",
        "ap_quadplane_sitl_tlog/ap_quadplane_sitl_tlog.tlog",
    ]
    .iter()
    .map(|p| data.join("logs").join(p))
    .collect();
    let corrupt = dir.join("corrupt.ulg");
    let mut bytes = b"ULog\x01\x12\x35".to_vec();
    bytes.extend((0..1024).map(|k| (k % 256) as u8));
    std::fs::write(&corrupt, bytes).expect("test I/O");
    // A log whose solution would be the table, and the same log twice: each its own solution.
    let clash = dir.join("summary.ulg");
    std::fs::copy(&logs[0], &clash).expect("test I/O");
    logs.push(corrupt.clone());
    logs.push(clash.clone());
    logs.push(logs[1].clone());
    let out = dir.join("out");
    let mut args = vec!["replay", "-q"];
    args.extend(logs.iter().map(|p| p.to_str().expect("utf-8 path")));
    args.extend([
        "--out-dir",
        out.to_str().expect("utf-8 path"),
        "--out-rate",
        "10",
    ]);
    let printed = navfuse_ok(&args);

    let (names, rows) = parquet_rows(&out.join("summary.parquet"));
    assert_eq!(names, COLUMNS);
    assert_eq!(rows.len(), logs.len());
    let (csv_names, csv) = csv_rows(&out.join("summary.csv"), &rows);
    assert_eq!(csv_names, COLUMNS);
    assert_eq!(csv, rows, "the CSV and the Parquet table differ");

    let printed: Vec<&str> = printed
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with("warning: "))
        .collect();
    assert_eq!(printed.len(), logs.len(), "{printed:?}");
    for ((log, row), line) in logs.iter().zip(&rows).zip(&printed) {
        let log = log.to_str().expect("utf-8 path");
        assert_eq!(row[0], Value::Text(log.to_string()));
        let rest = line
            .strip_prefix(log)
            .expect("the printed row starts with its log");
        if let Value::Text(e) = &row[9] {
            // A failed log: its error as printed, nulls for the figures and the solution.
            assert_eq!(rest.trim(), format!("error: {e}"), "{log}");
            assert!(
                row[1..8].iter().all(|v| *v == Value::Null),
                "{log}: {row:?}"
            );
            assert_eq!(row[8], Value::Text(String::new()));
            assert_eq!(row[10], Value::Null);
            continue;
        }
        let (Value::Float(duration), Value::Int(imu), Value::Int(used), Value::Int(rejected)) =
            (&row[1], &row[2], &row[3], &row[4])
        else {
            panic!("{log}: {row:?}");
        };
        let agree = match &row[7] {
            Value::Float(m) => format!("{m:.3}"),
            _ => "-".into(),
        };
        assert_eq!(
            rest.split_whitespace().collect::<Vec<_>>(),
            [
                format!("{duration:.1}"),
                imu.to_string(),
                used.to_string(),
                rejected.to_string(),
                agree
            ],
            "{log}"
        );
        assert!(*imu > 100 && *used > 10, "{log}: {row:?}");
        assert!(matches!(row[5], Value::Int(n) if n >= 0), "{log}: {row:?}");
        assert!(matches!(row[6], Value::Int(n) if n >= 0), "{log}: {row:?}");
        let Value::Text(sol) = &row[10] else {
            panic!("{log}: no solution");
        };
        assert!(std::path::Path::new(sol).is_file(), "{sol}");
        assert_eq!(row[9], Value::Null);
    }
    // The shared logs replayed; the onboard estimate of each compared.
    let ok = [0, 1, 2, 4, 5];
    assert!(
        ok.iter()
            .all(|&k| matches!(rows[k][7], Value::Float(m) if m < 20.0)),
        "{rows:?}"
    );
    match &rows[3][9] {
        Value::Text(e) => assert!(e.contains("corrupt.ulg"), "{e}"),
        v => panic!("the corrupt log: {v:?}"),
    }
    let solution = |k: usize| match &rows[k][10] {
        Value::Text(s) => PathBuf::from(s),
        v => panic!("row {k}: {v:?}"),
    };
    assert_eq!(solution(4), out.join("summary-2.csv"));
    assert_eq!(solution(5), out.join("ap_copter_cuavv5_a-2.csv"));
    // The same log twice: the same solution, in two files.
    assert_eq!(
        std::fs::read(solution(1)).expect("solution"),
        std::fs::read(solution(5)).expect("solution")
    );
    // The row of summary.ulg equals that of the log it copies, but for the names.
    assert_eq!(rows[4][1..10], rows[0][1..10]);
}
