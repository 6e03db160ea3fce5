//! ROS recordings: the real ROS 1 bag in ../shared/data, and bags written here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::PathBuf;

fn husky() -> Option<PathBuf> {
    let dir = common::logs_dir()?;
    Some(dir.join("../real/ros1_husky/test1.bag"))
}

#[test]
fn husky_bag_reads_every_topic_it_uses() {
    let Some(p) = husky() else { return };
    let d = navfuse_logs::read_log(&p).unwrap();
    let ros = d.ros.as_ref().unwrap();
    for t in &ros.topics {
        println!("{} {} {} {:?}", t.topic, t.type_name, t.messages, t.used_as);
    }
    println!("{:?}", ros.notes);
    println!(
        "imu {} gnss {} odo {} segs {}",
        d.imu[0].samples.len(),
        d.gnss.len(),
        d.odo.len(),
        d.segments.len()
    );
    println!("{:?}", d.stats.skipped);
    let s = &d.imu[0].samples[100];
    println!(
        "{:?} {:?} rate {}",
        s.f_b(),
        s.omega_ib_b(),
        d.imu[0].nominal_rate_hz
    );
    println!("{:?}", d.gnss[10]);
    println!("{:?}", d.odo[100]);
}

#[test]
fn husky_explore() {
    let Some(p) = husky() else { return };
    let d = navfuse_logs::read_log(&p).unwrap();
    for s in &d.segments {
        println!(
            "{} {:.3} {:.3} imu {:?} gnss {:?} odo {:?}",
            s.index, s.t_start_s, s.t_end_s, s.imu, s.gnss, s.odo
        );
    }
    let i = &d.imu[0].samples;
    println!("imu {:.3}..{:.3}", i[0].t_s, i[i.len() - 1].t_s);
    println!(
        "gnss {:.3}..{:.3}",
        d.gnss[0].t_s,
        d.gnss[d.gnss.len() - 1].t_s
    );
    println!("odo {:.3}..{:.3}", d.odo[0].t_s, d.odo[d.odo.len() - 1].t_s);
}

#[test]
fn husky_fixes() {
    let Some(p) = husky() else { return };
    let d = navfuse_logs::read_log(&p).unwrap();
    let g0 = d.gnss[0];
    let r = 6.378e6;
    for g in d.gnss.iter().step_by(5) {
        let t = g.t_s - 1432235497.0;
        if t > 60.0 {
            break;
        }
        let odo = d
            .odo
            .iter()
            .find(|o| o.t_s >= g.t_s)
            .map(|o| o.speed_mps)
            .unwrap_or(0.0);
        println!(
            "{:.1} N {:.2} E {:.2} h {:.2} odo {:.2}",
            t,
            (g.lat_rad - g0.lat_rad) * r,
            (g.lon_rad - g0.lon_rad) * r * g0.lat_rad.cos(),
            g.height_m,
            odo
        );
    }
}
