//! `lapmcap report`: every figure is a valid PNG of the size the report states and a
//! well-formed SVG of the same size; the page opens in headless Chromium, every image in
//! it loads (decoded, its natural size as stated, pixels that are not blank) and the
//! screenshot of the page is not blank either.

use std::path::Path;
use std::process::Command;

use crate::common;

/// Decodes a PNG: (width, height, fraction of pixels that are not near-white).
fn png_stats(path: &Path) -> (u32, u32, f64) {
    let f = std::fs::File::open(path).unwrap();
    let mut r = png::Decoder::new(std::io::BufReader::new(f))
        .read_info()
        .unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let px = &buf[..info.buffer_size()];
    let n = px.len() / ch;
    let ink = px
        .chunks(ch)
        .filter(|p| p[..3.min(ch)].iter().any(|c| *c < 235))
        .count();
    (info.width, info.height, ink as f64 / n as f64)
}

const CHECK: &str = r#"<script>
window.addEventListener('load', () => {
  const out = [];
  for (const img of document.images) {
    let ink = -1;
    if (img.complete && img.naturalWidth > 0) {
      const c = document.createElement('canvas');
      c.width = img.naturalWidth; c.height = img.naturalHeight;
      const g = c.getContext('2d');
      g.drawImage(img, 0, 0);
      const d = g.getImageData(0, 0, c.width, c.height).data;
      let n = 0;
      for (let i = 0; i < d.length; i += 4) if (d[i] < 235 || d[i+1] < 235 || d[i+2] < 235) n++;
      ink = n / (d.length / 4);
    }
    out.push(img.alt + '|' + img.complete + '|' + img.naturalWidth + 'x' + img.naturalHeight + '|' + ink.toFixed(4));
  }
  const pre = document.createElement('pre');
  pre.id = 'image-check';
  pre.textContent = 'IMAGES\n' + out.join('\n') + '\nEND';
  document.body.appendChild(pre);
});
</script></body>"#;

fn chromium(exe: &Path, profile: &Path, args: &[&str]) -> std::process::Output {
    Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .output()
        .expect("run chromium")
}

#[test]
fn report_figures_are_valid_and_load_in_a_browser() {
    let dir = common::tmp("report");
    let out = dir.join("rep");
    let o = Command::new(common::bin())
        .args([
            "report",
            common::repo().join("fixtures/gp.mcap").to_str().unwrap(),
            "--out",
        ])
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let figs = r["figures"].as_array().unwrap();
    let names: Vec<&str> = figs.iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["speed", "gg", "limits", "relaxations", "energy", "track"]
    );
    for f in figs {
        let (w, h) = (
            f["width"].as_u64().unwrap() as u32,
            f["height"].as_u64().unwrap() as u32,
        );
        let (pw, ph, ink) = png_stats(Path::new(f["png"].as_str().unwrap()));
        assert_eq!((pw, ph), (w, h), "{f}");
        // Axes, text and series: a few percent of the pixels at least, never a flood.
        assert!(ink > 0.02 && ink < 0.6, "{}: ink {ink}", names[0]);
        let svg = std::fs::read_to_string(f["svg"].as_str().unwrap()).unwrap();
        assert!(
            svg.contains(&format!(r#"width="{w}" height="{h}""#))
                && svg.trim_end().ends_with("</svg>"),
            "{f}"
        );
    }
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(page.matches("<img src=\"data:image/png;base64,").count(), 6);
    assert!(
        page.contains("<table id=\"segments\">")
            && page.matches("<tr class=\"loss\">").count() == 3
    );
    // Axis titles with units in the SVG text.
    let speed_svg = std::fs::read_to_string(out.join("speed.svg")).unwrap();
    for t in [
        "s [m]",
        "v [km/h]",
        "Δv [km/h]",
        "ΔT [s]",
        "grip-limited (measured)",
        "P1",
        "P3",
    ] {
        assert!(speed_svg.contains(t), "speed.svg lacks {t}");
    }

    let Some(exe) = common::browser("report_figures_are_valid_and_load_in_a_browser") else {
        return;
    };
    let check = out.join("check.html");
    std::fs::write(&check, page.replace("</body>", CHECK)).unwrap();
    let url = |p: &Path| format!("file://{}", p.display());
    let o = chromium(
        &exe,
        &dir.join("profile1"),
        &["--virtual-time-budget=10000", "--dump-dom", &url(&check)],
    );
    let dom = String::from_utf8_lossy(&o.stdout).into_owned();
    let list: Vec<&str> = dom
        .split("IMAGES\n")
        .nth(1)
        .and_then(|x| x.split("\nEND").next())
        .unwrap_or_else(|| {
            panic!(
                "no image check in the DOM: {}",
                String::from_utf8_lossy(&o.stderr)
            )
        })
        .lines()
        .collect();
    assert_eq!(list.len(), 6, "{list:?}");
    for (line, f) in list.iter().zip(figs) {
        let parts: Vec<&str> = line.split('|').collect();
        assert_eq!(parts[1], "true", "{line}");
        assert_eq!(
            parts[2],
            format!("{}x{}", f["width"], f["height"]),
            "{line}"
        );
        let ink: f64 = parts[3].parse().unwrap();
        assert!(ink > 0.02, "blank image in the browser: {line}");
    }
    let shot = dir.join("shot.png");
    let o = chromium(
        &exe,
        &dir.join("profile2"),
        &[
            "--window-size=1300,2400",
            &format!("--screenshot={}", shot.display()),
            &url(&out.join("index.html")),
        ],
    );
    assert!(
        shot.is_file(),
        "no screenshot: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (w, h, ink) = png_stats(&shot);
    assert_eq!((w, h), (1300, 2400));
    assert!(ink > 0.03, "blank screenshot: {ink}");
}

/// The cells of the rows of the table `id` of a page (after its header row).
fn table_rows(page: &str, id: &str) -> Vec<(bool, Vec<String>)> {
    let start = page
        .find(&format!("<table id=\"{id}\">"))
        .unwrap_or_else(|| panic!("no table {id}"));
    let body = &page[start..start + page[start..].find("</table>").unwrap()];
    body.split("<tr")
        .skip(2)
        .map(|row| {
            let fail = row.starts_with(" class=\"fail\"");
            let cells = row
                .split("<td")
                .skip(1)
                .map(|c| {
                    let c = &c[c.find('>').unwrap() + 1..];
                    c[..c.find("</td>").unwrap()].to_string()
                })
                .collect();
            (fail, cells)
        })
        .collect()
}

/// `report --sweep SWEEP.json`: the sweep's two figures inlined and loading in a
/// browser, and the table of its points holding the document's numbers row for row
/// (failed points marked, with their error); with a LAP, the lap's report gets the
/// sweep's section after its own. A file that is not a sweep document is exit 2 naming
/// it and the field, and nothing is written.
#[test]
fn a_sweeps_report_holds_its_figures_and_points() {
    let dir = common::tmp("report-sweep");
    // 0.5 MJ cannot drive a lap of the oval: those two points fail (exit 3).
    let (json, _, code) = crate::energy_sweep::oval_sweep(&dir, "0.5:12.5:3", "-0.5:0:2");
    assert_eq!(code, Some(3));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let out = dir.join("rep");
    let o = Command::new(common::bin())
        .args(["report", "--sweep", json.to_str().unwrap(), "--out"])
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (r["points"].as_u64(), r["failed"].as_u64()),
        (Some(6), Some(2))
    );
    let figs = r["figures"].as_array().unwrap();
    let names: Vec<&str> = figs.iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["sweep_front", "sweep_marginal"]);
    for f in figs {
        let (pw, ph, ink) = png_stats(Path::new(f["png"].as_str().unwrap()));
        assert_eq!(
            (pw as u64, ph as u64),
            (f["width"].as_u64().unwrap(), f["height"].as_u64().unwrap())
        );
        assert!(ink > 0.02 && ink < 0.6, "{f}: ink {ink}");
    }
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(page.matches("<img src=\"data:image/png;base64,").count(), 2);
    let rows = table_rows(&page, "sweep-points");
    let points = doc["points"].as_array().unwrap();
    assert_eq!(rows.len(), points.len());
    let cell = |v: &serde_json::Value, prec: usize| {
        v.as_f64()
            .map_or("–".to_string(), |x| format!("{x:.prec$}"))
    };
    for ((fail, cells), p) in rows.iter().zip(points) {
        assert_eq!(*fail, p["lap_time_s"].is_null(), "{cells:?}");
        assert_eq!(cells[0], cell(&p["fuel_mj"], 3));
        assert_eq!(cells[1], cell(&p["battery_delta_mj"], 3));
        assert_eq!(cells[4], cell(&p["lap_time_s"], 4));
        assert_eq!(cells[5], cell(&p["dT_dfuel_s_per_mj"], 5));
        assert_eq!(cells[6], cell(&p["dT_dbattery_s_per_mj"], 5));
        assert_eq!(cells[7], p["status"].as_str().unwrap());
        if *fail {
            assert!(cells[10].contains("infeasible"), "{cells:?}");
        }
    }
    // The fastest point is named above the figures.
    let best = points
        .iter()
        .filter_map(|p| p["lap_time_s"].as_f64())
        .fold(f64::INFINITY, f64::min);
    assert!(page.contains(&format!("Fastest point: {best:.4} s")));

    if let Some(exe) = common::browser("a_sweeps_report_holds_its_figures_and_points") {
        let check = out.join("check.html");
        std::fs::write(&check, page.replace("</body>", CHECK)).unwrap();
        let o = chromium(
            &exe,
            &dir.join("profile"),
            &[
                "--virtual-time-budget=10000",
                "--dump-dom",
                &format!("file://{}", check.display()),
            ],
        );
        let dom = String::from_utf8_lossy(&o.stdout).into_owned();
        let list: Vec<&str> = dom
            .split("IMAGES\n")
            .nth(1)
            .and_then(|x| x.split("\nEND").next())
            .expect("image check in the DOM")
            .lines()
            .collect();
        assert_eq!(list.len(), 2, "{list:?}");
        for (line, f) in list.iter().zip(figs) {
            let parts: Vec<&str> = line.split('|').collect();
            assert_eq!(parts[1], "true", "{line}");
            assert_eq!(parts[2], format!("{}x{}", f["width"], f["height"]));
            assert!(parts[3].parse::<f64>().unwrap() > 0.02, "blank: {line}");
        }
    }

    // With a LAP: the lap's figures, then the sweep's; both tables.
    let both = dir.join("both");
    let o = Command::new(common::bin())
        .args(["report"])
        .arg(common::repo().join("fixtures/oval.mcap"))
        .args(["--sweep", json.to_str().unwrap(), "--out"])
        .arg(&both)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["sweep"], json.to_str().unwrap());
    let names: Vec<&str> = r["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(names[..2], ["speed", "gg"]);
    assert_eq!(names[names.len() - 2..], ["sweep_front", "sweep_marginal"]);
    let page = std::fs::read_to_string(both.join("index.html")).unwrap();
    assert!(page.find("<table id=\"segments\">") < page.find("<table id=\"sweep-points\">"));
    assert_eq!(table_rows(&page, "sweep-points").len(), 6);
    assert!(page.trim_end().ends_with("</body></html>"));

    // Not a sweep document: exit 2 naming the file and the field; nothing written.
    let bad = dir.join("bad.json");
    for (text, field) in [
        ("{\"schema_version\": \"2.0.0\"}", "schema_version"),
        ("{\"lap_time_s\": 1}", "schema_version"),
        ("not json", "not JSON"),
    ] {
        std::fs::write(&bad, text).unwrap();
        let none = dir.join("none");
        let o = Command::new(common::bin())
            .args(["report", "--sweep", bad.to_str().unwrap(), "--out"])
            .arg(&none)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(
            err.contains("bad.json") && err.contains(field),
            "{text}: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!none.join("index.html").exists());
    }
    let mut cut: serde_json::Value = doc.clone();
    cut["points"].as_array_mut().unwrap().pop();
    std::fs::write(&bad, cut.to_string()).unwrap();
    let o = Command::new(common::bin())
        .args(["report", "--sweep", bad.to_str().unwrap(), "--out"])
        .arg(dir.join("none"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("points: 5 points for axes of 6"));
    // Neither a LAP nor --sweep: a usage error.
    let o = Command::new(common::bin())
        .args(["report", "--out"])
        .arg(dir.join("none"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// The text of the element with `id` (its first tag's content up to the next `</`).
fn element_text<'a>(page: &'a str, id: &str) -> &'a str {
    let at = page
        .find(&format!("id=\"{id}\""))
        .unwrap_or_else(|| panic!("no element {id}"));
    let rest = &page[at..];
    let start = rest.find('>').unwrap() + 1;
    &rest[start..start + rest[start..].find("</").unwrap()]
}

/// `report --plan PLAN.json`: the plan's figure inlined and loading in a browser, the
/// table of its laps holding the document's numbers lap for lap, the race time, the equal
/// split, the gain and the monolithic check, the fuel-mass sensitivity with the tyre-load
/// note, and the convergence with a row per outer iteration; with a LAP (and a sweep),
/// the lap's report gets the plan's section after its own. A file that is not a plan
/// document is exit 2 naming it and the field, and nothing is written.
#[test]
fn a_plans_report_holds_its_race_laps_and_convergence() {
    let dir = common::tmp("report-plan");
    let (json, _, code) = crate::energy_plan::oval_plan(&dir);
    assert_eq!(code, Some(0));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let out = dir.join("rep");
    let o = Command::new(common::bin())
        .args(["report", "--plan", json.to_str().unwrap(), "-o"])
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["laps"].as_u64(), Some(3));
    assert_eq!(r["race_time_s"], doc["race_time_s"]);
    let figs = r["figures"].as_array().unwrap();
    let names: Vec<&str> = figs.iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["plan_laps"]);
    let (pw, ph, ink) = png_stats(Path::new(figs[0]["png"].as_str().unwrap()));
    assert_eq!((pw, ph), (1500, 900));
    assert!(ink > 0.02 && ink < 0.6, "ink {ink}");
    let svg = std::fs::read_to_string(out.join("plan_laps.svg"))
        .unwrap()
        .replace("&apos;", "'");
    for t in [
        "Fuel energy target per lap",
        "Battery state of charge against its bounds",
        "the car's bounds",
        "finish floor",
        "one SOCP (monolithic)",
        "race (mass-adjusted)",
        "the lap's dual dT/dE_f",
    ] {
        assert!(svg.contains(t), "plan_laps.svg lacks {t}");
    }
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(page.matches("<img src=\"data:image/png;base64,").count(), 1);
    let f = |v: &serde_json::Value, prec: usize| format!("{:.prec$}", v.as_f64().unwrap());

    // The race: its time, the equal split and the gain, the monolithic check.
    let race = table_rows(&page, "plan-race");
    let value = |what: &str| -> &str {
        &race
            .iter()
            .find(|(_, c)| c[0].starts_with(what))
            .unwrap_or_else(|| panic!("no row {what}: {race:?}"))
            .1[1]
    };
    assert_eq!(value("race time of the plan"), f(&doc["race_time_s"], 4));
    assert_eq!(
        value("race time of the equal split"),
        f(&doc["equal_split_race_time_s"], 4)
    );
    assert_eq!(
        value("gain of the plan"),
        f(&doc["gain_over_equal_split_s"], 4)
    );
    assert!(doc["gain_over_equal_split_s"].as_f64().unwrap() > 0.0);
    assert_eq!(
        value("race time as one SOCP"),
        f(&doc["monolithic_race_time_s"], 4)
    );
    assert_eq!(
        value("plan − monolithic [s]"),
        format!(
            "{:.3e}",
            doc["monolithic"]["difference_s"].as_f64().unwrap()
        )
    );

    // Every lap, every per-lap key of the document.
    let rows = table_rows(&page, "plan-laps");
    let laps = doc["laps"].as_array().unwrap();
    assert_eq!(rows.len(), laps.len());
    for ((_, c), l) in rows.iter().zip(laps) {
        assert_eq!(c.len(), 24, "{c:?}");
        assert_eq!(c[0], l["lap"].to_string());
        for (i, key, prec) in [
            (1, "fuel_mj", 3),
            (2, "fuel_used_mj", 3),
            (3, "battery_start_mj", 3),
            (4, "battery_delta_mj", 3),
            (5, "battery_end_mj", 3),
            (6, "mass_kg", 2),
            (8, "kappa", 4),
            (9, "lap_time_s", 4),
            (10, "dT_dfuel_s_per_mj", 5),
            (11, "dT_dbattery_s_per_mj", 5),
            (14, "fuel_value_s_per_mj", 5),
            (15, "battery_value_s_per_mj", 5),
            (16, "deploy_mj", 3),
            (19, "battery_high_mj", 3),
        ] {
            assert_eq!(c[i], f(&l[key], prec), "lap {} {key}", l["lap"]);
        }
        assert_eq!(c[21], l["status"].as_str().unwrap());
    }
    // The plan moves energy: the laps' fuel targets differ from the equal share.
    let share = doc["fuel_total_mj"].as_f64().unwrap() / 3.0;
    assert!(laps
        .iter()
        .any(|l| (l["fuel_mj"].as_f64().unwrap() - share).abs() > 0.01));

    // The fuel-mass sensitivity, the tyre-load note and the convergence.
    let mass = element_text(&page, "plan-fuel-mass");
    assert!(
        mass.starts_with(&format!(
            "{} s per kg per lap",
            f(&doc["fuel_mass_s_per_kg_lap"], 5)
        )),
        "{mass}"
    );
    assert!(element_text(&page, "plan-tyre-load").contains("tyre load"));
    let conv = element_text(&page, "plan-convergence");
    let iterations = doc["iterations"].as_array().unwrap();
    assert!(
        conv.starts_with(&format!(
            "Converged after {} outer iterations",
            iterations.len()
        )),
        "{conv}"
    );
    assert!(
        conv.contains(&format!("{} lap solves", doc["lap_solves"])),
        "{conv}"
    );
    let its = table_rows(&page, "plan-iterations");
    assert_eq!(its.len(), iterations.len());
    assert!(!its.is_empty());
    assert_eq!(its[0].1[3], f(&iterations[0]["predicted_s"], 4));
    assert_eq!(its[0].1[0], iterations[0]["stage"].as_str().expect("stage"));

    if let Some(exe) = common::browser("a_plans_report_holds_its_race_laps_and_convergence") {
        let check = out.join("check.html");
        std::fs::write(&check, page.replace("</body>", CHECK)).unwrap();
        let o = chromium(
            &exe,
            &dir.join("profile"),
            &[
                "--virtual-time-budget=10000",
                "--dump-dom",
                &format!("file://{}", check.display()),
            ],
        );
        let dom = String::from_utf8_lossy(&o.stdout).into_owned();
        let list: Vec<&str> = dom
            .split("IMAGES\n")
            .nth(1)
            .and_then(|x| x.split("\nEND").next())
            .expect("image check in the DOM")
            .lines()
            .collect();
        assert_eq!(list.len(), 1, "{list:?}");
        let parts: Vec<&str> = list[0].split('|').collect();
        assert_eq!(parts[1], "true", "{list:?}");
        assert_eq!(parts[2], "1500x900");
        assert!(parts[3].parse::<f64>().unwrap() > 0.02, "blank: {list:?}");
    }

    // With a LAP and a sweep: the lap's figures, the sweep's, then the plan's.
    let (sweep, _, _) = crate::energy_sweep::oval_sweep(&dir, "4:12:3", "0");
    let all = dir.join("all");
    let o = Command::new(common::bin())
        .args(["report"])
        .arg(common::repo().join("fixtures/oval.mcap"))
        .args(["--sweep", sweep.to_str().unwrap()])
        .args(["--plan", json.to_str().unwrap(), "--out"])
        .arg(&all)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["plan"], json.to_str().unwrap());
    let names: Vec<&str> = r["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(names[..2], ["speed", "gg"]);
    assert_eq!(
        names[names.len() - 3..],
        ["sweep_front", "sweep_marginal", "plan_laps"]
    );
    let page = std::fs::read_to_string(all.join("index.html")).unwrap();
    let at = |t: &str| page.find(t).unwrap_or_else(|| panic!("no {t}"));
    assert!(at("<table id=\"segments\">") < at("<table id=\"sweep-points\">"));
    assert!(at("<table id=\"sweep-points\">") < at("<table id=\"plan-laps\">"));
    assert_eq!(table_rows(&page, "plan-laps").len(), 3);
    assert!(page.trim_end().ends_with("</body></html>"));

    // Not a plan document (a sweep's among them): exit 2 naming the file and the field;
    // nothing written.
    let bad = dir.join("bad.json");
    let mut wrong = doc.clone();
    wrong["laps"][1]["fuel_mj"] = "lots".into();
    let mut short = doc.clone();
    short["laps"].as_array_mut().unwrap().pop();
    for (text, field) in [
        (
            "{\"schema_version\": \"2.0.0\"}".to_string(),
            "schema_version",
        ),
        ("{\"race_time_s\": 1}".to_string(), "schema_version"),
        ("not json".to_string(), "not JSON"),
        (std::fs::read_to_string(&sweep).unwrap(), "race_laps"),
        (wrong.to_string(), "laps[1].fuel_mj"),
        (short.to_string(), "laps: 2 laps for race_laps = 3"),
    ] {
        std::fs::write(&bad, &text).unwrap();
        let none = dir.join("none");
        let o = Command::new(common::bin())
            .args(["report", "--plan", bad.to_str().unwrap(), "--out"])
            .arg(&none)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{field}: {err}");
        assert!(
            err.contains("bad.json") && err.contains(field),
            "{field}: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!none.exists(), "{field}: wrote {}", none.display());
    }
}
