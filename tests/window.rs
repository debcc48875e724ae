//! A real window under Xvfb: start `orrery view`, drag with xdotool, take
//! screenshots, check that the picture changed the way a rotation would, then
//! close the window with Esc and check for a clean exit with zero validation
//! errors. Needs `Xvfb`, `xdotool` and ImageMagick's `import` (`.ci/run`
//! installs them); `ORRERY_SKIP_WINDOW_TESTS=1` skips it explicitly.

mod common;

use std::{
    io::Write,
    process::{Child, Command, Stdio},
    time::{Duration, Instant},
};

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Ends the child when dropped: SIGTERM first (Xvfb then removes its lock
/// and socket), SIGKILL if it is still running a second later.
struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        if let Ok(Some(_)) = self.0.try_wait() {
            return;
        }
        let _ = Command::new("kill").arg(self.0.id().to_string()).status();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(1) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn screenshot(display: &str) -> (u32, u32, Vec<u8>) {
    let out = Command::new("import")
        .args(["-window", "root", "png:-"])
        .env("DISPLAY", display)
        .output()
        .expect("run import");
    assert!(
        out.status.success(),
        "import failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut decoder = png::Decoder::new(std::io::Cursor::new(out.stdout));
    // ImageMagick writes a picture of few colours with a palette, or grey.
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let rgb: Vec<u8> = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .flat_map(|p| {
            if p.len() < 3 {
                [p[0]; 3]
            } else {
                [p[0], p[1], p[2]]
            }
        })
        .collect();
    (info.width, info.height, rgb)
}

/// Pixels (in the window's 640×480 corner) coloured like the arm's links
/// (blue) and base (orange), and the share that changed between two shots.
fn analyse(a: &[u8], b: &[u8], width: u32) -> (usize, usize, usize, usize, f64) {
    let (mut blue_a, mut blue_b, mut orange_a, mut orange_b, mut changed, mut n) =
        (0, 0, 0, 0, 0usize, 0usize);
    for y in 0..480usize {
        for x in 0..640usize {
            let i = 3 * (y * width as usize + x);
            let (pa, pb) = (&a[i..i + 3], &b[i..i + 3]);
            let blue = |p: &[u8]| p[2] as i32 > p[0] as i32 + 40 && p[2] > 120;
            let orange = |p: &[u8]| p[0] as i32 > p[2] as i32 + 60 && p[0] > 150;
            blue_a += blue(pa) as usize;
            blue_b += blue(pb) as usize;
            orange_a += orange(pa) as usize;
            orange_b += orange(pb) as usize;
            changed += ((0..3).map(|k| pa[k].abs_diff(pb[k])).max().unwrap() > 30) as usize;
            n += 1;
        }
    }
    (
        blue_a,
        blue_b,
        orange_a,
        orange_b,
        changed as f64 / n as f64,
    )
}

/// Whether the window tests run: `ORRERY_SKIP_WINDOW_TESTS=1` or
/// `ORRERY_SKIP_GPU_TESTS=1` skip them (saying so); a missing tool fails.
fn window_tests_run(test: &str) -> bool {
    for var in ["ORRERY_SKIP_WINDOW_TESTS", "ORRERY_SKIP_GPU_TESTS"] {
        if std::env::var(var).is_ok_and(|v| v == "1") {
            let _ = writeln!(std::io::stderr(), "SKIPPED {test}: {var}=1 is set");
            return false;
        }
    }
    for tool in ["Xvfb", "xdotool", "import"] {
        assert!(
            have(tool),
            "the window tests need {tool}: `apt-get install xvfb xdotool imagemagick` (or set ORRERY_SKIP_WINDOW_TESTS=1)"
        );
    }
    true
}

/// An Xvfb server of `screen` (e.g. `800x600x24`) and its display name.
/// Xvfb picks a free display itself and writes its number once it accepts
/// connections (a fixed number can collide with a stale lock or socket
/// left by an earlier server). `-noreset`: by default an X server resets
/// when its last client disconnects, and a client connecting during the
/// reset can be refused; `wait_for_window`'s polling `xdotool` is such a
/// last client, so orrery's own connection, made at the same moment,
/// failed now and then ("Failed to open connection to X server").
fn xvfb(screen: &str) -> (Server, String) {
    // One window test at a time: with several Xvfb servers starting and
    // stopping side by side, a client now and then failed to connect.
    static ONE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let one = ONE.lock().unwrap_or_else(|e| e.into_inner());
    let mut xvfb = Kill(
        Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                screen,
                "-nolisten",
                "tcp",
                "-noreset",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    // The display number, read on a thread so that a server that never
    // reports one fails the test instead of hanging it.
    let stdout = xvfb.0.stdout.take().unwrap();
    let (send, receive) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line);
        let _ = send.send(line);
    });
    let line = receive
        .recv_timeout(Duration::from_secs(30))
        .expect("Xvfb reported no display in 30 s");
    let number: u32 = line
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("Xvfb did not report a display: {line:?}"));
    let display = format!(":{number}");
    // And it answers a client before the test starts one of its own.
    let t0 = Instant::now();
    while !Command::new("xdotool")
        .arg("getdisplaygeometry")
        .env("DISPLAY", &display)
        .output()
        .is_ok_and(|o| o.status.success())
    {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "Xvfb on {display} accepts no client"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    (
        Server {
            _x: xvfb,
            _one: one,
        },
        display,
    )
}

/// An Xvfb server, stopped (first) and the window tests' lock released
/// (then) when dropped.
struct Server {
    _x: Kill,
    _one: std::sync::MutexGuard<'static, ()>,
}

/// `orrery ARGS` on `display`, with its output piped.
fn spawn_orrery(display: &str, args: &[&str]) -> Kill {
    Kill(
        Command::new(env!("CARGO_BIN_EXE_orrery"))
            .args(args)
            .env("DISPLAY", display)
            .env_remove("WAYLAND_DISPLAY")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

/// The id of orrery's window once it is mapped (fails if the app exits
/// first or no window appears in 30 s).
fn wait_for_window(display: &str, app: &mut Kill) -> String {
    let t0 = Instant::now();
    loop {
        let found = Command::new("xdotool")
            .args(["search", "--name", "orrery"])
            .env("DISPLAY", display)
            .output()
            .unwrap();
        if found.status.success() && !found.stdout.is_empty() {
            return String::from_utf8_lossy(&found.stdout)
                .lines()
                .next()
                .unwrap()
                .trim()
                .to_string();
        }
        if let Ok(Some(status)) = app.0.try_wait() {
            let mut err = String::new();
            std::io::Read::read_to_string(app.0.stderr.as_mut().unwrap(), &mut err).unwrap();
            panic!("orrery view exited early with {status}: {err}");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no orrery window appeared on {display}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Runs `xdotool ARGS` on `display`, failing the test if it fails.
fn xdo(display: &str, args: &[&str]) {
    let s = Command::new("xdotool")
        .args(args)
        .env("DISPLAY", display)
        .status()
        .unwrap();
    assert!(s.success(), "xdotool {args:?}");
}

/// Gives the window the keyboard focus (no window manager runs under
/// Xvfb), presses Escape, and returns the exit status and the output.
fn escape_and_wait(
    display: &str,
    window_id: &str,
    app: &mut Kill,
) -> (std::process::ExitStatus, String, String) {
    xdo(display, &["windowfocus", "--sync", window_id]);
    xdo(display, &["key", "Escape"]);
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = app.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "Esc did not close the window"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let (mut out, mut err) = (String::new(), String::new());
    std::io::Read::read_to_string(app.0.stdout.as_mut().unwrap(), &mut out).unwrap();
    std::io::Read::read_to_string(app.0.stderr.as_mut().unwrap(), &mut err).unwrap();
    (status, out, err)
}

#[test]
fn window_drag_rotates_the_view_and_escape_exits_cleanly() {
    if !window_tests_run("window test") {
        return;
    }
    let (_xvfb, display) = xvfb("800x600x24");
    let mut app = spawn_orrery(
        &display,
        &[
            "--validation",
            "view",
            "builtin:robot_arm",
            "--animation",
            "none",
            "--no-ui",
            "--size",
            "640x480",
            "--quit-after",
            "60",
        ],
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(2));
    let (w, _, before) = screenshot(&display);
    let xdo = |args: &[&str]| xdo(&display, args);
    xdo(&["mousemove", "320", "240"]);
    xdo(&["mousedown", "1"]);
    for x in (330..=440).step_by(10) {
        xdo(&["mousemove", &x.to_string(), "240"]);
        std::thread::sleep(Duration::from_millis(20));
    }
    xdo(&["mouseup", "1"]);
    std::thread::sleep(Duration::from_secs(1));
    let (_, _, after) = screenshot(&display);
    let (blue_a, blue_b, orange_a, orange_b, changed) = analyse(&before, &after, w);
    eprintln!(
        "window: {:.1} % of pixels changed; arm pixels {blue_a} → {blue_b}, base pixels {orange_a} → {orange_b}",
        changed * 100.0
    );
    assert!(
        blue_a > 500 && orange_a > 500,
        "the first screenshot shows the arm and its base ({blue_a}, {orange_a})"
    );
    assert!(
        changed > 0.03,
        "a 120-pixel drag changed only {:.2} % of the picture",
        changed * 100.0
    );
    // A rotation shows the same objects from another side: both stay in view
    // at a comparable size (a pan or zoom would lose or grow them).
    for (name, a, b) in [("arm", blue_a, blue_b), ("base", orange_a, orange_b)] {
        let ratio = b as f64 / a as f64;
        assert!(
            (0.4..2.5).contains(&ratio),
            "{name} pixel count changed by ×{ratio:.2}: not a rotation"
        );
    }
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(
        status.success(),
        "orrery view exited with {status}\nstdout:\n{out}\nstderr:\n{err}"
    );
    assert!(out.contains("closed after"), "{out}");
    // Where the swapchain can be copied into, frames start from the backdrop
    // while the view holds still: the first frame and the frames of the drag
    // draw their own grid, the backdrop is rendered when the view comes to
    // rest, and copied in the seconds it holds still.
    if let Some(line) = out.lines().find(|l| l.starts_with("backdrop")) {
        let numbers: Vec<u64> = line
            .replace(" once ", " 1 ")
            .split(' ')
            .filter_map(|w| w.trim_end_matches([':', ';', ',']).parse().ok())
            .collect();
        let [copied, frames, rendered, moving] = numbers[..] else {
            panic!("unexpected backdrop line: {line}");
        };
        eprintln!(
            "window: backdrop copied into {copied} of {frames} frames, rendered {rendered} times; {moving} frames drew the grid"
        );
        assert_eq!(copied + moving, frames, "{line}");
        assert!(
            moving >= 2 && copied >= 1 && (1..=copied).contains(&rendered),
            "the first frame and the drag's should draw their own grid, the backdrop \
             should be rendered when the view rests and copied while it holds: {line}"
        );
    }
    if !orrery::gpu::validation_layer_optional() || err.contains("validation:") {
        assert!(
            common::validated(&err),
            "validation errors or layer missing:\n{err}"
        );
    }
}

#[test]
fn the_window_survives_fifty_resizes_minimising_and_present_mode_changes() {
    if !window_tests_run("window abuse test") {
        return;
    }
    let (_xvfb, display) = xvfb("1024x768x24");
    let mut app = spawn_orrery(
        &display,
        &[
            "--validation",
            "view",
            "builtin:robot_arm",
            "--size",
            "640x480",
            "--quit-after",
            "90",
        ],
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(1));
    let xdo = |args: &[&str]| xdo(&display, args);
    // Fifty resizes in a row, from 1×1 to larger than the screen.
    for k in 0..50u32 {
        let (w, h) = match k % 5 {
            0 => (1, 1),
            1 => (1200, 900),
            _ => (200 + 37 * k, 150 + 23 * k),
        };
        xdo(&["windowsize", &window_id, &w.to_string(), &h.to_string()]);
        std::thread::sleep(Duration::from_millis(30));
    }
    xdo(&["windowsize", "--sync", &window_id, "640", "480"]);
    // Minimised (unmapped: a zero-size or lost surface) and restored.
    xdo(&["windowminimize", "--sync", &window_id]);
    std::thread::sleep(Duration::from_millis(500));
    xdo(&["windowmap", "--sync", &window_id]);
    std::thread::sleep(Duration::from_millis(500));
    // Every present mode the surface has, twice round.
    xdo(&["windowfocus", "--sync", &window_id]);
    for _ in 0..6 {
        xdo(&["key", "v"]);
        std::thread::sleep(Duration::from_millis(200));
    }
    // Frames are still presented: the playing animation moves the arm.
    std::thread::sleep(Duration::from_secs(1));
    let (w, _, a) = screenshot(&display);
    std::thread::sleep(Duration::from_millis(800));
    let (_, _, b) = screenshot(&display);
    let (_, _, _, _, changed) = analyse(&a, &b, w);
    assert!(
        changed > 0.001,
        "after the abuse two screenshots 0.8 s apart differ in {:.3} % of pixels: no frames presented",
        changed * 100.0
    );
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(
        status.success(),
        "orrery view exited with {status}\nstdout:\n{out}\nstderr:\n{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.contains("present mode:"), "V printed the mode: {out}");
    assert!(out.contains("closed after"), "{out}");
    assert!(
        common::validated(&err),
        "validation errors or layer missing:\n{err}"
    );
}

/// Fault injection through the command (`ORRERY_FAULT_AT=k`, see
/// `orrery::gpu::fault`): the k-th Vulkan creation of `view` fails, for
/// k = 1, 2, … until a run gets through (every creation of the set-up and
/// of the first frames has then failed once): context, stage, presenter,
/// swapchain targets. Each run must exit with an error, not a panic or a
/// hang, and the validation layer must count no object left alive.
#[test]
fn the_window_fails_cleanly_at_every_creation() {
    if !window_tests_run("window fault injection") {
        return;
    }
    let (_xvfb, display) = xvfb("640x480x24");
    let box_gltf = "scenes/gltf/khronos/Box/glTF/Box.gltf";
    let mut k = 1u32;
    loop {
        let child = Command::new(env!("CARGO_BIN_EXE_orrery"))
            .args(["--validation", "view", box_gltf, "--size", "160x120"])
            .args(["--quit-after", "0.5"])
            .env("DISPLAY", &display)
            .env_remove("WAYLAND_DISPLAY")
            .env("ORRERY_FAULT_AT", k.to_string())
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut app = Kill(child);
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = app.0.try_wait().unwrap() {
                break s;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "creation {k} failing: the window hangs"
            );
            std::thread::sleep(Duration::from_millis(50));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(app.0.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert!(
            !err.contains("panicked"),
            "creation {k} failing panicked:\n{err}"
        );
        // Once the context exists (it prints the device), its end is
        // reported, with what the layer found alive at vkDestroyDevice.
        assert!(
            !err.contains("device: ") || common::validated(&err),
            "creation {k} failing: objects left alive or a validation error (status {status}):\n{err}"
        );
        if status.success() {
            assert!(k > 20, "only {k} creations before the window ran");
            eprintln!("view: each of {} creations failed in turn, cleanly", k - 1);
            break;
        }
        assert!(
            err.contains("memory allocation has failed") || err.contains("Out of memory"),
            "creation {k} failing (status {status}): the error hides its cause:\n{err}"
        );
        k += 1;
        assert!(k < 1000, "the window never ran with fault injection");
    }
}

/// `P` writes what the window shows as a PNG in the working directory and
/// prints its path.
#[test]
fn p_writes_a_screenshot_and_prints_its_path() {
    if !window_tests_run("window screenshot") {
        return;
    }
    let (_xvfb, display) = xvfb("800x600x24");
    let dir = std::env::temp_dir().join(format!("orrery-shot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/gltf/khronos/Box/glTF/Box.gltf"
    );
    let mut app = Kill(
        Command::new(env!("CARGO_BIN_EXE_orrery"))
            .args(["--validation", "view", scene, "--size", "320x240"])
            .args(["--quit-after", "60"])
            .env("DISPLAY", &display)
            .env_remove("WAYLAND_DISPLAY")
            .current_dir(&dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(1));
    xdo(&display, &["windowfocus", "--sync", &window_id]);
    xdo(&display, &["key", "p"]);
    let png = dir.join("orrery-screenshot-1.png");
    let t0 = Instant::now();
    while !png.exists() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(status.success(), "{status}\n{out}\n{err}");
    assert!(
        out.contains("screenshot: orrery-screenshot-1.png (320×240)"),
        "{out}\n{err}"
    );
    let file = std::fs::File::open(&png).expect("the screenshot file");
    let info = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let (w, h) = (info.info().width, info.info().height);
    assert_eq!((w, h), (320, 240));
    assert!(
        !dir.join("orrery-screenshot-2.png").exists(),
        "one press, one screenshot"
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A click on the Box selects it: `selected:` with its path and slot, its
/// report (transforms and GPU error against its tolerance), the box drawn
/// highlighted; a click on empty space clears the selection; `E` turns the
/// error heat map on; Escape exits 0 with no validation error.
#[test]
fn a_click_selects_the_box_and_prints_it() {
    if !window_tests_run("window picking") {
        return;
    }
    let (_xvfb, display) = xvfb("800x600x24");
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/gltf/khronos/Box/glTF/Box.gltf"
    );
    let mut app = spawn_orrery(
        &display,
        &[
            "--validation",
            "view",
            scene,
            "--no-ui",
            "--size",
            "320x240",
            "--quit-after",
            "60",
        ],
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(2));
    let (w, _, before) = screenshot(&display);
    xdo(
        &display,
        &["mousemove", "--window", &window_id, "160", "120"],
    );
    xdo(&display, &["click", "1"]);
    std::thread::sleep(Duration::from_secs(2));
    let (_, _, highlighted) = screenshot(&display);
    xdo(&display, &["mousemove", "--window", &window_id, "4", "4"]);
    xdo(&display, &["click", "1"]);
    std::thread::sleep(Duration::from_secs(2));
    let (_, _, cleared) = screenshot(&display);
    // E: the error heat map colours the box by its error (well within its
    // tolerance: the blue end).
    xdo(&display, &["windowfocus", "--sync", &window_id]);
    xdo(&display, &["key", "e"]);
    std::thread::sleep(Duration::from_secs(2));
    let (_, _, heat) = screenshot(&display);
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(status.success(), "{status}\n{out}\n{err}");
    let lines: Vec<&str> = out.lines().filter(|l| l.starts_with("selected:")).collect();
    assert_eq!(
        lines,
        ["selected: #0/#1 (slot 1)", "selected: nothing"],
        "{out}\n{err}"
    );
    let report = out
        .lines()
        .find(|l| l.starts_with("  GPU error:"))
        .unwrap_or_else(|| panic!("a report of the selection:\n{out}"));
    let ratio: f64 = report
        .rsplit(": ")
        .next()
        .and_then(|r| r.split(' ').next())
        .and_then(|r| r.parse().ok())
        .unwrap_or_else(|| panic!("{report}"));
    assert!(
        ratio < 1.0,
        "the Box's GPU error is within its tolerance: {report}"
    );
    assert!(
        out.contains("  world, GPU: ") && out.contains("    rotation: quaternion"),
        "{out}"
    );
    // The highlight tints the box; clearing the selection restores it.
    let (.., changed) = analyse(&before, &highlighted, w);
    let (.., restored) = analyse(&before, &cleared, w);
    assert!(
        changed > 0.01,
        "the highlight changed {:.3} % of the pixels",
        changed * 100.0
    );
    assert!(
        restored < 0.002,
        "{:.3} % of the pixels differ after clearing",
        restored * 100.0
    );
    let (.., heated) = analyse(&cleared, &heat, w);
    assert!(
        heated > 0.01,
        "the heat map changed {:.3} % of the pixels",
        heated * 100.0
    );
    assert!(out.contains("error heat map: on"), "{out}");
    if !orrery::gpu::validation_layer_optional() || err.contains("validation:") {
        assert!(common::validated(&err), "{err}");
    }
}

/// The panels: a drag along the timeline seeks (and says where), a click
/// on the scene between the panels still selects (but not the one that
/// closes an open combo box), a node chosen in the hierarchy is selected
/// the same way, `U` hides them (the picture changes) and shows them
/// again, and the selection's report follows the time as it plays.
#[test]
fn the_panels_scrub_the_timeline_select_and_hide() {
    if !window_tests_run("window panels") {
        return;
    }
    let (_xvfb, display) = xvfb("1280x800x24");
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf"
    );
    let mut app = spawn_orrery(
        &display,
        &[
            "--validation",
            "view",
            scene,
            "--size",
            "1280x720",
            "--quit-after",
            "90",
        ],
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(2));
    let xdo = |args: &[&str]| xdo(&display, args);
    let at = |x: u32, y: u32| {
        xdo(&[
            "mousemove",
            "--window",
            &window_id,
            &x.to_string(),
            &y.to_string(),
        ])
    };
    xdo(&["windowfocus", "--sync", &window_id]);
    // Space pauses, so the time the drag leaves is the time shown after.
    xdo(&["key", "space"]);
    // The scrubber spans the bottom panel (x 8 to 1272 of 1280, y 688):
    // from x 100 to x 640, about half of the clip's 3.708 s.
    at(100, 688);
    xdo(&["mousedown", "1"]);
    for x in (150..=640).step_by(70) {
        at(x, 688);
        std::thread::sleep(Duration::from_millis(40));
    }
    xdo(&["mouseup", "1"]);
    std::thread::sleep(Duration::from_secs(1));
    // The trackball's combo box (View panel) opened: the click on the
    // scene that closes its list selects nothing.
    at(180, 74);
    xdo(&["click", "1"]);
    std::thread::sleep(Duration::from_secs(1));
    at(640, 300);
    xdo(&["click", "1"]);
    std::thread::sleep(Duration::from_secs(1));
    // The Box in the middle of the scene, between the panels.
    xdo(&["click", "1"]);
    std::thread::sleep(Duration::from_secs(2));
    // The hierarchy's first row (the root, slot 0), under its search field.
    at(60, 201);
    xdo(&["click", "1"]);
    std::thread::sleep(Duration::from_secs(2));
    at(640, 400);
    let (w, _, shown) = screenshot(&display);
    xdo(&["key", "u"]);
    std::thread::sleep(Duration::from_secs(1));
    let (_, _, hidden) = screenshot(&display);
    xdo(&["key", "u"]);
    std::thread::sleep(Duration::from_secs(1));
    // Playing again: the selection's report follows the shown time.
    xdo(&["key", "space"]);
    std::thread::sleep(Duration::from_millis(1500));
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(status.success(), "{status}\n{out}\n{err}");
    let seek: f64 = out
        .lines()
        .filter_map(|l| l.strip_prefix("timeline: t = "))
        .filter_map(|l| l.strip_suffix(" s")?.parse().ok())
        .next_back()
        .unwrap_or_else(|| panic!("a `timeline: t = ` line:\n{out}\n{err}"));
    let expected = (640.0 - 8.0) / 1264.0 * 3.708;
    assert!(
        (seek - expected).abs() < 0.25,
        "the drag to x 640 seeks to {seek} s, expected about {expected:.3} s"
    );
    let selected: Vec<&str> = out.lines().filter(|l| l.starts_with("selected:")).collect();
    assert_eq!(
        selected.len(),
        2,
        "a click on the Box and one on the hierarchy's root (the click that closed the combo box selects nothing):\n{out}"
    );
    let refreshes: u64 = out
        .lines()
        .find_map(|l| l.strip_prefix("selection: its report recomputed "))
        .and_then(|l| l.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("a `selection: its report recomputed` line:\n{out}"));
    assert!(
        refreshes >= 2,
        "1.5 s of playback recomputed the selection's report {refreshes} times"
    );
    assert!(
        selected[0].starts_with("selected: #") && selected[1] == "selected: #3 (slot 0)",
        "{selected:?}"
    );
    assert!(
        out.contains("panels: hidden") && out.contains("panels: shown"),
        "{out}"
    );
    // The panels cover both sides and the bottom: hiding them changes much
    // of the picture.
    let (.., changed) = analyse(&shown, &hidden, w);
    assert!(
        changed > 0.2,
        "hiding the panels changed {:.1} % of the pixels",
        changed * 100.0
    );
    assert!(
        out.contains("panels: ") && out.contains(" ms of CPU a frame"),
        "{out}"
    );
    if !orrery::gpu::validation_layer_optional() || err.contains("validation:") {
        assert!(common::validated(&err), "{err}");
    }
}

/// A scene without meshes (two bones walking, with blended layers and
/// root motion) plays in the window: it exits by itself after 3 s with
/// no validation error (the cull's counter copy was a zero-sized
/// `vkCmdCopyBuffer` before, one error a frame).
#[test]
fn a_scene_without_meshes_plays_blended_root_motion() {
    if !window_tests_run("window without meshes") {
        return;
    }
    let (_xvfb, display) = xvfb("640x480x24");
    let dir = std::env::temp_dir().join(format!("orrery-bones-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("walker.ron");
    std::fs::write(
        &file,
        r#"(
    nodes: [
        (name: "body", children: ["leg"]),
        (name: "leg", translation: (0, -1, 0)),
    ],
    roots: ["body"],
    clips: [(
        name: "stride",
        wrap: Loop,
        channels: [
            (node: "body", translation: Linear([(0, (0, 0, 0)), (1, (0, 0, 2))])),
            (node: "leg", rotation: Linear([
                (0, AxisAngle(axis: (1, 0, 0), degrees: -20)),
                (0.5, AxisAngle(axis: (1, 0, 0), degrees: 20)),
                (1, AxisAngle(axis: (1, 0, 0), degrees: -20)),
            ])),
        ],
    )],
)"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_orrery"))
        .args([
            "--validation",
            "view",
            file.to_str().unwrap(),
            "--size",
            "320x240",
        ])
        .args(["--root-motion", "--blend", "stride:0.5,stride:0.5@0.3"])
        .args(["--quit-after", "3"])
        .env("DISPLAY", &display)
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{}\n{o}\n{e}", out.status);
    assert!(e.contains("validation: 0 errors"), "{o}\n{e}");
}

/// `view --camera gltf:Ortho` looks through the file's orthographic camera
/// (a screenshot shows the cube where its xmag and ymag put it); a drag
/// hands the pose to the trackball.
#[test]
fn the_window_looks_through_a_gltf_camera_until_a_drag() {
    if !window_tests_run("window glTF camera") {
        return;
    }
    let (_xvfb, display) = xvfb("800x600x24");
    let dir = std::env::temp_dir().join(format!("orrery-camshot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/cameras/cameras.gltf"
    );
    let mut app = Kill(
        Command::new(env!("CARGO_BIN_EXE_orrery"))
            .args(["--validation", "view", scene, "--size", "300x200"])
            .args(["--camera", "gltf:Ortho", "--no-ui", "--quit-after", "60"])
            .env("DISPLAY", &display)
            .env_remove("WAYLAND_DISPLAY")
            .current_dir(&dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(1));
    xdo(&display, &["windowfocus", "--sync", &window_id]);
    xdo(&display, &["key", "p"]);
    let png = dir.join("orrery-screenshot-1.png");
    let t0 = Instant::now();
    while !png.exists() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(100));
    }
    xdo(
        &display,
        &["mousemove", "--window", &window_id, "150", "100"],
    );
    xdo(&display, &["mousedown", "1"]);
    xdo(
        &display,
        &["mousemove", "--window", &window_id, "200", "120"],
    );
    xdo(&display, &["mouseup", "1"]);
    std::thread::sleep(Duration::from_millis(500));
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(status.success(), "{status}\n{out}\n{err}");
    assert!(common::validated(&err), "{err}");
    assert!(
        out.contains("camera 1 \"Ortho\": orthographic, xmag 2, ymag 1"),
        "{out}"
    );
    assert!(
        out.contains("camera: the orbit camera, from the scene camera's pose"),
        "the drag hands the camera to the trackball: {out}"
    );
    let mut reader = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png).expect("the screenshot"),
    ))
    .read_info()
    .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let n = info.color_type.samples();
    let b = common::red_box(&buf, n, info.width as usize, info.height as usize);
    // The top face, 1 × 1: 75 × 100 pixels of 300 × 200 (xmag 2, ymag 1).
    let want = [112.5, 50.0, 187.5, 150.0];
    let off = b
        .iter()
        .zip(&want)
        .map(|(a, w)| (a - w).abs())
        .fold(0.0, f64::max);
    assert!(
        off <= 1.5,
        "the cube spans {b:?}, the lens puts it at {want:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `K` draws the Fox's skeleton over it (its 24 joints, bones in cyan)
/// from the GPU's worlds; a click on a joint's dot selects that joint. `S`
/// turns the skin-drawn pass off and on: the same picture either way.
#[test]
fn k_shows_the_skeleton_and_a_click_on_a_joint_selects_it() {
    if !window_tests_run("window skeleton") {
        return;
    }
    let (_xvfb, display) = xvfb("800x600x24");
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb"
    );
    let mut app = spawn_orrery(
        &display,
        &[
            "--validation",
            "view",
            scene,
            "--animation",
            "none",
            "--no-ui",
            "--size",
            "640x480",
            "--quit-after",
            "60",
        ],
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(2));
    let (w, _, before) = screenshot(&display);
    xdo(&display, &["windowfocus", "--sync", &window_id]);
    xdo(&display, &["key", "k"]);
    std::thread::sleep(Duration::from_secs(2));
    let (_, _, shown) = screenshot(&display);
    let px = |img: &[u8], x: usize, y: usize| {
        let i = 3 * (y * w as usize + x);
        (img[i], img[i + 1], img[i + 2])
    };
    let cyan = |(r, g, b): (u8, u8, u8)| r < 150 && g > 200 && b > 220;
    let count = |img: &[u8]| {
        (0..480)
            .flat_map(|y| (0..640).map(move |x| (x, y)))
            .filter(|&(x, y)| cyan(px(img, x, y)))
            .count()
    };
    let (cyan_before, cyan_shown) = (count(&before), count(&shown));
    assert!(
        cyan_before < 20 && cyan_shown > 200,
        "bone-coloured pixels: {cyan_before} before K, {cyan_shown} after"
    );
    // A joint: a white dot with a bone beside it.
    let joint = (4..476)
        .flat_map(|y| (4..636).map(move |x| (x, y)))
        .find(|&(x, y)| {
            let (r, g, b) = px(&shown, x, y);
            r > 245
                && g > 245
                && b > 245
                && (0..9).any(|k| cyan(px(&shown, x + k / 3 * 3 - 3, y + k % 3 * 3 - 3)))
        })
        .expect("a joint's dot beside a bone");
    xdo(
        &display,
        &[
            "mousemove",
            "--window",
            &window_id,
            &joint.0.to_string(),
            &joint.1.to_string(),
        ],
    );
    xdo(&display, &["click", "1"]);
    std::thread::sleep(Duration::from_secs(2));
    let (_, _, selected_shot) = screenshot(&display);
    xdo(&display, &["key", "s"]);
    std::thread::sleep(Duration::from_secs(2));
    let (_, _, in_shader) = screenshot(&display);
    xdo(&display, &["key", "s"]);
    std::thread::sleep(Duration::from_secs(1));
    let differ = (selected_shot.iter().zip(&in_shader))
        .filter(|(a, b)| a.abs_diff(**b) > 24)
        .count();
    assert!(
        differ < 30,
        "{differ} channels differ between the skin-drawn pass and the vertex shader's blend"
    );
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(status.success(), "{status}\n{out}\n{err}");
    assert!(common::validated(&err), "{err}");
    assert!(out.contains("skeleton: 24 joints"), "{out}");
    let toggles: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("skinning: "))
        .collect();
    assert_eq!(
        toggles,
        [
            "skinning: every drawn vertex in the vertex shader",
            "skinning: each drawn distinct vertex once (the skin-drawn pass)"
        ],
        "{out}"
    );
    let selected = out
        .lines()
        .find(|l| l.starts_with("selected:"))
        .unwrap_or_else(|| panic!("a click at {joint:?} selects a joint:\n{out}"));
    assert!(selected.contains("b_"), "a Fox joint (b_…): {selected}");
}

/// `view --watch` reopens the scene when its file changes, keeping the
/// camera (here the file's orthographic one) and the time: a red cube
/// turned green is drawn green; a file that no longer parses leaves the
/// `tests/data/cameras/cameras.gltf` (a red cube), and the same file with
/// the cube green.
fn red_and_green_cubes() -> (String, String) {
    let red = std::fs::read_to_string(common::repo("tests/data/cameras/cameras.gltf")).unwrap();
    let green = red.replace(
        "\"baseColorFactor\": [\n     1,\n     0,\n     0,",
        "\"baseColorFactor\": [\n     0,\n     1,\n     0,",
    );
    assert_ne!(green, red, "the file's colour edited");
    (red, green)
}

/// green cube on screen, the error on stderr.
#[test]
fn watch_reopens_a_changed_file_and_keeps_the_last_good_scene() {
    if !window_tests_run("window --watch") {
        return;
    }
    let (_xvfb, display) = xvfb("800x600x24");
    let dir = std::env::temp_dir().join(format!("orrery-watch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("cube.gltf");
    let (red, green) = red_and_green_cubes();
    std::fs::write(&file, &red).unwrap();
    let mut app = spawn_orrery(
        &display,
        &[
            "--validation",
            "view",
            file.to_str().unwrap(),
            "--watch",
            "--camera",
            "gltf:Ortho",
            "--no-ui",
            "--size",
            "300x200",
            "--quit-after",
            "60",
        ],
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(2));
    // Pixels of the cube's top face (75 × 100 at the centre), by colour.
    let (w, _, before) = screenshot(&display);
    let share =
        |img: &[u8], c: usize| strong_pixels(img, w, (120..180, 60..140), c) as f64 / (80.0 * 60.0);
    assert!(
        share(&before, 0) > 0.95,
        "red before: {}",
        share(&before, 0)
    );
    std::fs::write(&file, &green).unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let (_, _, after) = screenshot(&display);
    std::fs::write(&file, "{ not json").unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let (_, _, broken) = screenshot(&display);
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(status.success(), "{status}\n{out}\n{err}");
    assert!(common::validated(&err), "{err}");
    assert!(
        share(&after, 1) > 0.95,
        "green after the edit: {}\n{out}",
        share(&after, 1)
    );
    assert!(
        share(&broken, 1) > 0.95,
        "still green with the file broken: {}",
        share(&broken, 1)
    );
    assert_eq!(out.matches("watch: ").count(), 2, "{out}");
    assert!(
        out.contains("opened ") && out.contains("cube.gltf (scene 0 of 1): 4 nodes, 1 clips"),
        "{out}"
    );
    assert!(
        err.contains("cube.gltf: invalid glTF") && err.contains("the last good scene stays"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The Python that has python3-xlib: Debian's (a pyenv or venv `python3`
/// first on the PATH may not see it).
fn python_with_xlib() -> String {
    for p in ["/usr/bin/python3", "python3"] {
        let ok = Command::new(p)
            .args(["-c", "import Xlib"])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return p.to_string();
        }
    }
    panic!(
        "the drop test needs python3-xlib (`apt-get install python3-xlib`), or set ORRERY_SKIP_WINDOW_TESTS=1"
    );
}

/// A file dropped on the window opens (XDND, as a file manager drops:
/// `tests/xdnd_drop.py`): a red cube's window shows the dropped green one;
/// a dropped file of another kind is named on stderr and changes nothing.
#[test]
fn a_dropped_file_opens_in_the_window() {
    if !window_tests_run("window drop") {
        return;
    }
    let python = python_with_xlib();
    let (_xvfb, display) = xvfb("800x600x24");
    let dir = std::env::temp_dir().join(format!("orrery-drop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (red, green) = red_and_green_cubes();
    let (red_file, green_file, notes) = (
        dir.join("red.gltf"),
        dir.join("green.gltf"),
        dir.join("notes.txt"),
    );
    std::fs::write(&red_file, &red).unwrap();
    std::fs::write(&green_file, &green).unwrap();
    std::fs::write(&notes, "not a scene\n").unwrap();
    let mut app = spawn_orrery(
        &display,
        &[
            "--validation",
            "view",
            red_file.to_str().unwrap(),
            "--no-ui",
            "--size",
            "300x200",
            "--quit-after",
            "60",
        ],
    );
    let window_id = wait_for_window(&display, &mut app);
    std::thread::sleep(Duration::from_secs(2));
    // Strongly red and strongly green pixels of the window (top left).
    let counts = |img: &[u8], w: u32| {
        let window = (0..300, 0..200);
        (
            strong_pixels(img, w, window.clone(), 0),
            strong_pixels(img, w, window, 1),
        )
    };
    let drop = |file: &std::path::Path| {
        let o = Command::new(&python)
            .args([
                common::repo("tests/xdnd_drop.py").to_str().unwrap(),
                &window_id,
                file.to_str().unwrap(),
            ])
            .env("DISPLAY", &display)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "dropping {}: {}",
            file.display(),
            String::from_utf8_lossy(&o.stderr)
        );
    };
    let (w, _, before) = screenshot(&display);
    drop(&green_file);
    std::thread::sleep(Duration::from_secs(3));
    let (_, _, after) = screenshot(&display);
    drop(&notes);
    std::thread::sleep(Duration::from_secs(1));
    let (_, _, last) = screenshot(&display);
    let (status, out, err) = escape_and_wait(&display, &window_id, &mut app);
    assert!(status.success(), "{status}\n{out}\n{err}");
    assert!(common::validated(&err), "{err}");
    let (b, a, l) = (counts(&before, w), counts(&after, w), counts(&last, w));
    assert!(
        b.0 > 2000 && b.1 == 0,
        "red before the drop: (red, green) pixels {b:?}"
    );
    assert!(a.1 > 2000 && a.0 == 0, "green after it: {a:?}");
    assert!(
        l.0 == 0 && l.1.abs_diff(a.1) * 10 < a.1,
        "still green after the text file: {l:?} against {a:?}"
    );
    assert!(
        out.contains("opened ") && out.contains("green.gltf (scene 0 of 1)"),
        "{out}"
    );
    assert!(
        err.contains("notes.txt: not a .gltf, .glb or .ron file"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Pixels of an RGB screenshot `w` wide in `(xs, ys)` strongly of channel
/// `c`: brighter than 60 and than three times either other channel.
fn strong_pixels(
    img: &[u8],
    w: u32,
    (xs, ys): (std::ops::Range<usize>, std::ops::Range<usize>),
    c: usize,
) -> usize {
    let mut n = 0;
    for y in ys {
        for x in xs.clone() {
            let p = &img[3 * (y * w as usize + x)..];
            let others = (0..3)
                .filter(|&k| k != c)
                .map(|k| p[k] as u32)
                .max()
                .unwrap();
            n += (p[c] > 60 && p[c] as u32 > 3 * others) as usize;
        }
    }
    n
}
