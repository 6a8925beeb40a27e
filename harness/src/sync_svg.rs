//! The sync-test histogram as an SVG bar chart (`sync-histogram.svg`): runs per bin of
//! SYNC spread, axes with ticks and labels a person can read at the picture's size, the
//! threshold marked, a legend, and every bar's count on hover.

use std::fmt::Write;

use fps_app::sync::Campaign;

/// Picture size and margins (px).
const W: f64 = 800.0;
const H: f64 = 480.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 100.0;
const BOTTOM: f64 = 70.0;
/// Bar and threshold colours.
const BAR: &str = "#4060c0";
const THRESHOLD: &str = "#d00000";

/// A round step for about `ticks` ticks up to `max`: 1, 2 or 5 × 10ⁿ.
fn step(max: f64, ticks: f64) -> f64 {
    let raw = (max / ticks).max(1e-9);
    let e = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * e)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * e)
}

/// The chart.
pub fn histogram(c: &Campaign) -> String {
    let bins = c.histogram.len().max(1) as f64;
    let top = c.histogram.iter().copied().max().unwrap_or(1).max(1) as f64;
    let (pw, ph) = (W - LEFT - RIGHT, H - TOP - BOTTOM);
    let bw = pw / bins;
    let span_us = bins * c.bin_us;
    let x_of = |us: f64| LEFT + pw * (us / span_us).min(1.0);
    let y_of = |n: f64| TOP + ph * (1.0 - n / top);
    let mut s = String::new();
    let _ = write!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif"><rect width="{W}" height="{H}" fill="white"/><text x="{LEFT}" y="26" font-size="16">SYNC spread of the first step pulses: {} runs of {} FPUs</text><text x="{LEFT}" y="46" font-size="13">worst {:.1} µs, median {:.1} µs, mean {:.1} µs; {} runs flagged</text>"##,
        c.runs.len(),
        c.fpus,
        c.worst_us,
        c.median_us,
        c.mean_us,
        c.flagged
    );
    for (k, &count) in c.histogram.iter().enumerate() {
        let (lo, hi) = (k as f64 * c.bin_us, (k + 1) as f64 * c.bin_us);
        let range = if k + 1 == c.histogram.len() {
            format!("{lo:.1} µs or more")
        } else {
            format!("{lo:.1}–{hi:.1} µs")
        };
        let y = y_of(count as f64);
        let _ = write!(
            s,
            r##"<rect x="{:.1}" y="{y:.1}" width="{:.1}" height="{:.1}" fill="{BAR}"><title>{count} runs with a spread of {range}</title></rect>"##,
            LEFT + k as f64 * bw + 0.05 * bw,
            0.9 * bw,
            TOP + ph - y
        );
    }
    // Axes, ticks and labels.
    let _ = write!(
        s,
        r##"<path d="M{LEFT} {TOP}V{:.1}H{:.1}" fill="none" stroke="#000"/>"##,
        TOP + ph,
        LEFT + pw
    );
    let xs = step(span_us, 8.0);
    let mut us = 0.0;
    while us <= span_us + 1e-9 {
        let x = x_of(us);
        let _ = write!(
            s,
            r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#000"/><text x="{x:.1}" y="{:.1}" font-size="13" text-anchor="middle">{}</text>"##,
            TOP + ph,
            TOP + ph + 5.0,
            TOP + ph + 20.0,
            trim(us)
        );
        us += xs;
    }
    let _ = write!(
        s,
        r##"<text x="{:.1}" y="{:.1}" font-size="14" text-anchor="middle">spread per run (µs): latest minus earliest first step pulse</text>"##,
        LEFT + 0.5 * pw,
        H - 22.0
    );
    let ys = step(top, 5.0).max(1.0);
    let mut n = 0.0;
    while n <= top + 1e-9 {
        let y = y_of(n);
        let _ = write!(
            s,
            r##"<line x1="{:.1}" y1="{y:.1}" x2="{LEFT}" y2="{y:.1}" stroke="#000"/><text x="{:.1}" y="{:.1}" font-size="13" text-anchor="end">{}</text>"##,
            LEFT - 5.0,
            LEFT - 8.0,
            y + 4.0,
            trim(n)
        );
        n += ys;
    }
    let _ = write!(
        s,
        r##"<text x="18" y="{:.1}" font-size="14" text-anchor="middle" transform="rotate(-90 18 {:.1})">runs</text>"##,
        TOP + 0.5 * ph,
        TOP + 0.5 * ph
    );
    // The threshold and the legend.
    let tx = x_of(c.threshold_us);
    let _ = write!(
        s,
        r##"<line x1="{tx:.1}" y1="{TOP}" x2="{tx:.1}" y2="{:.1}" stroke="{THRESHOLD}" stroke-width="2" stroke-dasharray="6 4"><title>threshold {:.0} µs</title></line>"##,
        TOP + ph,
        c.threshold_us
    );
    // Legend: one line under the title, above the plot.
    let (lx, ly) = (LEFT, 66.0);
    let _ = write!(
        s,
        r##"<g font-size="13"><rect x="{lx}" y="{ly}" width="14" height="14" fill="{BAR}"/><text x="{}" y="{}">runs per {:.1} µs bin</text><line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{THRESHOLD}" stroke-width="2" stroke-dasharray="6 4"/><text x="{}" y="{}">threshold {:.0} µs (runs over it are flagged)</text></g></svg>"##,
        lx + 20.0,
        ly + 12.0,
        c.bin_us,
        lx + 220.0,
        ly + 7.0,
        lx + 250.0,
        ly + 7.0,
        lx + 256.0,
        ly + 12.0,
        c.threshold_us
    );
    s
}

/// A tick value without needless decimals.
fn trim(v: f64) -> String {
    let s = format!("{v:.1}");
    s.strip_suffix(".0").map_or(s.clone(), str::to_string)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round() {
        assert_eq!(step(1050.0, 8.0), 200.0);
        assert_eq!(step(7.0, 5.0), 2.0);
        assert_eq!(trim(200.0), "200");
        assert_eq!(trim(2.5), "2.5");
    }
}
