//! A 200 k row solution (a 33-minute drive at 100 Hz) reports with figures of bounded size,
//! and a one-row spike survives the decimation.

use navfuse_report::{verify, Report, ReportInput, SolutionTable};
use std::fmt::Write as _;

const ROWS: usize = 200_000;
const SPIKE_ROW: usize = 123_457;

fn write_solution(path: &std::path::Path) {
    let mut s = String::with_capacity(ROWS * 120);
    s.push_str(
        "time_s,lat_deg,lon_deg,height_m,vel_n_mps,vel_e_mps,vel_d_mps,pos_std_n_m,pos_std_e_m,\
         pos_std_d_m,gnss_pos_test_ratio,status\n",
    );
    for i in 0..ROWS {
        let t = i as f64 * 0.01;
        // 10 m/s north-east, a 50 m/s north velocity spike on one row, an outage from 600
        // to 660 s.
        let north = 7.0 * t;
        let vn = if i == SPIKE_ROW { 50.0 } else { 7.0 };
        let lat = 45.0 + north / 111_132.0;
        let lon = 7.0 + 7.0 * t / 78_847.0;
        let dr = (600.0..660.0).contains(&t);
        let status = if t < 30.0 {
            "aligning"
        } else if dr {
            "dead_reckoning"
        } else {
            "nominal"
        };
        let sigma = if dr { 0.5 + (t - 600.0) * 0.05 } else { 0.5 };
        let ratio = ((i / 100) % 7) as f64 * 0.1;
        let _ = writeln!(
            s,
            "{t},{lat},{lon},100,{vn},7,0,{sigma},{sigma},{},{ratio},{status}",
            2.0 * sigma
        );
    }
    std::fs::write(path, s).expect("write solution");
}

#[test]
fn a_200k_row_solution_gives_bounded_figures_and_keeps_a_spike() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("big.csv");
    write_solution(&path);
    let sol = SolutionTable::read(&path).expect("read");
    assert_eq!(sol.len(), ROWS);
    let report = Report::build(&ReportInput {
        title: "big".into(),
        solution: &sol,
        reference: None,
        onboard: None,
        gnss: None,
        extra_summary: Vec::new(),
    })
    .expect("report");
    let names: Vec<&str> = report.figures.iter().map(|f| f.name.as_str()).collect();
    // No attitude or bias columns: only what the file has.
    assert_eq!(names, ["track", "position", "velocity", "test_ratios"]);
    for f in &report.figures {
        let st = verify::svg_stats(&f.svg).unwrap_or_else(|e| panic!("{}: {e}", f.name));
        assert!(st.strokes > 0, "{}", f.name);
        assert!(
            f.svg.len() < 1_500_000,
            "{}: {} bytes for {ROWS} rows: not decimated?",
            f.name,
            f.svg.len()
        );
    }
    // The velocity axis reaches the one-row 50 m/s spike (the axis range comes from the
    // decimated lines): some tick label is at least 40.
    let vel = &report.figures[2].svg;
    let doc = roxmltree::Document::parse(vel).expect("xml");
    let top = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().and_then(|t| t.trim().parse::<f64>().ok()))
        .fold(f64::MIN, f64::max);
    assert!(
        top >= 40.0,
        "highest velocity tick {top}: the spike was decimated away"
    );
    let dr = report
        .summary
        .iter()
        .find(|r| r.name == "dead-reckoning stretches")
        .expect("dead reckoning in the summary");
    assert!(dr.value.starts_with("1 (longest 60.0 s"), "{dr:?}");
}
