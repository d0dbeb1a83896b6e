//! The study's HTML report in a real browser (headless Chromium, Debian's
//! `chromium-headless-shell`, installed by `.ci/run`): it loads, renders a page that is not
//! blank, every figure decodes, and the console stays quiet.
//!
//! Without the browser the test says so and passes, unless `ARMCAL_BROWSER_TESTS=1` (set by
//! `.ci/run`) demands it.

use std::path::{Path, PathBuf};
use std::process::Command;

fn browser() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("ARMCAL_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    ["chromium-headless-shell", "chromium"]
        .iter()
        .find_map(|name| {
            std::env::var_os("PATH")?
                .to_str()?
                .split(':')
                .map(|d| Path::new(d).join(name))
                .find(|p| p.exists())
        })
}

fn headless(browser: &Path, profile: &Path, args: &[&str], page: &Path) -> std::process::Output {
    Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1200,1600",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("the browser starts")
}

#[test]
fn the_study_report_renders_in_a_browser() {
    let Some(browser) = browser() else {
        assert!(
            std::env::var("ARMCAL_BROWSER_TESTS").as_deref() != Ok("1"),
            "ARMCAL_BROWSER_TESTS=1 but no chromium-headless-shell on PATH (apt-get install chromium-headless-shell)"
        );
        eprintln!("skipped: no chromium-headless-shell on PATH");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let reference =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/zhu2019_dual_reinovo.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args([
            "study",
            reference.to_str().unwrap(),
            "--trials",
            "4",
            "--noise",
            "0.5,1,2",
        ])
        .args([
            "--solvers",
            "zhu2019,lm",
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = dir.path().join("report.html");
    let html = std::fs::read_to_string(&report).unwrap();
    let images = html.matches("<img ").count();
    assert!(images >= 8, "{images} figures");

    // A copy with a probe that titles the page with the count of images that failed to decode.
    let probe = dir.path().join("probe.html");
    let script = "<script>window.addEventListener('load', () => { const bad = \
                  [...document.images].filter(i => !i.complete || i.naturalWidth === 0).length; \
                  document.title = 'images ' + document.images.length + ' broken ' + bad; });</script>";
    std::fs::write(&probe, html.replace("</body>", &format!("{script}</body>"))).unwrap();
    let profile = dir.path().join("profile");
    let dom = headless(
        &browser,
        &profile,
        &["--dump-dom", "--virtual-time-budget=5000"],
        &probe,
    );
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains(&format!("<title>images {images} broken 0</title>")),
        "{}",
        dom.lines()
            .find(|l| l.contains("<title>"))
            .unwrap_or("no title")
    );

    // The probe can fail: an image whose data does not decode is counted.
    let broken = dir.path().join("broken.html");
    let damaged = std::fs::read_to_string(&probe)
        .unwrap()
        .replacen("base64,", "base64,AAAA", 1);
    std::fs::write(&broken, damaged).unwrap();
    let dom = headless(
        &browser,
        &profile,
        &["--dump-dom", "--virtual-time-budget=5000"],
        &broken,
    );
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains(&format!("<title>images {images} broken 1</title>")),
        "the damaged copy"
    );

    // The report itself: a screenshot that is not blank, and no console message.
    let shot = dir.path().join("shot.png");
    let o = headless(
        &browser,
        &profile,
        &[
            &format!("--screenshot={}", shot.display()),
            "--enable-logging=stderr",
            "--v=0",
        ],
        &report,
    );
    let log = String::from_utf8_lossy(&o.stderr);
    let console: Vec<&str> = log.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "console: {console:#?}");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let pixels = &buf[..info.buffer_size()];
    let channels = info.color_type.samples();
    let first = &pixels[..channels];
    let differing = pixels.chunks(channels).filter(|p| p != &first).count();
    let share = differing as f64 / (info.width * info.height) as f64;
    assert!(share > 0.02, "the page is almost uniform: {share}");
}
