//! `animation.html` in a real browser: headless Chromium (Debian `chromium`) loads a run's page
//! without a console error, opens it at a given time (`#t=…`), and draws the robot there with the
//! run's own geometry: the stick figure's extents in the screenshot are the frame's extents at
//! the page's scale (220 px/m).
//!
//! Needs a Chromium (`chromium` on PATH, or `CHROMIUM=/path/to/it`); ignored by the plain test
//! suite, which a fresh machine runs without one, and run by CI after it installs the package
//! (`cargo test --release -p host-sim --test animation_browser -- --ignored`).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The page's drawing scale (px per m) and the dots' radius (px): the figure's extent in pixels
/// is the points' extent times the scale plus a dot on each side.
const SCALE_PX_PER_M: f64 = 220.0;
const DOT_PX: f64 = 3.0;

fn chromium() -> PathBuf {
    std::env::var_os("CHROMIUM").map_or_else(|| PathBuf::from("chromium"), PathBuf::from)
}

fn browser(args: &[&str], url: &str) -> (String, String) {
    let o = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
            "--window-size=900,620",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .args(args)
        .arg(url)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {:?} ({e}): install Debian chromium", chromium()));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The frames the page holds: (time, body points).
fn frames(html: &str) -> Vec<(f64, Vec<[f64; 3]>)> {
    let start = html.find("const frames=").unwrap() + "const frames=".len();
    let end = start + html[start..].find(";\n").unwrap();
    serde_json::from_str(&html[start..end]).unwrap()
}

/// Pixel extents (width, height) of the figure's blue links and black dots in the screenshot,
/// left canvas (side view) and right canvas (front view).
fn figure_extents(png: &Path) -> [(f64, f64); 2] {
    let decoder = png::Decoder::new(std::fs::File::open(png).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let (w, h) = (info.width as usize, info.height as usize);
    let ch = info.color_type.samples();
    let mut boxes = [(usize::MAX, 0usize, usize::MAX, 0usize); 2];
    for y in 0..h {
        for x in 0..w {
            let p = &buf[(y * w + x) * ch..(y * w + x) * ch + 3];
            let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
            // The links (#2255cc) and the dots (#000), not the floor (#999), the feet (#c33),
            // the borders (#ccc) or the controls below the canvases.
            let blue = b > 150 && b - r > 100 && (g - 85).abs() < 50;
            let black = r < 40 && g < 40 && b < 40;
            if !(blue || black) || !(60..=535).contains(&y) {
                continue;
            }
            let c = &mut boxes[usize::from(x >= w / 2)];
            *c = (c.0.min(x), c.1.max(x), c.2.min(y), c.3.max(y));
        }
    }
    boxes.map(|(x0, x1, y0, y1)| {
        assert!(x0 <= x1, "no figure drawn in a canvas");
        ((x1 - x0 + 1) as f64, (y1 - y0 + 1) as f64)
    })
}

#[test]
#[ignore = "needs Debian chromium; CI installs it and runs this with --ignored"]
fn the_animation_loads_without_errors_and_draws_the_robot_at_the_time_asked() {
    let dir = std::env::temp_dir().join(format!("host-sim-anim-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .args(["push", "--after", "3", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = dir.join("animation.html");
    let html = std::fs::read_to_string(&page).unwrap();
    let fr = frames(&html);
    // The frame whose side view is widest: the step, feet apart, unlike the first frame.
    let span = |pts: &[[f64; 3]], a: usize| {
        let (lo, hi) = pts
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p[a]), h.max(p[a])));
        hi - lo
    };
    let (t, pts) = fr
        .iter()
        .max_by(|a, b| span(&a.1, 0).total_cmp(&span(&b.1, 0)))
        .unwrap();
    assert!(
        span(pts, 0) > span(&fr[0].1, 0) + 0.1,
        "the chosen frame is not a step"
    );
    let url = format!("file://{}#t={t:.4}", page.display());

    let (dom, log) = browser(&["--dump-dom"], &url);
    let console: Vec<&str> = log.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(
        console.is_empty(),
        "console output from the page: {console:?}"
    );
    assert!(
        dom.contains(&format!("t = {t:.2} s")),
        "the page does not show t = {t:.2} s"
    );

    let shot = dir.join("shot.png");
    browser(&[&format!("--screenshot={}", shot.display())], &url);
    let [(side_w, side_h), (front_w, front_h)] = figure_extents(&shot);
    let px = |m: f64| m * SCALE_PX_PER_M + 2.0 * DOT_PX;
    for (what, got, want) in [
        ("side view width (x)", side_w, px(span(pts, 0))),
        ("side view height (z)", side_h, px(span(pts, 2))),
        ("front view width (y)", front_w, px(span(pts, 1))),
        ("front view height (z)", front_h, px(span(pts, 2))),
    ] {
        assert!(
            (got - want).abs() <= 3.0,
            "{what}: {got} px drawn, {want:.1} px from the frame at t = {t} s"
        );
    }
}
