//! Logger CSV exports into MCAP (issue 11, library half): AiM, MoTeC i2 and RaceCapture
//! CSV built by `logger_util/` from the published layouts (generated here, no third-party
//! data, no licence terms): the logger's beacon markers and a GPS line crossing give the
//! header's segment times, sparse rows stay at their declared rates, malformed exports
//! are refused naming the row and column, and a large export converts in bounded memory.

use crate::common;
use crate::logger_util;

use crate::logger_util::{refusal, series};
use lapmcap::ingest::Signal;
use lapmcap::logger::{self, ConvertOptions, LapSource, LogFormat};

#[test]
fn aim_csv_beacon_markers_and_gps_give_the_segment_times() {
    let dir = common::tmp("logger-aim");
    let (rows, truth) = logger_util::drive(-300.0, 150.0, 20.0);
    assert!(truth.len() >= 4, "{truth:?}");
    let p = dir.join("aim.csv");
    std::fs::write(&p, logger_util::aim_csv(&rows, &truth, true)).unwrap();
    assert_eq!(logger::detect(&p), Some(LogFormat::AimCsv));
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    assert_eq!(r.topics, vec![("/aim/20hz".to_string(), 20.0)]);
    assert!(r.xy);
    assert_eq!(
        r.crossings.len(),
        truth.len(),
        "the last marker is the session end: {:?}",
        r.notes
    );
    for (k, c) in r.crossings.iter().enumerate() {
        assert_eq!(c.source, LapSource::Beacon);
        assert!((c.t_s - truth[k]).abs() < 1e-3);
        let seg = c.logged_lap_time_s.unwrap();
        let prev = if k == 0 { 0.0 } else { r.crossings[k - 1].t_s };
        assert!((c.t_s - prev - seg).abs() < 0.05, "segment {k}: {seg}");
    }
    // The same export without the markers, timed by GPS at the line.
    let p2 = dir.join("aim-gps.csv");
    std::fs::write(&p2, logger_util::aim_csv(&rows, &truth, false)).unwrap();
    let opts = ConvertOptions {
        finish_line: Some(logger::GeoPoint {
            lat_deg: logger_util::LAT0,
            lon_deg: logger_util::LON0,
        }),
        ..ConvertOptions::default()
    };
    let (_, g) = logger::convert_to_bytes_with_report(&p2, &opts).unwrap();
    assert_eq!(g.crossings.len(), truth.len(), "{:?}", g.notes);
    for (c, b) in g.crossings.iter().zip(&r.crossings) {
        assert_eq!(c.source, LapSource::Gps);
        assert!(
            (c.t_s - b.t_s).abs() < 0.05,
            "gps {} vs beacon {}",
            c.t_s,
            b.t_s
        );
    }
    for k in 1..g.crossings.len() {
        let lap = g.crossings[k].t_s - g.crossings[k - 1].t_s;
        let seg = r.crossings[k].logged_lap_time_s.unwrap();
        assert!(
            (lap - seg).abs() < 0.05,
            "gps lap {k}: {lap} vs segment time {seg}"
        );
    }
    // Without markers and without a line there is no timing: no /logger/laps at all, and
    // the built-in map still reads the file.
    let (none, n) = logger::convert_to_bytes_with_report(&p2, &ConvertOptions::default()).unwrap();
    assert!(n.crossings.is_empty());
    let bm = logger::builtin_map(&p2, &none).unwrap().unwrap();
    assert!(bm.missing.iter().any(|m| m.0 == Signal::Lap));
    let tel =
        lapmcap::ingest::read_telemetry_bytes(&p2, &none, bm.require(&p2).unwrap(), &|_, _| {})
            .unwrap();
    assert_eq!(tel.t.len(), rows.len());
    assert!(series(&none, "/logger/laps", "lap").is_empty());
    // Built-in map: AiM names and units; x/y from the projection closes the lap.
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    let ch = |s: Signal| {
        bm.fed_by
            .iter()
            .find(|f| f.signal == s)
            .map(|f| f.channel.clone())
    };
    assert_eq!(ch(Signal::Speed).as_deref(), Some("GPS Speed"));
    assert_eq!(ch(Signal::AccelLat).as_deref(), Some("LateralAcc"));
    assert_eq!(ch(Signal::AccelLong).as_deref(), Some("InlineAcc"));
    assert_eq!(ch(Signal::Throttle).as_deref(), Some("Throttle-pct"));
    assert_eq!(ch(Signal::Brake).as_deref(), Some("BRK"));
    assert_eq!(ch(Signal::YawRate).as_deref(), Some("YawRate"));
    // This generated export is left-positive, against AiM's convention: the data
    // decides, and the note says the convention does not hold here (it once said
    // "flipped" beside "as logged").
    let lat = bm
        .fed_by
        .iter()
        .find(|f| f.signal == Signal::AccelLat)
        .unwrap();
    assert!(lat.scale > 0.0, "{lat:?}");
    assert!(
        lat.note.contains("but not on this file") && lat.note.ends_with("as logged"),
        "{}",
        lat.note
    );
    let x = series(&bytes, "/logger/xy", "x_m");
    let y = series(&bytes, "/logger/xy", "y_m");
    assert_eq!((x[0].1, y[0].1), (0.0, 0.0), "the origin is the first fix");
    let span = |v: &[(u64, f64)]| {
        v.iter().map(|p| p.1).fold(f64::MIN, f64::max)
            - v.iter().map(|p| p.1).fold(f64::MAX, f64::min)
    };
    let (xspan, ymax) = (span(&x), span(&y));
    assert!(
        (xspan - (400.0 + 2.0 * logger_util::R)).abs() < 0.05,
        "{xspan}"
    );
    assert!((ymax - 2.0 * logger_util::R).abs() < 0.05, "{ymax}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn motec_csv_export_keeps_header_pairs_and_beacon_markers() {
    let dir = common::tmp("logger-motec-csv");
    let (rows, truth) = logger_util::drive(-100.0, 120.0, 20.0);
    let p = dir.join("motec.csv");
    std::fs::write(&p, logger_util::motec_csv(&rows, &truth)).unwrap();
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    assert_eq!(r.format, LogFormat::MotecCsv);
    assert_eq!(r.crossings.len(), truth.len());
    assert!(r
        .crossings
        .iter()
        .zip(&truth)
        .all(|(c, t)| (c.t_s - t).abs() < 1e-3));
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let md = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "logger.header")
        .map(|m| mcap::read::metadata(&bytes, m).unwrap().metadata)
        .unwrap();
    assert_eq!(md["venue"], "Stadium");
    assert_eq!(md["workbook"], "Default");
    assert_eq!(md["session"], "2");
    assert_eq!(md["log_date"], "23/11/2005");
    let v = series(&bytes, "/motec/20hz", "Ground_Speed");
    assert_eq!(v.len(), rows.len());
    assert_eq!(
        v[7].1,
        format!("{:.1}", rows[7].v * 3.6).parse::<f64>().unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn racecapture_sparse_rows_group_by_declared_rate() {
    let dir = common::tmp("logger-rc");
    let (rows, truth) = logger_util::drive(-200.0, 100.0, 50.0);
    let p = dir.join("rc.log.csv");
    std::fs::write(&p, logger_util::racecapture_csv(&rows, &truth)).unwrap();
    assert_eq!(logger::detect(&p), Some(LogFormat::RaceCapture));
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    let n = rows.len() as u64;
    let topics: Vec<&str> = r.topics.iter().map(|t| t.0.as_str()).collect();
    assert_eq!(
        topics,
        vec!["/racecapture/50hz", "/racecapture/10hz", "/racecapture/1hz"]
    );
    let count = |name: &str| r.channels.iter().find(|c| c.name == name).unwrap().samples;
    assert_eq!(count("AccelX"), n);
    assert_eq!(count("Speed"), n.div_ceil(5));
    assert_eq!(count("Battery"), n.div_ceil(50));
    assert!(r.xy);
    // Dated by the first UTC fix (1 557 000 001 000 ms at Interval 1000 ms).
    let v = series(&bytes, "/racecapture/10hz", "Speed");
    assert_eq!(v[0].0, 1_557_000_001_000_000_000);
    assert_eq!(
        v[3].1,
        format!("{:.2}", rows[15].v / 0.44704)
            .parse::<f64>()
            .unwrap()
    );
    assert_eq!(v[3].0 - v[0].0, 300_000_000);
    // LapCount changes give the crossings to its 10 Hz rate.
    assert_eq!(r.crossings.len(), truth.len());
    for (c, t) in r.crossings.iter().zip(&truth) {
        assert_eq!(c.source, LapSource::LapCount);
        assert!(c.t_s >= *t && c.t_s - t <= 0.1 + 1e-9, "{} vs {t}", c.t_s);
    }
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    let speed = bm
        .fed_by
        .iter()
        .find(|f| f.signal == Signal::Speed)
        .unwrap();
    assert_eq!((speed.channel.as_str(), speed.scale), ("Speed", 0.44704));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_accelerometer_calibrated_against_a_mislabelled_speed_is_repaired_with_it() {
    // The speed column is labelled mph but holds km/h (1.609 × too fast as read): the
    // built-in map finds AccelX's gain against dv/dt of that speed (0.62, "divided out"),
    // and ingest then scales the speed to the GPS path. The accelerometer, right in g,
    // must come out right in m/s², not 1.609 × too large.
    let dir = common::tmp("logger-rc-kmh-as-mph");
    // Long enough for ten 20 s windows of the speed against the path.
    let (rows, truth) = logger_util::drive(-200.0, 260.0, 50.0);
    let text = logger_util::racecapture_csv(&rows, &truth);
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        let mut cells: Vec<String> = line.split(',').map(String::from).collect();
        // Column 5 is Speed: rewrite its mph values as km/h, the label kept.
        if i > 0 && !cells[4].is_empty() {
            let mph: f64 = cells[4].parse().unwrap();
            cells[4] = format!("{:.2}", mph * 0.44704 * 3.6);
        }
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    let p = dir.join("kmh-as-mph.log");
    std::fs::write(&p, out).unwrap();
    let (bytes, _) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    let along = bm
        .map
        .signals
        .get(&Signal::AccelLong)
        .expect("AccelX as accel_long");
    assert!(along.speed_referenced, "{:?}", bm.fed_by);
    let tel =
        lapmcap::ingest::read_telemetry_bytes(&p, &bytes, bm.require(&p).unwrap(), &|_, _| {})
            .unwrap();
    let repair = tel
        .repairs
        .iter()
        .find(|r| r.starts_with("speed repaired"))
        .unwrap_or_else(|| panic!("{:?}", tel.repairs));
    assert!(
        repair.ends_with(
            "accel_long, whose gain was found against the speed as logged, scaled with it"
        ),
        "{repair}"
    );
    // The speed and the acceleration against the drive's truth, at the same times.
    let (v, a) = (tel.req(Signal::Speed), tel.req(Signal::AccelLong));
    let (mut sv, mut sa, mut n) = (0.0, 0.0, 0);
    for (i, &t) in tel.t.iter().enumerate() {
        let Some(r) = rows
            .iter()
            .find(|r| (r.t - 1.0 - t).abs() < 1e-6 || (r.t - t).abs() < 1e-6)
        else {
            continue;
        };
        if r.v > 15.0 && r.a_long_g.abs() > 0.05 {
            sv += v[i] / r.v;
            sa += a[i] / (r.a_long_g * 9.80665);
            n += 1;
        }
    }
    assert!(n > 100, "{n}");
    let (kv, ka) = (sv / n as f64, sa / n as f64);
    assert!((kv - 1.0).abs() < 0.01, "speed {kv}");
    assert!((ka - 1.0).abs() < 0.05, "accel_long {ka} of its truth");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_early_racecapture_log_is_timed_by_its_gps_time_of_day() {
    let dir = common::tmp("logger-rc-early");
    let (rows, truth) = logger_util::drive(-200.0, 100.0, 30.0);
    let p = dir.join("early.log");
    // The row timer runs 0.3 % slow: 29.91 rows per GPS second, as on a real log.
    let clock = 1.003;
    std::fs::write(&p, logger_util::racecapture_early_csv(&rows, &truth, clock)).unwrap();
    assert_eq!(logger::detect(&p), Some(LogFormat::RaceCapture));
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    assert!(
        r.notes
            .iter()
            .any(|n| n.starts_with("repaired: rows timed by the GPS time of the day in 'Time'")),
        "{:?}",
        r.notes
    );
    let n = rows.len() as u64;
    let count = |name: &str| r.channels.iter().find(|c| c.name == name).unwrap().samples;
    assert_eq!(count("AccelX"), n);
    assert_eq!(count("Speed"), n.div_ceil(3));
    // Every row within 2 ms of its true time: the fixes' lateness and the stale ones
    // are averaged out by the local line, and the rows follow the GPS clock, not the
    // declared rate.
    let v = series(&bytes, "/racecapture/30hz", "AccelX");
    assert_eq!(v.len(), rows.len());
    let worst = v
        .iter()
        .zip(&rows)
        .map(|((t_ns, _), row)| ((t_ns - v[0].0) as f64 * 1e-9 - clock * (row.t - rows[0].t)).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.002, "worst row-time error {worst} s");
    // The crossings to the lap counter's 10 Hz.
    assert_eq!(r.crossings.len(), truth.len());
    for (c, t) in r.crossings.iter().zip(&truth) {
        let t = clock * (t - rows[0].t);
        assert!(
            c.t_s >= t - 0.002 && c.t_s - t <= 0.1 + 0.002,
            "{} vs {t}",
            c.t_s
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn malformed_exports_name_the_row_and_column() {
    let dir = common::tmp("logger-malformed");
    let (rows, truth) = logger_util::drive(-100.0, 20.0, 20.0);
    let good = logger_util::aim_csv(&rows, &truth, true);
    let lines: Vec<String> = good.lines().map(String::from).collect();
    let names = lines
        .iter()
        .position(|l| l.starts_with("\"Time\",\"GPS Speed\""))
        .unwrap();
    let data = names + 3; // names, units, blank
    let join = |l: &[String]| l.join("\n") + "\n";

    let mut ragged = lines.clone();
    let cut = ragged[data + 5].rfind(',').unwrap();
    ragged[data + 5].truncate(cut);
    let (field, msg) = refusal(&dir, "ragged.csv", &join(&ragged));
    assert_eq!(field, format!("row {}", data + 6), "{msg}");
    assert!(
        msg.contains("9 cells") && msg.contains("10 columns"),
        "{msg}"
    );

    let mut no_units = lines.clone();
    no_units.remove(names + 1);
    let (field, msg) = refusal(&dir, "no-units.csv", &join(&no_units));
    assert!(
        field.starts_with("row ") && msg.contains("missing units row"),
        "{field}: {msg}"
    );

    let mut text_cell = lines.clone();
    let mut cells: Vec<String> = text_cell[data + 7].split(',').map(String::from).collect();
    cells[3] = "\"n/a\"".into();
    text_cell[data + 7] = cells.join(",");
    let (field, msg) = refusal(&dir, "text.csv", &join(&text_cell));
    assert_eq!(
        field,
        format!("row {}, column 4 ('GPS Longitude')", data + 8)
    );
    assert_eq!(msg, "'n/a' is not a number");

    let mut short_units = lines.clone();
    let cut = short_units[names + 1].rfind(',').unwrap();
    short_units[names + 1].truncate(cut);
    let (field, msg) = refusal(&dir, "short-units.csv", &join(&short_units));
    assert_eq!(field, format!("row {}", names + 2), "{msg}");

    // A CSV of no known dialect: one line saying what it is not, quoting its first line.
    let plain = dir.join("plain.csv");
    std::fs::write(&plain, "time,speed\n0,1\n").unwrap();
    let msg = logger::convert_to_bytes(&plain, &ConvertOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        !msg.contains('\n')
            && msg.contains("nor a logger export lapmcap knows")
            && msg.contains(
                "AiM, MoTeC, RaceCapture, RaceChrono, TrackAddict, Harry's LapTimer, RaceBox CSV"
            )
            && msg.ends_with("first line: \"time,speed\""),
        "{msg}"
    );

    let rc = "\"Interval\"|\"ms\"|0|0|10,\"Speed\"|\"mph\"|0|150|10\n0,10\n100,11\n200,x\n";
    let (field, msg) = refusal(&dir, "rc.csv", rc);
    assert_eq!(
        (field.as_str(), msg.as_str()),
        ("row 4, column 2 ('Speed')", "'x' is not a number")
    );
    let (field, _) = refusal(
        &dir,
        "rc-ragged.csv",
        "\"Interval\"|\"ms\"|0|0|10,\"Speed\"|\"mph\"|0|150|10\n0,10\n100\n",
    );
    assert_eq!(field, "row 3");
    let _ = std::fs::remove_dir_all(&dir);
}
