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
