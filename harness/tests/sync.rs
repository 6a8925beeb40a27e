//! Sync-timing campaigns with and without a broken trigger line.

use fps_app::setup::Instrument;
use fps_app::sync::{self, SyncOptions};

#[test]
fn spread_is_measured_and_a_broken_line_is_detected() {
    let inst = Instrument::load(None).unwrap();
    let ok = sync::campaign(
        &inst,
        &SyncOptions {
            runs: 12,
            ..SyncOptions::default()
        },
    )
    .unwrap();
    assert_eq!(ok.runs.len(), 12);
    assert!(ok.runs.iter().all(|r| r.started == 1062 && r.missing == 0));
    // The simulated lines and buses spread the starts, but well within the 1 ms budget.
    assert!(ok.worst_us > 0.0 && ok.worst_us < 1000.0, "{}", ok.worst_us);
    assert_eq!(ok.flagged, 0);
    assert_eq!(ok.histogram.iter().sum::<usize>(), 12);
    let svg = harness::sync_svg::histogram(&ok);
    assert!(svg.contains("<rect"));
    // Readable axes: both named, ticks labelled, the threshold in the legend.
    assert!(
        svg.contains(">spread per run (µs)") && svg.contains(">runs</text>"),
        "{svg}"
    );
    assert!(svg.contains(r#"text-anchor="end">0</text>"#), "{svg}");
    assert!(svg.contains("threshold 1000 µs"), "{svg}");
    assert!(svg.contains("<title>"), "bars tell their counts on hover");
    // Runs differ: the trigger jitter is drawn per run.
    assert!(ok.runs.windows(2).any(|w| w[0].spread_us != w[1].spread_us));

    let broken = sync::campaign(
        &inst,
        &SyncOptions {
            runs: 3,
            broken_line: Some(1),
            ..SyncOptions::default()
        },
    )
    .unwrap();
    assert_eq!(broken.flagged, 3);
    assert!(broken.runs.iter().all(|r| r.missing > 0 && r.started > 0));
    // A tight threshold flags every run of a healthy grid too.
    let tight = sync::campaign(
        &inst,
        &SyncOptions {
            runs: 2,
            threshold_us: 1.0,
            ..SyncOptions::default()
        },
    )
    .unwrap();
    assert_eq!(tight.flagged, 2);
    let e = sync::campaign(
        &inst,
        &SyncOptions {
            broken_line: Some(0),
            ..SyncOptions::default()
        },
    )
    .unwrap_err();
    assert!(e.message.contains("gateways 1 and 2"), "{e}");
}

#[test]
fn the_real_time_variant_times_the_process_itself() {
    let inst = Instrument::of(focal_plane::grid::moons_like().central(450)).unwrap();
    let rt = fps_app::observe::real_time_runtime().unwrap();
    let ok = rt
        .block_on(sync::campaign_real_time(
            &inst,
            &SyncOptions {
                runs: 3,
                threshold_us: 1e6,
                ..SyncOptions::default()
            },
        ))
        .unwrap();
    assert!(
        ok.runs.iter().all(|r| r.started == 450 && r.missing == 0),
        "{:?}",
        ok.runs
    );
    // The wall-clock spread is real: the process handles the starts one after another.
    assert!(ok.worst_us > 0.0);
    assert_eq!(ok.flagged, 0);
}
