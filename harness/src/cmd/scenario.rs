//! `fps scenario`: scenario files run through the FPS controller on the simulator, judged.

use std::path::PathBuf;

use fps_app::observe;
use fps_app::report;
use fps_app::scenario;
use gateway_sim::capture::CaptureArgs;

/// `fps scenario`'s options.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Record the run (the simulator's inputs and every frame) for `fps replay`; with
    /// several files, one recording per file named after it in this folder.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write each outcome (NAME.json, FPUs by layout and driver id) into this folder,
    /// and a collision snapshot (NAME-snapshot.svg) where the error named FPUs.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Captures of every CAN frame; with several files, one per file (the file's
    /// name gets the scenario's name: cap.pcapng → cap-pincer.pcapng).
    #[command(flatten)]
    pub capture: CaptureArgs,
    /// Serve a live view of the run in the browser at ADDR (HOST:PORT, or a bare PORT
    /// on 127.0.0.1): the focal plane, FPU states, FPS states, bus load, events. The run
    /// waits for the first browser; in virtual time the page sets its speed (real time
    /// by default, `?speed=0` in the address for as fast as possible).
    #[arg(long, value_name = "ADDR", value_parser = fps_app::address::parse_web)]
    pub web: Option<std::net::SocketAddr>,
}

/// Runs `fps scenario`.
pub fn run(args: Args) -> Result<(), String> {
    let Args {
        files,
        record,
        report: out,
        capture,
        web,
    } = args;
    let web = web.map(|a| crate::web::Web::start(a, true)).transpose()?;
    if let Some(dir) = &out {
        fps_app::report::outputs::check_dir(dir, "--report")?;
    }
    if let Some(r) = &record {
        if files.len() == 1 && r.extension().is_some() {
            fps_app::report::outputs::check_file(r, "--record")?;
        } else {
            fps_app::report::outputs::check_dir(r, "--record")?;
        }
    }
    capture.check()?;
    let runtime = observe::virtual_runtime().map_err(|e| e.to_string())?;
    if let Some(w) = &web {
        w.wait_for_viewer();
    }
    let mut failed = 0;
    for file in &files {
        let (s, text) = fps_app::scenario::check::load(file)?;
        let base = file.parent().unwrap_or(std::path::Path::new("."));
        let stem = file
            .file_stem()
            .map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
        let this_capture = if files.len() > 1 {
            crate::capture_files::per_file(&capture, &stem)
        } else {
            capture.clone()
        };
        let (o, rec) = match runtime.block_on(fps_app::scenario::run::run_with(
            &s,
            &text,
            base,
            record.is_some(),
            &this_capture,
            web.as_ref().map(|w| w as &dyn fps_app::view::View),
        )) {
            Ok(r) => r,
            Err(e) => {
                println!("{}: ERROR — {e}", file.display());
                failed += 1;
                continue;
            }
        };
        println!(
            "{}: {} — move {}{}, {} unknown, recovered {}, {:.1} s virtual",
            file.display(),
            if o.passed() { "PASS" } else { "FAIL" },
            o.result,
            if o.named.is_empty() {
                String::new()
            } else {
                format!(" ({} FPUs named)", o.named.len())
            },
            o.unknown,
            o.recovered,
            o.virtual_s
        );
        for f in &o.failures {
            println!("  expected: {f}");
        }
        if let Some(w) = &web {
            w.note(
                "run",
                format!(
                    "{}: {} — move {}",
                    s.name,
                    if o.passed() { "PASS" } else { "FAIL" },
                    o.result
                ),
            );
        }
        failed += usize::from(!o.passed());
        if this_capture.wanted() {
            println!("  capture written ({})", this_capture.describe());
        }
        if let (Some(r), Some(rec)) = (&record, rec) {
            let path = if files.len() == 1 && r.extension().is_some() {
                r.clone()
            } else {
                std::fs::create_dir_all(r).map_err(|e| format!("{}: {e}", r.display()))?;
                r.join(format!("{stem}.recording.json"))
            };
            let text = serde_json::to_string(&rec).map_err(|e| e.to_string())?;
            std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
            println!(
                "  recorded {} frames to {}",
                rec.frames.len(),
                path.display()
            );
        }
        if let Some(dir) = &out {
            let inst = scenario::instrument(&s, base)?;
            let p = dir.join(format!("{stem}.json"));
            let v = fps_app::scenario::report::json(&inst, &o);
            let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
            fps_app::report::outputs::write(&p, &text)?;
            let mut written = vec![p];
            if !o.named.is_empty() && !o.after_move.is_empty() {
                let title = format!("{}: {}", s.name, o.result);
                let svg = report::snapshot_svg(&inst, &o.after_move, &o.named, &title);
                let p = dir.join(format!("{stem}-snapshot.svg"));
                fps_app::report::outputs::write(&p, &svg)?;
                written.push(p);
            }
            println!("  report: {}", fps_app::report::outputs::listed(&written));
        }
    }
    if let Some(w) = &web {
        w.finish(&format!(
            "{} of {} scenarios passed",
            files.len() - failed,
            files.len()
        ));
    }
    if failed > 0 {
        return Err(format!("{failed} of {} scenarios failed", files.len()));
    }
    Ok(())
}
