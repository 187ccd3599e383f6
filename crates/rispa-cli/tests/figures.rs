//! `rispa plot`, `rispa report` and `rispa layout` at the process boundary, and the scenes of rig recordings.
//!
//! Every SVG is parsed (well-formed XML, the series counted by their
//! `<g data-series>` groups, the axis labels with units), every PNG decoded
//! (the stated size, not blank). The inputs are small: a 3 s step replayed
//! twice without rest, a coarse calibration staircase.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn rispa(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rispa"))
        .args(args)
        .output()
        .expect("the rispa binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn ok(args: &[&str]) -> String {
    let output = rispa(args);
    assert!(
        output.status.success(),
        "rispa {args:?}: {}",
        text(&output.stderr)
    );
    text(&output.stdout)
}

/// The inputs, made once: a trajectory, a recording of it, a calibration and its staircase, a wave.
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn path(&self, name: &str) -> String {
        self.dir.path().join(name).display().to_string()
    }
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let fixture = Fixture {
            dir: tempfile::tempdir().unwrap(),
        };
        let p = |name: &str| fixture.path(name);
        ok(&[
            "calibrate",
            "--rig",
            "mock",
            "--seed",
            "3",
            "--speed",
            "max",
            "--step-kpa",
            "20",
            "--step-secs",
            "1",
            "--sample-at-secs",
            "0.9",
            "-o",
            &p("cal.json"),
        ]);
        ok(&[
            "generate",
            "symmetric",
            "--occlusion",
            "0.6",
            "--duration-secs",
            "3",
            "-o",
            &p("sym60.mcap"),
        ]);
        ok(&[
            "generate",
            "asymmetric",
            "--occlusion",
            "1.0,0.8,0.8,0.8,0.8",
            "--duration-secs",
            "3",
            "-o",
            &p("full.mcap"),
        ]);
        ok(&[
            "replay",
            &p("sym60.mcap"),
            "--rig",
            "mock",
            "--seed",
            "3",
            "--speed",
            "max",
            "--repeats",
            "2",
            "--rest-secs",
            "0",
            "--settle-secs",
            "0.5",
            "--calibration",
            &p("cal.json"),
            "-o",
            &p("open60.mcap"),
        ]);
        fixture
    })
}

fn svg_of(path: &str) -> String {
    std::fs::read_to_string(path).unwrap()
}

/// Parses the SVG; returns (series names, kinds, all text).
fn parse(svg: &str) -> (Vec<String>, Vec<String>, Vec<String>) {
    let doc = roxmltree::Document::parse(svg).expect("well-formed SVG");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    let groups: Vec<roxmltree::Node> = doc
        .descendants()
        .filter(|n| n.has_attribute("data-series"))
        .collect();
    let names = groups
        .iter()
        .map(|g| g.attribute("data-series").unwrap().to_string())
        .collect();
    let kinds = groups
        .iter()
        .map(|g| g.attribute("data-kind").unwrap().to_string())
        .collect();
    let texts = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(str::to_string))
        .collect();
    (names, kinds, texts)
}

fn assert_labels(texts: &[String], labels: &[&str]) {
    for label in labels {
        assert!(
            texts.iter().any(|t| t == label),
            "no axis label {label:?} in {texts:?}"
        );
    }
}

/// Decodes a PNG; returns its size and the share of pixels that are not white.
fn decode(path: &str) -> (u32, u32, f64, usize) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buffer = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buffer).unwrap();
    let bytes = &buffer[..frame.buffer_size()];
    let channels = frame.color_type.samples();
    let pixels: Vec<&[u8]> = bytes.chunks(channels).collect();
    let inked = pixels
        .iter()
        .filter(|p| p[..3].iter().any(|&v| v < 235))
        .count();
    let mut colours: Vec<[u8; 3]> = pixels.iter().map(|p| [p[0], p[1], p[2]]).collect();
    colours.sort_unstable();
    colours.dedup();
    (
        frame.width,
        frame.height,
        inked as f64 / pixels.len() as f64,
        colours.len(),
    )
}

#[test]
fn a_trajectory_figure_has_both_panels_every_spa_and_the_reference() {
    let f = fixture();
    let out = f.path("traj.svg");
    let printed = ok(&["plot", &f.path("sym60.mcap"), "-o", &out]);
    assert!(printed.contains("trajectory figure"), "{printed}");
    let (names, _, texts) = parse(&svg_of(&out));
    // Five occlusions, one shared reference, five pressures, the two valve limits.
    assert_eq!(names.iter().filter(|n| n.starts_with("SPA ")).count(), 5);
    assert_eq!(
        names
            .iter()
            .filter(|n| n.starts_with("pressure, SPA"))
            .count(),
        5
    );
    assert!(names.contains(&"reference".to_string()));
    assert_eq!(names.iter().filter(|n| n.starts_with("valve")).count(), 2);
    assert_labels(&texts, &["time (s)", "occlusion (%)", "pressure (kPa)"]);
    assert!(
        texts.iter().any(|t| t == "sym60.mcap"),
        "no title naming the file"
    );
    assert!(
        texts.iter().any(|t| t.contains("symmetric 60 %")),
        "no scenario"
    );
}

#[test]
fn a_full_closure_marks_its_clamped_command() {
    let f = fixture();
    let out = f.path("full.svg");
    ok(&["plot", &f.path("full.mcap"), "-o", &out]);
    let (names, kinds, _) = parse(&svg_of(&out));
    // Asymmetric: one dashed reference per SPA.
    assert_eq!(
        names
            .iter()
            .filter(|n| n.starts_with("reference, SPA"))
            .count(),
        5
    );
    let clamps = names.iter().position(|n| n == "clamped to the valve range");
    assert!(
        clamps.is_some(),
        "the 140 kPa command is clamped: {names:?}"
    );
    assert_eq!(kinds[clamps.unwrap()], "markers");
}

#[test]
fn a_recording_figure_shows_median_band_truth_reference_and_simulation_per_spa() {
    let f = fixture();
    let out = f.path("rec.svg");
    // The trajectory is found from the recording's metadata.
    ok(&["plot", &f.path("open60.mcap"), "-o", &out]);
    let (names, kinds, texts) = parse(&svg_of(&out));
    for what in ["± std", "median", "truth", "simulation"] {
        let count = names.iter().filter(|n| n.contains(what)).count();
        assert_eq!(count, 5, "{what}: {names:?}");
    }
    assert_eq!(
        names.iter().filter(|n| n.starts_with("reference")).count(),
        5
    );
    assert_eq!(kinds.iter().filter(|k| *k == "band").count(), 5);
    assert_labels(&texts, &["time (s)", "occlusion (%)", "SPA 0", "SPA 4"]);
    assert!(texts.iter().any(|t| t.contains("2 repeats")), "{texts:?}");
}

#[test]
fn a_calibration_figure_from_the_json_or_the_staircase_is_the_same() {
    let f = fixture();
    let from_json = f.path("cal-json.svg");
    let from_mcap = f.path("cal-mcap.svg");
    ok(&["plot", &f.path("cal.json"), "-o", &from_json]);
    ok(&["plot", &f.path("cal.staircase.mcap"), "-o", &from_mcap]);
    let (names, _, texts) = parse(&svg_of(&from_json));
    let (names_mcap, _, _) = parse(&svg_of(&from_mcap));
    assert_eq!(names, names_mcap);
    assert_eq!(
        names.iter().filter(|n| n.starts_with("fit, SPA")).count(),
        5
    );
    assert_eq!(
        names
            .iter()
            .filter(|n| n.starts_with("fit, sensor"))
            .count(),
        5
    );
    assert_eq!(
        names.iter().filter(|n| n.starts_with("truth, SPA")).count(),
        5
    );
    assert!(names.contains(&"mean of all SPAs".to_string()));
    assert_labels(
        &texts,
        &[
            "time (s)",
            "pressure (kPa)",
            "applied pressure (kPa)",
            "sensor reading (counts)",
            "occlusion (%)",
        ],
    );
}

#[test]
fn shape_and_design_figures_draw_the_ring_and_the_fit() {
    let f = fixture();
    let shape = f.path("shape.svg");
    ok(&[
        "plot",
        "--kind",
        "shape",
        &f.path("open60.mcap"),
        "--at-secs",
        "0,1,3",
        "-o",
        &shape,
    ]);
    let (names, _, texts) = parse(&svg_of(&shape));
    assert_eq!(
        names
            .iter()
            .filter(|n| n.starts_with("median over 2 repeats, t ="))
            .count(),
        3
    );
    assert!(names.iter().any(|n| n.starts_with("reference at")));
    assert!(names.iter().any(|n| n.starts_with("truth (mock)")));
    assert_labels(&texts, &["x (mm)", "y (mm)"]);
    let design = f.path("design.svg");
    ok(&[
        "plot",
        "--kind",
        "design",
        "--tip-width-mm",
        "5.8,8",
        "-o",
        &design,
    ]);
    let (names, _, texts) = parse(&svg_of(&design));
    assert_eq!(names.iter().filter(|n| n.starts_with("n_max")).count(), 2);
    assert_labels(
        &texts,
        &["symmetric occlusion (%)", "SPAs that fit (count)"],
    );
}

#[test]
fn pngs_have_the_stated_size_and_are_not_blank() {
    let f = fixture();
    for (input, kind) in [
        ("sym60.mcap", "trajectory"),
        ("open60.mcap", "recording"),
        ("cal.json", "calibration"),
        ("full.mcap", "shape"),
    ] {
        let out = f.path(&format!("{kind}.png"));
        let printed = ok(&[
            "plot",
            &f.path(input),
            "--kind",
            kind,
            "--width-px",
            "320",
            "--height-px",
            "300",
            "--png-scale",
            "1.5",
            "-o",
            &out,
        ]);
        assert!(printed.contains("480x450 px"), "{printed}");
        let (w, h, inked, colours) = decode(&out);
        assert_eq!((w, h), (480, 450), "{kind}");
        assert!(inked > 0.02, "{kind}: only {inked} of the pixels are drawn");
        assert!(colours > 20, "{kind}: {colours} colours");
    }
}

/// Asserts a one-line failure with the exit code and no file left.
fn assert_fails(args: &[&str], code: i32, needle: &str, file: &Path) {
    let output = rispa(args);
    let err = text(&output.stderr);
    assert_eq!(output.status.code(), Some(code), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.starts_with("error: ") && err.contains(needle),
        "'{needle}' not in {err}"
    );
    assert!(!file.exists(), "{} left behind", file.display());
    assert!(!PathBuf::from(format!("{}.partial", file.display())).exists());
}

#[test]
fn bad_requests_fail_in_one_line_and_write_nothing() {
    let f = fixture();
    let sym = f.path("sym60.mcap");
    let out = f.path("bad.svg");
    let out_path = PathBuf::from(&out);
    assert_fails(
        &["plot", &sym, "--kind", "pie", "-o", &out],
        2,
        "allowed are",
        &out_path,
    );
    assert_fails(
        &["plot", &sym, "--kind", "calibration", "-o", &out],
        1,
        "no calibration figure",
        &out_path,
    );
    assert_fails(
        &["plot", &sym, "--kind", "recording", "-o", &out],
        1,
        "not a rig recording",
        &out_path,
    );
    assert_fails(
        &["plot", &f.path("cal.json"), "--kind", "shape", "-o", &out],
        1,
        "no shape figure",
        &out_path,
    );
    let pdf = f.path("figure.pdf");
    assert_fails(
        &["plot", &sym, "-o", &pdf],
        1,
        "give a .svg or .png",
        Path::new(&pdf),
    );
    let nowhere = f.path("missing-dir/figure.svg");
    assert_fails(
        &["plot", &sym, "-o", &nowhere],
        1,
        "does not exist",
        Path::new(&nowhere),
    );
    assert_fails(
        &["plot", &f.path("nothing.mcap"), "-o", &out],
        1,
        "nothing.mcap",
        &out_path,
    );
    assert_fails(
        &["plot", &sym, "--width-px", "5", "-o", &out],
        1,
        "--width-px 5",
        &out_path,
    );
    let page = f.path("report.txt");
    assert_fails(
        &["report", &sym, "-o", &page],
        1,
        "give a .html",
        Path::new(&page),
    );
    let layout = f.path("layout.yaml");
    assert_fails(
        &["layout", "-o", &layout],
        1,
        "give a .json",
        Path::new(&layout),
    );
    let layout = f.path("layout.json");
    assert_fails(
        &["layout", "--spas", "0", "-o", &layout],
        2,
        "--spas 0",
        Path::new(&layout),
    );
}

#[test]
fn the_report_is_one_page_with_no_network_every_figure_and_the_papers_numbers() {
    let f = fixture();
    let page = f.dir.path().join("report.html");
    let printed = ok(&[
        "report",
        &f.dir.path().display().to_string(),
        "-o",
        &page.display().to_string(),
    ]);
    assert!(printed.contains("report.html"), "{printed}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    // Self-contained: no script, no link, nothing fetched (the SVG namespace is a name, not a fetch).
    for forbidden in ["<script", "<link", " src=", "href=", "url("] {
        assert!(!html.contains(forbidden), "{forbidden} in the report");
    }
    // Calibration, recording, 2 trajectories × (trajectory + shape), design.
    assert_eq!(html.matches("<svg ").count(), 1 + 1 + 4 + 1);
    for svg in html.split("<svg ").skip(1) {
        let end = svg.find("</svg>").unwrap();
        roxmltree::Document::parse(&format!("<svg {}</svg>", &svg[..end]))
            .expect("each SVG is well-formed");
    }
    assert!(html.contains("Symmetric occlusion (Fig. 9, Table 2)"));
    assert!(html.contains("Calibration (Fig. 8)"));
    assert!(html.contains("open60.mcap"));
    // The paper's 60 % error beside ours.
    assert!(
        html.contains("error 1.50 %"),
        "the paper's number is missing"
    );
    assert!(html.contains("Provenance"));
}

#[test]
fn the_layout_places_every_panel_it_configures() {
    let f = fixture();
    let layout = f.path("rispa-layout.json");
    ok(&["layout", "-o", &layout]);
    let value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&layout).unwrap()).unwrap();
    let configs = value["configById"].as_object().unwrap();
    assert!(configs.keys().any(|k| k.starts_with("3D!")));
    assert_eq!(configs.keys().filter(|k| k.starts_with("Plot!")).count(), 2);
    assert_eq!(value["configById"]["3D!rispa-ring"]["followTf"], "rispa");
}

#[test]
fn rig_recordings_carry_a_scene_per_tick_that_validates() {
    let f = fixture();
    let schema = rispa_mcap::schema::schema(rispa_mcap::Topic::Scene);
    let validator = jsonschema::validator_for(&schema).unwrap();
    // Every tick has a scene, rests and settling included (a replay's
    // trajectory ticks are the ones with a reference to draw as a ghost).
    for (file, ticks, reference_ticks) in [
        ("open60.mcap", 2 * 61, 2 * 61),
        ("cal.staircase.mcap", 12 * 20, 0),
    ] {
        let bytes = std::fs::read(f.path(file)).unwrap();
        let mut scenes = 0;
        let mut with_reference = 0;
        for message in rispa_mcap::mcap::MessageStream::new(&bytes).unwrap() {
            let message = message.unwrap();
            if message.channel.topic != "/rispa/scene" {
                continue;
            }
            scenes += 1;
            let scene: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
            let errors: Vec<String> = validator
                .iter_errors(&scene)
                .map(|e| e.to_string())
                .collect();
            assert!(errors.is_empty(), "{file}: {errors:?}");
            let ids: Vec<&str> = scene["entities"]
                .as_array()
                .unwrap()
                .iter()
                .map(|e| e["id"].as_str().unwrap())
                .collect();
            assert!(ids.contains(&"spa/4") && ids.contains(&"truth"), "{ids:?}");
            with_reference += usize::from(ids.contains(&"reference"));
        }
        let recording = rispa_mcap::read(f.path(file)).unwrap();
        assert_eq!(
            scenes,
            recording.sensors.len(),
            "{file}: one scene per tick"
        );
        assert!(scenes >= ticks, "{file}: {scenes} scenes");
        assert_eq!(with_reference, reference_ticks, "{file}");
    }
}
