//! `flutterlab sweep` on the command line: its JSON, the recording and `--from` rebuilding the
//! same table, `info` listing the points, the SVG diagram (parsed as XML) and the CSV, and bad
//! arguments (exit 2, naming the argument).

use serde_json::Value;
use std::process::{Command, Output};

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("flutterlab runs")
}

fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

#[test]
fn json_recording_from_info_svg_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("sweep.mcap");
    let svg = dir.path().join("sweep.svg");
    let csv = dir.path().join("sweep.csv");
    let (r, s, c) = (
        rec.to_str().unwrap(),
        svg.to_str().unwrap(),
        csv.to_str().unwrap(),
    );
    let live = json(&flutterlab(&[
        "sweep",
        "--sim",
        "--speeds",
        "10:12:1",
        "--kicks",
        "0.003,0.008",
        "--out",
        r,
        "--svg",
        s,
        "--csv",
        c,
        "--json",
    ]));
    // the shape the issue lists
    let points = live["points"].as_array().unwrap();
    assert!(points.len() >= 6);
    for key in [
        "speed_m_s",
        "speed_spread_m_s",
        "kick_axis",
        "kick_size",
        "outcome",
        "plunge_amplitude_m",
        "pitch_amplitude_rad",
        "amplitude_spread_m",
        "frequency_hz",
        "settle_time_s",
        "damping_ratio",
        "t_start_s",
        "t_end_s",
    ] {
        assert!(
            points.iter().all(|p| p.get(key).is_some()),
            "points lack {key}"
        );
    }
    assert!(points.iter().any(|p| p["outcome"] == "lco"));
    assert!(points.iter().any(|p| p["outcome"] == "decayed"));
    assert_eq!(points[0]["kick_axis"], "plunge");
    let speeds = live["speeds"].as_array().unwrap();
    assert_eq!(speeds.len(), 3);
    for key in ["speed_m_s", "stable_amplitude_m", "unstable_boundary_m"] {
        assert!(
            speeds.iter().all(|p| p.get(key).is_some()),
            "speeds lack {key}"
        );
    }
    assert!(speeds[0]["stable_amplitude_m"].is_null());
    assert!(speeds[2]["stable_amplitude_m"].as_f64().unwrap() > 0.012);
    let fp = &live["flutter_prediction"];
    for key in [
        "method",
        "flutter_speed_m_s",
        "interval_m_s",
        "p_method_m_s",
    ] {
        assert!(fp.get(key).is_some(), "flutter_prediction lacks {key}");
    }
    assert!((fp["p_method_m_s"].as_f64().unwrap() - 10.84).abs() < 0.01);
    assert!(live["prediction"]["speeds"].is_array());
    assert!(live["prediction"]["band"].is_object());

    // --from rebuilds the same table from the recording
    let back = json(&flutterlab(&["sweep", "--from", r, "--json"]));
    assert_eq!(back["points"], live["points"]);
    assert_eq!(back["speeds"], live["speeds"]);
    assert_eq!(back["flutter_prediction"], live["flutter_prediction"]);
    assert_eq!(back["prediction"], live["prediction"]);
    assert_eq!(back["plan"], live["plan"]);
    let text = flutterlab(&["sweep", "--from", r]);
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("flutter prediction"));

    // info lists the points
    let info = flutterlab(&["info", r]);
    let t = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success(), "{t}");
    assert!(
        t.contains(&format!("sweep     {} points at 3 speeds", points.len())),
        "{t}"
    );
    assert!(t.contains("/sweep"), "{t}");
    assert!(t.contains("lco"), "{t}");
    let info_json = json(&flutterlab(&["info", r, "--json"]));
    assert_eq!(info_json["sweep"]["points"], live["points"]);

    // the diagram parses as XML with the elements it promises
    let text = std::fs::read_to_string(&svg).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the SVG is XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(
        root.tag_name().namespace(),
        Some("http://www.w3.org/2000/svg")
    );
    let by_id = |id: &str| doc.descendants().find(|n| n.attribute("id") == Some(id));
    for id in [
        "predicted-stable",
        "predicted-unstable",
        "band-stable",
        "stable-boundary",
        "unstable-boundary",
        "points",
        "legend",
        "x-label",
        "y-label",
    ] {
        assert!(by_id(id).is_some(), "no #{id} in the SVG");
    }
    assert!(by_id("x-label").unwrap().text().unwrap().contains("(m/s)"));
    assert!(by_id("y-label").unwrap().text().unwrap().contains("(mm)"));
    let class = |c: &str| {
        doc.descendants()
            .filter(|n| {
                n.attribute("class")
                    .is_some_and(|k| k.split(' ').any(|w| w == c))
            })
            .count()
    };
    let n_lco = points.iter().filter(|p| p["outcome"] == "lco").count();
    let n_dec = points.iter().filter(|p| p["outcome"] == "decayed").count();
    assert_eq!(class("lco"), n_lco);
    assert_eq!(class("lco-amplitude"), n_lco);
    assert_eq!(class("decayed"), n_dec);
    assert!(class("bisection") > 0);
    // CSV: a header and a row a point
    let csv = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("index,speed_index,set_speed_m_s,speed_m_s"));
    assert_eq!(lines.len(), points.len() + 1);
    // the outputs are not replaced without --force
    let again = flutterlab(&[
        "sweep", "--sim", "--speeds", "10", "--kicks", "0.003", "--svg", s,
    ]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--svg"));
}

#[test]
fn bad_arguments_exit_2_naming_the_argument() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.toml");
    std::fs::write(
        &plan,
        "speeds = [10]\nkicks = [0.003]\n[decision]\nwatch = 3\n",
    )
    .unwrap();
    let p = plan.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--sim", "--speeds", "9:x:1"], "--speeds"),
        (vec!["--sim", "--speeds", "60"], "--speeds"),
        (vec!["--sim", "--kicks", "3furlong"], "--kicks"),
        (vec!["--sim", "--kicks", "0.2"], "--kicks"),
        (vec!["--sim", "--bisect-tol", "-1"], "--bisect-tol"),
        (vec!["--sim", "--time-limit", "0"], "--time-limit"),
        (vec!["--sim", "--watch", "-2"], "--watch"),
        (vec!["--sim", "--model", "nope"], "--model"),
        (vec!["--sim", "--damping", "sticky"], "--damping"),
        (vec!["--sim", "--plan", "/nonexistent/plan.toml"], "--plan"),
        (vec!["--sim", "--plan", p], "decision.watch"),
        (vec!["--from", "/nonexistent.mcap"], "nonexistent"),
        (vec!["--sim", "--drive", "auto"], "--drive"),
        (
            vec!["--rig", "/dev/null", "--drive", "sometimes"],
            "--drive",
        ),
        (vec![], "--sim"),
    ];
    for (args, name) in cases {
        let mut a = vec!["sweep"];
        a.extend(&args);
        let out = flutterlab(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(name), "{args:?}: {err}");
    }
    // a plan file's error names the file and the line
    let out = flutterlab(&["sweep", "--sim", "--plan", p]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("{p}:4")), "{err}");
}

#[test]
fn a_guided_sweep_on_the_emulated_rig_prompts_the_operator_and_takes_inputs() {
    use std::io::{BufRead, BufReader, Write};
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let link = std::env::temp_dir().join(format!("flutterlab-sweep-test-{}", std::process::id()));
    let mut emu = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["emulate", "--pty", "--duration", "30", "--speed", "13"])
        .args(["--schedule", "2.5:kick=0.008", "--link"])
        .arg(&link)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn the emulator");
    let mut port = String::new();
    BufReader::new(emu.stdout.take().unwrap())
        .read_line(&mut port)
        .unwrap();
    let mut sweep = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "sweep",
            "--rig",
            port.trim(),
            "--speeds",
            "13",
            "--kicks",
            "0.008",
        ])
        // The emulator takes the speed and the kicks: guided only when asked.
        .args(["--drive", "guided", "--no-bisect", "--no-prediction"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn the sweep");
    let mut stdin = sweep.stdin.take().unwrap();
    let err = BufReader::new(sweep.stderr.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for l in err.lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    let start = Instant::now();
    let mut seen = Vec::new();
    let mut logged = false;
    while start.elapsed() < Duration::from_secs(25) {
        let Ok(l) = rx.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        seen.push(l.clone());
        if !logged && l.contains("cycles since the kick") {
            writeln!(stdin, "l").unwrap();
            logged = true;
        }
        if l.contains(">> stop the LCO") {
            writeln!(stdin, "q").unwrap();
            break;
        }
    }
    let status = sweep.wait().unwrap();
    let _ = emu.kill();
    let _ = emu.wait();
    let all = seen.join("\n");
    assert!(all.contains(">> set the tunnel to 13.00 m/s"), "{all}");
    assert!(
        all.contains(">> kick: displace the plunge to 8.00 mm down"),
        "{all}"
    );
    assert!(logged, "{all}");
    assert!(
        all.contains(">> stop the LCO: hold the wing still"),
        "{all}"
    );
    assert_eq!(status.code(), Some(1), "{all}");
}
