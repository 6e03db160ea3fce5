//! Damaged and hostile input: cut files, flipped bytes, and hand-made records that crashed
//! the format crates. Nothing may panic; a cut file gives its valid prefix and says it was cut;
//! corruption is stepped over and counted.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::mpsc;
use std::time::Duration;

use common::{logs_dir, Rng};
use navfuse_logs::{read_bytes, LogData, LogErrorKind, LogFormat, SkipReason};

/// One log per format (and both MAVLink versions).
const SAMPLES: &[(&str, &str)] = &[
    ("px4_fmuv5_roboto", "px4_fmuv5_roboto.ulg"),
    ("ap_copter_cuavv5_b", "ap_copter_cuavv5_b.bin"),
    ("ap_copter_tlog_2013", "ap_copter_tlog_2013.tlog"),
    ("ap_copter_tlog_bruno", "ap_copter_tlog_bruno.tlog"),
];

/// Hang guard, not a speed test: each damage run gets this long before the test fails.
const HANG_LIMIT: Duration = Duration::from_secs(300);

fn with_hang_guard(name: &str, f: impl FnOnce() + Send + 'static) {
    let (tx, rx) = mpsc::channel();
    let h = std::thread::spawn(move || {
        f();
        let _ = tx.send(());
    });
    match rx.recv_timeout(HANG_LIMIT) {
        Ok(()) => h.join().unwrap(),
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            // The closure panicked: re-raise its failure.
            if let Err(p) = h.join() {
                std::panic::resume_unwind(p);
            }
        }
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("{name}: no result within {HANG_LIMIT:?}"),
    }
}

fn load(dir: &str, file: &str) -> Option<Vec<u8>> {
    let d = logs_dir()?;
    std::fs::read(d.join(dir).join(file)).ok()
}

/// What every result must satisfy, damaged or not.
fn check_sane(what: &str, d: &LogData, len: usize) {
    let s = &d.stats;
    assert_eq!(s.bytes_total, len as u64, "{what}");
    assert_eq!(
        s.bytes_in_records + s.bytes_skipped(),
        s.bytes_total,
        "{what}: byte account"
    );
    for inst in &d.imu {
        assert!(
            inst.samples.iter().all(|x| x.is_finite()),
            "{what}: IMU not finite"
        );
    }
    assert!(
        d.gnss.iter().all(|g| g.is_finite()),
        "{what}: GNSS not finite"
    );
    for seg in &d.segments {
        for (k, inst) in d.imu.iter().enumerate() {
            let s = &inst.samples[seg.imu[k].clone()];
            assert!(
                s.windows(2).all(|w| w[1].t_s > w[0].t_s),
                "{what}: IMU time order"
            );
        }
        let g = &d.gnss[seg.gnss.clone()];
        assert!(
            g.windows(2).all(|w| w[1].t_s > w[0].t_s),
            "{what}: GNSS time order"
        );
    }
}

/// The (t, rates) of a primary-IMU sample: independent of the dt the reader chose.
fn imu_key(d: &LogData) -> Vec<(f64, [f64; 6])> {
    d.imu.first().map_or_else(Vec::new, |i| {
        i.samples
            .iter()
            .map(|s| {
                let w = s.omega_ib_b();
                let f = s.f_b();
                (s.t_s, [w.x, w.y, w.z, f.x, f.y, f.z])
            })
            .collect()
    })
}

fn close(a: &[f64; 6], b: &[f64; 6]) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= 1e-9 * y.abs().max(1.0))
}

#[test]
fn cut_files_give_their_valid_prefix_and_say_so() {
    for &(dir, file) in SAMPLES {
        let Some(bytes) = load(dir, file) else { return };
        with_hang_guard(dir, move || {
            let full = read_bytes(&bytes).unwrap();
            let full_imu = imu_key(&full);
            let mut rng = Rng(0x5EED_0001 ^ bytes.len() as u64);
            let mut cuts: Vec<usize> = (0..20).map(|_| rng.below(bytes.len())).collect();
            cuts.extend([0, 1, 7, 9, 16, 100, bytes.len() - 1]);
            for cut in cuts {
                let what = format!("{dir} cut at {cut}");
                match read_bytes(&bytes[..cut]) {
                    Ok(d) => {
                        check_sane(&what, &d, cut);
                        // Either the file now ends inside a record and says so, or the cut
                        // fell on a record boundary and every byte is in a record or was
                        // skipped before (as in the whole file).
                        let cut_record = d.stats.skipped.get(&SkipReason::Truncated);
                        assert_eq!(d.stats.truncated, cut_record.is_some(), "{what}");
                        if !d.stats.truncated {
                            assert!(
                                d.stats.bytes_skipped() <= full.stats.bytes_skipped(),
                                "{what}"
                            );
                        }
                        // A prefix of the whole file's samples, except near the cut where a
                        // reader may lack the next records to judge the last few.
                        let imu = imu_key(&d);
                        assert!(imu.len() <= full_imu.len() + 1, "{what}");
                        for (k, (a, b)) in imu
                            .iter()
                            .zip(&full_imu)
                            .enumerate()
                            .take(imu.len().saturating_sub(5))
                        {
                            assert!(
                                a.0 == b.0 && close(&a.1, &b.1),
                                "{what}: IMU sample {k} differs"
                            );
                        }
                    }
                    Err(e) => {
                        // Only when too little is left to tell the format.
                        assert!(cut < 16, "{what}: {e}");
                        assert!(
                            matches!(e.kind, LogErrorKind::UnknownFormat { .. }),
                            "{what}: {e}"
                        );
                        assert_eq!(e.offset, Some(0));
                    }
                }
            }
        });
    }
}

#[test]
fn flipped_bytes_are_stepped_over_and_counted() {
    for &(dir, file) in SAMPLES {
        let Some(bytes) = load(dir, file) else { return };
        with_hang_guard(dir, move || {
            let full = read_bytes(&bytes).unwrap();
            let mut rng = Rng(0x5EED_0002 ^ bytes.len() as u64);
            let mut damage_seen = 0;
            for trial in 0..20 {
                let mut b = bytes.clone();
                // Half the trials anywhere, half past the first tenth (ULog and DataFlash put
                // their definitions at the start).
                let lo = if trial % 2 == 0 { 0 } else { b.len() / 10 };
                for _ in 0..20 {
                    let i = lo + rng.below(b.len() - lo);
                    b[i] ^= 1 + rng.below(255) as u8;
                }
                // And one burst of garbage.
                let at = lo + rng.below(b.len() - lo - 200);
                for x in &mut b[at..at + 200] {
                    *x = rng.next_u64() as u8;
                }
                let what = format!("{dir} flip trial {trial}");
                match read_bytes(&b) {
                    Ok(d) => {
                        check_sane(&what, &d, b.len());
                        let skipped = d.stats.bytes_skipped()
                            + d.stats.skipped.values().map(|c| c.records).sum::<u64>();
                        let before = full.stats.bytes_skipped()
                            + full.stats.skipped.values().map(|c| c.records).sum::<u64>();
                        if skipped > before {
                            damage_seen += 1;
                        }
                        // Past the definitions, most of the log survives 20 bad bytes and a
                        // 200-byte burst. (Damage to a DataFlash FMT or a ULog format loses
                        // that message type: nothing else describes its layout.)
                        let (n, m) = (imu_key(&d).len(), imu_key(&full).len());
                        if trial % 2 == 1 {
                            assert!(n * 10 >= m * 5, "{what}: {n} of {m} IMU samples left");
                        }
                    }
                    Err(e) => {
                        // Only ULog has a section whose loss loses everything.
                        assert_eq!(d_format(&bytes), LogFormat::Ulog, "{what}: {e}");
                        assert!(e.offset.is_some(), "{what}: {e}");
                        assert!(!e.to_string().is_empty());
                    }
                }
            }
            assert!(
                damage_seen >= 15,
                "{dir}: damage noticed in only {damage_seen} of 20 trials"
            );
        });
    }
}

fn d_format(bytes: &[u8]) -> LogFormat {
    navfuse_logs::detect(bytes).unwrap()
}

// --- Hand-made records that the format crates mishandle (regression tests) ---

/// A DataFlash FMT record defining `ty` with total length `len`.
fn fmt_record(ty: u8, len: u8, name: &str, format: &str, labels: &str) -> Vec<u8> {
    let mut r = vec![0xA3, 0x95, 0x80, ty, len];
    let mut field = |s: &str, n: usize| {
        let mut f = s.as_bytes().to_vec();
        f.resize(n, 0);
        r.extend_from_slice(&f);
    };
    field(name, 4);
    field(format, 16);
    field(labels, 64);
    r
}

fn dataflash_with_bad_fmt() -> Vec<u8> {
    let mut b = fmt_record(0x80, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Labels");
    b.extend(fmt_record(0x81, 11, "TST", "Q", "TimeUS"));
    b.extend(fmt_record(0x82, 1, "BAD", "Q", "TimeUS")); // length below the 3-byte header
    for t in [1_000_000u64, 2_000_000] {
        b.extend_from_slice(&[0xA3, 0x95, 0x81]);
        b.extend_from_slice(&t.to_le_bytes());
    }
    b.extend_from_slice(&[0xA3, 0x95, 0x82, 0, 0, 0]);
    b.extend_from_slice(&[0xA3, 0x95, 0x81]);
    b.extend_from_slice(&3_000_000u64.to_le_bytes());
    b
}

/// ardupilot-binlog 0.2's Reader computes `msg_len - 3` unchecked and panics on a FMT whose
/// length is below 3. Ours rejects that FMT and reads on.
#[test]
fn regression_dataflash_fmt_length_below_header() {
    let b = dataflash_with_bad_fmt();
    let crate_reader = std::panic::catch_unwind(|| {
        ardupilot_binlog::Reader::new(std::io::Cursor::new(dataflash_with_bad_fmt())).count()
    });
    assert!(
        crate_reader.is_err(),
        "ardupilot-binlog no longer panics: the workaround may go"
    );
    let d = read_bytes(&b).unwrap();
    assert_eq!(d.stats.decoded["TST"], 3);
    assert_eq!(d.stats.skipped_records(SkipReason::Malformed), 1);
    assert_eq!(d.stats.skipped[&SkipReason::Resync].bytes, 6);
    assert!(!d.stats.truncated);
    check_sane("bad FMT", &d, b.len());
}

fn ulog_record(ty: u8, body: &[u8]) -> Vec<u8> {
    let mut r = (body.len() as u16).to_le_bytes().to_vec();
    r.push(ty);
    r.extend_from_slice(body);
    r
}

fn ulog_header() -> Vec<u8> {
    let mut b = b"ULog\x01\x12\x35\x01".to_vec();
    b.extend_from_slice(&0u64.to_le_bytes());
    b.extend(ulog_record(b'B', &[0u8; 40]));
    b.extend(ulog_record(b'F', b"tst:uint64_t timestamp;float x"));
    b
}

fn ulog_data(msg_id: u16, t: u64, x: f32) -> Vec<u8> {
    let mut body = msg_id.to_le_bytes().to_vec();
    body.extend_from_slice(&t.to_le_bytes());
    body.extend_from_slice(&x.to_le_bytes());
    ulog_record(b'D', &body)
}

/// px4-ulog 0.6 indexes `A` (subscription) and `P` (parameter) payloads without checking
/// their length and panics on short ones. Ours rejects them and reads on.
#[test]
fn regression_ulog_short_subscription_and_parameter() {
    let mut b = ulog_header();
    b.extend(ulog_record(b'P', &[200, b'x'])); // key length past the end
    let mut sub = vec![0u8, 0, 0];
    sub.extend_from_slice(b"tst");
    b.extend(ulog_record(b'A', &sub));
    b.extend(ulog_data(0, 1_000_000, 1.0));
    b.extend(ulog_record(b'A', &[])); // empty subscription
    b.extend(ulog_data(0, 2_000_000, 2.0));
    let d = read_bytes(&b).unwrap();
    assert_eq!(d.stats.decoded["tst[0]"], 2);
    assert_eq!(d.stats.skipped_records(SkipReason::Malformed), 2);
    check_sane("short A/P", &d, b.len());
}

/// px4-ulog keeps a copy of the flattened format per subscription: thousands of
/// subscriptions to a huge format would take gigabytes. Past a field budget they are refused.
#[test]
fn hostile_ulog_subscriptions_are_bounded() {
    let mut b = b"ULog\x01\x12\x35\x01".to_vec();
    b.extend_from_slice(&0u64.to_le_bytes());
    b.extend(ulog_record(b'B', &[0u8; 40]));
    b.extend(ulog_record(b'F', b"big:uint64_t timestamp;float[16000] x"));
    for id in 0..2000u16 {
        let mut sub = vec![0u8];
        sub.extend_from_slice(&id.to_le_bytes());
        sub.extend_from_slice(b"big");
        b.extend(ulog_record(b'A', &sub));
    }
    let d = read_bytes(&b).unwrap();
    let refused = d.stats.skipped_records(SkipReason::Malformed);
    assert!(refused > 1900, "{refused} refused");
    check_sane("many subscriptions", &d, b.len());
}

/// A record whose length field claims up to 64 KiB at the end of the file: a cut tail, no
/// allocation beyond the file.
#[test]
fn hostile_lengths_at_end_of_file() {
    let mut b = ulog_header();
    b.extend_from_slice(&[0xff, 0xff, b'D', 0, 0]);
    let d = read_bytes(&b).unwrap();
    assert!(d.stats.truncated);
    assert_eq!(d.stats.skipped[&SkipReason::Truncated].bytes, 5);

    let mut t = 1_638_462_374_810_912u64.to_be_bytes().to_vec();
    t.extend_from_slice(&[0xfd, 0xff, 0x01, 0, 0, 1, 1, 0, 0, 0]);
    let d = read_bytes(&t).unwrap();
    assert!(d.stats.truncated);
    check_sane("tlog hostile length", &d, t.len());
}

/// A false start that claims a frame past the end of the file must not hide the real
/// records after it.
#[test]
fn tlog_false_start_before_the_last_records() {
    let Some(bytes) = load("ap_copter_tlog_2013", "ap_copter_tlog_2013.tlog") else {
        return;
    };
    // The first 40 records.
    let full = read_bytes(&bytes).unwrap();
    let mut end = 0;
    let mut n = 0;
    while n < 40 {
        let len = bytes[end + 9] as usize + 8 + 8;
        end += len;
        n += 1;
    }
    let head = &bytes[..end];
    let cut = {
        let mut e = 0;
        for _ in 0..30 {
            e += bytes[e + 9] as usize + 16;
        }
        e
    };
    let mut b = head[..cut].to_vec();
    b.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 0, 0xfe, 0xff]); // claims 263 bytes
    b.extend_from_slice(&head[cut..]);
    let d = read_bytes(&b).unwrap();
    let clean = read_bytes(head).unwrap();
    assert_eq!(d.stats.records, clean.stats.records);
    assert_eq!(d.stats.records, 40);
    assert_eq!(d.stats.skipped[&SkipReason::Resync].bytes, 10);
    assert!(!d.stats.truncated);
    assert!(full.stats.records > 40);
}

#[test]
fn empty_and_tiny_inputs() {
    for b in [&b""[..], b"U", b"ULog\x01\x12", &[0xA3], &[0u8; 8]] {
        let e = read_bytes(b).unwrap_err();
        assert!(matches!(e.kind, LogErrorKind::UnknownFormat { .. }), "{e}");
    }
    let d = read_bytes(b"ULog\x01\x12\x35").unwrap();
    assert!(d.stats.truncated && d.imu.is_empty() && d.segments.is_empty());
    let d = read_bytes(&[0xA3, 0x95]).unwrap();
    assert!(d.stats.truncated && d.segments.is_empty());
}
