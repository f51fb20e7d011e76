//! `dircol solve --html`: the page is self-contained (three.js inlined, no network at view
//! time), carries the motion, and plays in a headless browser: its own check, run when it loads,
//! renders every frame and counts the pixels the first one draws.
//!
//! The browser is Chromium (`chromium`, or the path in `DIRCOL_BROWSER`); `.ci/run` installs it
//! and sets `DIRCOL_REQUIRE_BROWSER=1`, so there a missing browser fails the test instead of
//! skipping the browser part.

use std::path::PathBuf;
use std::process::Command;

const DIRCOL: &str = env!("CARGO_BIN_EXE_dircol");
const SHORT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/quadruped_short.toml"
);

fn page() -> (PathBuf, String) {
    let dir = std::env::temp_dir().join(format!("dircol-player-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("motion.html");
    let out = Command::new(DIRCOL)
        .args(["solve", SHORT, "--html"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&path).unwrap();
    (path, text)
}

#[test]
fn the_page_is_self_contained_and_carries_the_motion() {
    let (_, text) = page();
    // three.js is inlined with its licence notice, and nothing is fetched.
    assert!(text.contains("Copyright 2010-2023 Three.js Authors"));
    assert!(text.contains("SPDX-License-Identifier: MIT"));
    // (three.js itself holds loaders that could fetch; the page's own parts call none.)
    let three = text.find("<script id=\"three\">").unwrap();
    let after = three + text[three..].find("</script>").unwrap();
    let own = format!("{}{}", &text[..three], &text[after..]);
    for fetch in [
        "src=",
        "href=",
        "import(",
        "fetch(",
        "XMLHttpRequest",
        "Loader(",
    ] {
        assert!(!own.contains(fetch), "the page fetches: {fetch}");
    }
    // The data: 21 frames of 13 bodies (trunk, 4 × hip, thigh, calf), 4 contact sites.
    let start = text.find("const D = ").unwrap() + "const D = ".len();
    let end = start + text[start..].find(";\n").unwrap();
    let data: serde_json::Value = serde_json::from_str(&text[start..end]).unwrap();
    assert_eq!(data["pose"].as_array().unwrap().len(), 21);
    assert_eq!(data["pose"][0].as_array().unwrap().len(), 13);
    assert_eq!(data["contacts"].as_array().unwrap().len(), 4);
    assert_eq!(data["force"][5].as_array().unwrap().len(), 4);
    // The trunk's box is the 9 kg box of the model file (0.4 × 0.16 × 0.1 m).
    let trunk = &data["bodies"][0]["box"];
    for (i, edge) in [0.4, 0.16, 0.1].into_iter().enumerate() {
        let got = trunk[i].as_f64().unwrap();
        assert!((got - edge).abs() < 1e-9, "trunk edge {i}: {got}");
    }
}

#[test]
fn the_page_plays_in_a_headless_browser() {
    let browser = std::env::var("DIRCOL_BROWSER").unwrap_or_else(|_| "chromium".into());
    let required = std::env::var("DIRCOL_REQUIRE_BROWSER").is_ok_and(|v| v == "1");
    if Command::new(&browser).arg("--version").output().is_err() {
        assert!(
            !required,
            "DIRCOL_REQUIRE_BROWSER=1 but `{browser}` does not run"
        );
        eprintln!("skipped: no `{browser}` (set DIRCOL_BROWSER to a Chromium)");
        return;
    }
    let (path, _) = page();
    let out = Command::new(&browser)
        .args([
            "--headless=new",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--virtual-time-budget=5000",
            "--window-size=1000,700",
            "--dump-dom",
        ])
        .arg(format!("file://{}", path.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&out.stdout);
    let status = dom
        .split("<pre id=\"status\">")
        .nth(1)
        .and_then(|s| s.split('<').next())
        .unwrap_or("no status line");
    assert!(
        status.starts_with("ok: 21 frames, 13 bodies, 4 contact sites"),
        "{status}"
    );
    let drawn: usize = status
        .rsplit(", ")
        .next()
        .and_then(|s| s.strip_suffix(" pixels drawn"))
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    // The quadruped and the ground grid cover a good part of the 1000 × 600 canvas.
    assert!(drawn > 5000, "{status}");
}
