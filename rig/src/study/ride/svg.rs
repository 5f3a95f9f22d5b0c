//! Minimal SVG plots for the report (line plots, scatter, bars): self-contained files any
//! browser or Markdown viewer shows, no plotting dependency.

use std::fmt::Write as _;

const W: f64 = 720.0;
const H: f64 = 360.0;
const L: f64 = 70.0;
const R: f64 = 160.0;
const T: f64 = 34.0;
const B: f64 = 46.0;
const COLOURS: [&str; 6] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];

/// One series.
pub struct Series<'a> {
    /// Legend.
    pub name: &'a str,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).abs().max(1e-30);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| span / s <= 6.0).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(t);
        t += step;
    }
    out
}

/// How a plot draws its axes and points.
#[derive(Debug, Clone, Copy, Default)]
pub struct Axes<'a> {
    /// Logarithmic x axis (decades labelled).
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Points instead of lines.
    pub scatter: bool,
    /// Every series' points as × (poles); otherwise ○ and × by turns.
    pub crosses: bool,
    /// Both zero lines in view and drawn (a pole map: the imaginary axis is the stability
    /// boundary).
    pub origin: bool,
    /// An x band shaded, with its label.
    pub shade: Option<(f64, f64, &'a str)>,
}

/// The plotted range (x0, x1, y0, y1) of every finite point (as plotted: log10 on a log axis),
/// y padded by 5 %; a unit range where the data span none; the origin in it with `origin`.
fn bounds(series: &[Series<'_>], a: &Axes<'_>) -> (f64, f64, f64, f64) {
    let (log_x, log_y) = (a.log_x, a.log_y);
    let ty = |y: f64| if log_y { y.max(1e-30).log10() } else { y };
    let tx = |x: f64| if log_x { x.max(1e-30).log10() } else { x };
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_y || *y > 0.0) && (!log_x || *x > 0.0));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        x0 = x0.min(tx(x));
        x1 = x1.max(tx(x));
        y0 = y0.min(ty(y));
        y1 = y1.max(ty(y));
    }
    if a.origin && x0.is_finite() {
        x0 = x0.min(0.0);
        x1 = x1.max(0.0);
        y0 = y0.min(0.0);
        y1 = y1.max(0.0);
        // Room on both sides: the imaginary axis and the fastest pole are not the frame.
        let span = x1 - x0;
        x1 += 0.05 * span;
        x0 -= 0.03 * span;
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 - x0 < 1e-30 {
        x1 = x0 + 1.0;
    }
    if y1 - y0 < 1e-30 {
        y1 = y0 + 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    (x0, x1, y0 - pad, y1 + pad)
}

/// One scatter point of series `k` at (cx, cy): a circle for even series, a cross for odd ones.
fn marker(s: &mut String, k: usize, cx: f64, cy: f64, c: &str) {
    if k.is_multiple_of(2) {
        let _ = write!(s, r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="4" fill="none" stroke="{c}" stroke-width="1.5"/>"#);
    } else {
        let _ = write!(
            s,
            r#"<path d="M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}" stroke="{c}" stroke-width="1.5"/>"#,
            cx - 4.0,
            cy - 4.0,
            cx + 4.0,
            cy + 4.0,
            cx - 4.0,
            cy + 4.0,
            cx + 4.0,
            cy - 4.0
        );
    }
}

/// The x axis of a plot: the shaded band, the ticks (decades and their minor ticks on a log
/// axis) and, with `origin`, both zero lines. `px` maps data x to the picture.
fn x_axis(s: &mut String, a: &Axes<'_>, (x0, x1, y0, y1): (f64, f64, f64, f64), px: &dyn Fn(f64) -> f64) {
    let log_x = a.log_x;
    if let Some((lo, hi, label)) = a.shade {
        let (xa, xb) = (px(lo).max(L), px(hi).min(W - R));
        if xb > xa {
            let _ = write!(
                s,
                r##"<rect x="{xa:.1}" y="{T}" width="{:.1}" height="{}" fill="#fff3c4"/>"##,
                xb - xa,
                H - T - B
            );
            let _ = write!(
                s,
                r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#8a6d00">{}</text>"##,
                (xa + xb) / 2.0,
                T + 14.0,
                esc(label)
            );
        }
    }
    let x_ticks: Vec<(f64, String)> = if log_x {
        ((x0.ceil() as i32)..=(x1.floor() as i32)).map(|d| (10f64.powi(d), fmt_tick(10f64.powi(d)))).collect()
    } else {
        nice_ticks(x0, x1).into_iter().map(|t| (t, fmt_tick(t))).collect()
    };
    for (t, label) in x_ticks {
        let x = px(t);
        let _ = write!(s, r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{T}" stroke="#eee"/>"##, H - B);
        let _ = write!(s, r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle">{label}</text>"#, H - B + 16.0);
    }
    if log_x {
        // Minor ticks at 2..9 of each decade.
        for d in (x0.floor() as i32)..=(x1.ceil() as i32) {
            for m in 2..10 {
                let t = f64::from(m) * 10f64.powi(d);
                if (x0..=x1).contains(&t.log10()) {
                    let x = px(t);
                    let _ = write!(
                        s,
                        r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#444"/>"##,
                        H - B,
                        H - B - 4.0
                    );
                }
            }
        }
    }
    if a.origin {
        let (zx, zy) = (px(0.0), H - B - (0.0 - y0) / (y1 - y0) * (H - T - B));
        let _ = write!(
            s,
            r##"<line x1="{zx:.1}" y1="{:.1}" x2="{zx:.1}" y2="{T}" stroke="#888" stroke-dasharray="4 3"/>"##,
            H - B
        );
        let _ = write!(
            s,
            r##"<line x1="{L}" y1="{zy:.1}" x2="{:.1}" y2="{zy:.1}" stroke="#888" stroke-dasharray="4 3"/>"##,
            W - R
        );
    }
}

/// A plot: lines (or points with `scatter`), optional log y axis.
pub fn plot(title: &str, xlabel: &str, ylabel: &str, series: &[Series<'_>], log_y: bool, scatter: bool) -> String {
    plot_with(title, xlabel, ylabel, series, &Axes { log_y, scatter, ..Default::default() })
}

/// A plot drawn as `a` says.
pub fn plot_with(title: &str, xlabel: &str, ylabel: &str, series: &[Series<'_>], a: &Axes<'_>) -> String {
    let (log_x, log_y, scatter) = (a.log_x, a.log_y, a.scatter);
    let ty = |y: f64| if log_y { y.max(1e-30).log10() } else { y };
    let tx = |x: f64| if log_x { x.max(1e-30).log10() } else { x };
    let (x0, x1, y0, y1) = bounds(series, a);
    let px = |x: f64| L + (tx(x) - x0) / (x1 - x0) * (W - L - R);
    let py = |y: f64| H - B - (ty(y) - y0) / (y1 - y0) * (H - T - B);
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">"#
    );
    let _ = write!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#);
    let _ = write!(
        s,
        r#"<text x="{}" y="20" text-anchor="middle" font-size="14">{}</text>"#,
        (W - R + L) / 2.0,
        esc(title)
    );
    let _ = write!(
        s,
        r##"<rect x="{L}" y="{T}" width="{}" height="{}" fill="none" stroke="#444"/>"##,
        W - L - R,
        H - T - B
    );
    x_axis(&mut s, a, (x0, x1, y0, y1), &px);
    for t in nice_ticks(y0, y1) {
        let y = H - B - (t - y0) / (y1 - y0) * (H - T - B);
        let label = if log_y { format!("1e{}", t as i32) } else { fmt_tick(t) };
        if log_y && (t.fract()).abs() > 1e-9 {
            continue;
        }
        let _ = write!(s, r##"<line x1="{L}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#eee"/>"##, W - R);
        let _ = write!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{label}</text>"#, L - 6.0, y + 4.0);
    }
    let _ = write!(s, r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#, (W - R + L) / 2.0, H - 8.0, esc(xlabel));
    let _ = write!(
        s,
        r#"<text x="16" y="{}" text-anchor="middle" transform="rotate(-90 16 {})">{}</text>"#,
        (H - B + T) / 2.0,
        (H - B + T) / 2.0,
        esc(ylabel)
    );
    for (k, se) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let ok: Vec<(f64, f64)> = se
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_y || *y > 0.0) && (!log_x || *x > 0.0))
            .collect();
        if scatter {
            for (x, y) in &ok {
                marker(&mut s, if a.crosses { 1 } else { k }, px(*x), py(*y), c);
            }
        } else {
            let _ = write!(s, r#"<polyline fill="none" stroke="{c}" stroke-width="1" points=""#);
            for (x, y) in &ok {
                let _ = write!(s, "{:.1},{:.1} ", px(*x), py(*y));
            }
            s.push_str(r#""/>"#);
        }
        let ly = T + 14.0 + 18.0 * k as f64;
        let _ = write!(s, r#"<rect x="{}" y="{}" width="14" height="4" fill="{c}"/>"#, W - R + 10.0, ly - 4.0);
        let _ = write!(s, r#"<text x="{}" y="{ly}">{}</text>"#, W - R + 30.0, esc(se.name));
    }
    s.push_str("</svg>\n");
    s
}

fn fmt_tick(t: f64) -> String {
    let a = t.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e4).contains(&a) {
        format!("{t:.0e}")
    } else {
        let s = format!("{t:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}
