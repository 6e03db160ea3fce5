//! Bounded fuzzing of the log readers on stable (proptest), the CI counterpart of the
//! cargo-fuzz targets `tlog`, `ulog` and `dataflash` (fuzz/, docs/FUZZING.md): random bytes
//! behind each format's magic, and mutations (flips, inserted and deleted runs, cuts) of the
//! first records of the real logs. Nothing may panic, and the byte account must close.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::logs_dir;
use navfuse_logs::read_bytes;
use proptest::prelude::*;
use std::sync::OnceLock;

const ULOG_MAGIC: &[u8] = b"ULog\x01\x12\x35";
const DATAFLASH_HEAD: &[u8] = &[0xA3, 0x95];
/// A tlog stamp (2021-03-04, big-endian microseconds) and the start of a MAVLink 2 frame.
const TLOG_HEAD: &[u8] = &[0x00, 0x05, 0xbc, 0xb5, 0x3f, 0xd4, 0x15, 0x20, 0xfd];

/// Heads of one log per format (and both MAVLink versions): definitions and first records.
fn real_heads() -> &'static [Vec<u8>] {
    static HEADS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    HEADS.get_or_init(|| {
        let Some(dir) = logs_dir() else {
            return Vec::new();
        };
        [
            ("px4_fmuv5_roboto", "px4_fmuv5_roboto.ulg", 24_576),
            ("ap_copter_cuavv5_b", "ap_copter_cuavv5_b.bin", 16_384),
            ("ap_copter_tlog_2013", "ap_copter_tlog_2013.tlog", 8_192),
            ("ap_copter_tlog_bruno", "ap_copter_tlog_bruno.tlog", 8_192),
        ]
        .iter()
        .filter_map(|(d, f, n)| {
            let b = std::fs::read(dir.join(d).join(f)).ok()?;
            Some(b[..b.len().min(*n)].to_vec())
        })
        .collect()
    })
}

fn check(bytes: &[u8]) {
    if let Ok(d) = read_bytes(bytes) {
        let s = &d.stats;
        assert_eq!(s.bytes_total, bytes.len() as u64);
        assert_eq!(s.bytes_in_records + s.bytes_skipped(), s.bytes_total);
        assert!(d
            .imu
            .iter()
            .all(|i| i.samples.iter().all(|x| x.is_finite())));
        assert!(d.gnss.iter().all(|g| g.is_finite()));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn random_bytes_behind_each_magic_never_panic(
        which in 0usize..3,
        body in proptest::collection::vec(any::<u8>(), 0..4096),
    ) {
        let head = [ULOG_MAGIC, DATAFLASH_HEAD, TLOG_HEAD][which];
        check(&[head, &body].concat());
    }

    #[test]
    fn mutated_real_logs_never_panic(
        which in any::<usize>(),
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..24),
        runs in proptest::collection::vec((any::<usize>(), proptest::collection::vec(any::<u8>(), 1..64)), 0..3),
        delete in proptest::option::of((any::<usize>(), 1usize..512)),
        cut in any::<usize>(),
    ) {
        let heads = real_heads();
        if heads.is_empty() {
            return Ok(());
        }
        let mut b = heads[which % heads.len()].clone();
        for &(i, v) in &flips {
            let n = b.len();
            b[i % n] = v;
        }
        for (i, run) in &runs {
            let at = i % (b.len() + 1);
            b.splice(at..at, run.iter().copied());
        }
        if let Some((i, n)) = delete {
            let at = i % (b.len() + 1);
            let end = (at + n).min(b.len());
            b.drain(at..end);
        }
        b.truncate(cut % (b.len() + 1));
        check(&b);
    }
}

/// The seeds are real records: unmutated, every head decodes into records.
#[test]
fn real_heads_decode() {
    for h in real_heads() {
        let d = read_bytes(h).expect("a real log head");
        assert!(
            d.stats.bytes_in_records > h.len() as u64 / 2,
            "{:?}",
            d.stats
        );
    }
}
