//! Hand-written SVG line plots for the report (`html_report.rs` writes them as files and inline).
//!
//! A plot has a fixed number of pixel columns; samples are binned into them as they are streamed
//! in (the maximum per column, or the last value for states), so a plot of a ten-lap run costs the
//! same memory as one of a lap and spikes are never lost to decimation. No dependencies: the
//! plots are a few hundred lines of SVG text each.

use std::fmt::Write as _;

/// Plot width, pixels.
pub const WIDTH_PX: f64 = 880.0;
/// Plot height, pixels.
pub const HEIGHT_PX: f64 = 230.0;
/// Margins: left, right, top, bottom (pixels).
const MARGIN_PX: (f64, f64, f64, f64) = (64.0, 128.0, 26.0, 34.0);
/// Columns of the plot area (one sample per column and series).
pub const COLUMNS: usize = 688; // WIDTH_PX - left - right margins

/// How samples falling into one column combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Combine {
    /// The largest (limits, errors, step times: the spike is what matters).
    Max,
    /// The last (states, drawn as steps).
    Last,
}

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// CSS colour.
    pub color: &'static str,
    columns: Vec<Option<f64>>,
}

/// A horizontal reference line (a limit).
#[derive(Debug, Clone)]
pub struct Reference {
    /// Legend text, e.g. "limit 10".
    pub name: String,
    /// Its value.
    pub value: f64,
}

/// A time plot being filled.
#[derive(Debug, Clone)]
pub struct Plot {
    /// File stem and element id, e.g. "speed".
    pub id: &'static str,
    /// Title.
    pub title: String,
    /// Y-axis unit, e.g. "m/s".
    pub unit: &'static str,
    /// The lines.
    pub series: Vec<Series>,
    /// Limits drawn as dashed lines.
    pub references: Vec<Reference>,
    /// Categorical y labels (value 0, 1, ...) instead of numbers; the lines are drawn as steps.
    pub categories: Vec<String>,
    combine: Combine,
    duration_s: f64,
}

impl Plot {
    /// An empty plot of `duration_s` of simulated time.
    #[must_use]
    pub fn new(id: &'static str, title: &str, unit: &'static str, duration_s: f64, combine: Combine) -> Self {
        Self {
            id,
            title: title.to_owned(),
            unit,
            series: Vec::new(),
            references: Vec::new(),
            categories: Vec::new(),
            combine,
            duration_s: duration_s.max(1e-3),
        }
    }

    /// Adds a line.
    #[must_use]
    pub fn with_series(mut self, name: &str, color: &'static str) -> Self {
        self.series.push(Series { name: name.to_owned(), color, columns: vec![None; COLUMNS] });
        self
    }

    /// Adds a limit.
    #[must_use]
    pub fn with_reference(mut self, name: &str, value: f64) -> Self {
        self.references.push(Reference { name: name.to_owned(), value });
        self
    }

    /// Uses category names on the y axis.
    #[must_use]
    pub fn with_categories(mut self, categories: impl IntoIterator<Item = String>) -> Self {
        self.categories = categories.into_iter().collect();
        self
    }

    /// Adds the sample `value` of series `index` at `t_s`.
    pub fn add(&mut self, index: usize, t_s: f64, value: f64) {
        if !value.is_finite() || !t_s.is_finite() {
            return;
        }
        let column = ((t_s / self.duration_s) * COLUMNS as f64).floor().clamp(0.0, (COLUMNS - 1) as f64) as usize;
        let combine = self.combine;
        if let Some(series) = self.series.get_mut(index) {
            let slot = &mut series.columns[column];
            *slot = Some(match (combine, *slot) {
                (Combine::Max, Some(previous)) => previous.max(value),
                _ => value,
            });
        }
    }

    fn y_max(&self) -> f64 {
        if !self.categories.is_empty() {
            return (self.categories.len() as f64 - 1.0).max(1.0);
        }
        let data = self.series.iter().flat_map(|s| s.columns.iter().flatten().copied()).fold(0.0f64, f64::max);
        let limits = self.references.iter().map(|r| r.value).fold(0.0f64, f64::max);
        let top = data.max(limits * 1.1);
        if top > 0.0 { top * 1.05 } else { 1.0 }
    }

    /// The plot as a standalone SVG document. `data-t0`, `data-t1`, `data-x0` and `data-x1` on
    /// the root element map simulated time to x, so the report's script can draw a time cursor.
    #[must_use]
    pub fn to_svg(&self) -> String {
        let (left, right, top, bottom) = MARGIN_PX;
        let plot_w = WIDTH_PX - left - right;
        let plot_h = HEIGHT_PX - top - bottom;
        let y_max = self.y_max();
        let x_of = |t: f64| left + t / self.duration_s * plot_w;
        let y_of = |v: f64| top + plot_h - (v / y_max).clamp(-0.02, 1.02) * plot_h;
        let mut svg = String::with_capacity(32 * 1024);
        let _ = write!(
            svg,
            r#"<svg xmlns="http://www.w3.org/2000/svg" id="plot-{id}" class="plot" width="{WIDTH_PX}" height="{HEIGHT_PX}" viewBox="0 0 {WIDTH_PX} {HEIGHT_PX}" data-t0="0" data-t1="{t1:.3}" data-x0="{left}" data-x1="{x1}" font-family="sans-serif" font-size="11">"#,
            id = self.id,
            t1 = self.duration_s,
            x1 = left + plot_w,
        );
        let _ = write!(
            svg,
            r##"<rect width="100%" height="100%" fill="#ffffff"/><text x="{left}" y="16" font-size="13" font-weight="bold">{}</text>"##,
            escape(&self.title)
        );
        // Grid and y labels.
        if self.categories.is_empty() {
            for tick in nice_ticks(y_max, 5) {
                let y = y_of(tick);
                let _ = write!(
                    svg,
                    r##"<line x1="{left}" x2="{x2}" y1="{y:.1}" y2="{y:.1}" stroke="#e3e3e3"/><text x="{lx}" y="{ty:.1}" text-anchor="end">{}</text>"##,
                    format_tick(tick),
                    x2 = left + plot_w,
                    lx = left - 6.0,
                    ty = y + 4.0,
                );
            }
            let _ = write!(
                svg,
                r#"<text x="14" y="{cy:.1}" transform="rotate(-90 14 {cy:.1})" text-anchor="middle">{}</text>"#,
                escape(self.unit),
                cy = top + plot_h / 2.0,
            );
        } else {
            for (k, name) in self.categories.iter().enumerate() {
                let y = y_of(k as f64);
                let _ = write!(
                    svg,
                    r##"<line x1="{left}" x2="{x2}" y1="{y:.1}" y2="{y:.1}" stroke="#e3e3e3"/><text x="{lx}" y="{ty:.1}" text-anchor="end" font-size="9">{}</text>"##,
                    escape(&short_state(name)),
                    x2 = left + plot_w,
                    lx = left - 4.0,
                    ty = y + 3.0,
                );
            }
        }
        // X axis.
        for tick in nice_ticks(self.duration_s, 8) {
            let x = x_of(tick);
            let _ = write!(
                svg,
                r##"<line x1="{x:.1}" x2="{x:.1}" y1="{top}" y2="{yb}" stroke="#f0f0f0"/><text x="{x:.1}" y="{ty}" text-anchor="middle">{}</text>"##,
                format_tick(tick),
                yb = top + plot_h,
                ty = top + plot_h + 14.0,
            );
        }
        let _ = write!(
            svg,
            r##"<text x="{x}" y="{y}" text-anchor="end">simulated time, s</text><rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#999"/>"##,
            x = left + plot_w,
            y = HEIGHT_PX - 4.0,
        );
        // Limits.
        let mut legend_y = top + 10.0;
        let legend_x = left + plot_w + 10.0;
        for reference in &self.references {
            let y = y_of(reference.value);
            let _ = write!(
                svg,
                r##"<line x1="{left}" x2="{x2}" y1="{y:.1}" y2="{y:.1}" stroke="#c00" stroke-dasharray="6 4" stroke-width="1.2"/><line x1="{legend_x}" x2="{lx2}" y1="{legend_y}" y2="{legend_y}" stroke="#c00" stroke-dasharray="6 4"/><text x="{tx}" y="{ty}">{}</text>"##,
                escape(&reference.name),
                x2 = left + plot_w,
                lx2 = legend_x + 18.0,
                tx = legend_x + 22.0,
                ty = legend_y + 4.0,
            );
            legend_y += 16.0;
        }
        // Lines.
        for series in &self.series {
            let mut path = String::new();
            let mut pen_down = false;
            let column_w = plot_w / COLUMNS as f64;
            let mut last_y: Option<f64> = None;
            let mut last_column = 0;
            // Columns without a sample are bridged when the gap is under a second of simulated
            // time (short runs have fewer samples than columns); longer gaps lift the pen.
            let max_gap = ((COLUMNS as f64 / self.duration_s).ceil() as usize).max(2);
            for (column, value) in series.columns.iter().enumerate() {
                let x = left + (column as f64 + 0.5) * column_w;
                if let Some(value) = value {
                    let y = y_of(*value);
                    if pen_down && self.combine == Combine::Max && column - last_column > max_gap {
                        pen_down = false;
                    }
                    last_column = column;
                    if !pen_down {
                        let _ = write!(path, "M{x:.1} {y:.1}");
                        pen_down = true;
                    } else if self.combine == Combine::Last && last_y != Some(y) {
                        let _ = write!(path, "H{x:.1}V{y:.1}");
                    } else {
                        let _ = write!(path, "L{x:.1} {y:.1}");
                    }
                    last_y = Some(y);
                }
            }
            if self.combine == Combine::Last && pen_down {
                let _ = write!(path, "H{:.1}", left + plot_w);
            }
            let _ = write!(
                svg,
                r#"<path d="{path}" fill="none" stroke="{color}" stroke-width="1.3" stroke-linejoin="round"/><line x1="{legend_x}" x2="{lx2}" y1="{legend_y}" y2="{legend_y}" stroke="{color}" stroke-width="2"/><text x="{tx}" y="{ty}">{}</text>"#,
                escape(&series.name),
                color = series.color,
                lx2 = legend_x + 18.0,
                tx = legend_x + 22.0,
                ty = legend_y + 4.0,
            );
            legend_y += 16.0;
        }
        svg.push_str("</svg>");
        svg
    }
}

/// "PrepareLaneChangeLeft" -> "Prep. LC left" (the y labels are narrow).
fn short_state(name: &str) -> String {
    name.replace("PrepareLaneChange", "Prep. LC ")
        .replace("LaneChange", "LC ")
        .replace("KeepLane", "Keep lane")
        .replace("Left", "left")
        .replace("Right", "right")
}

/// Round tick values from 0 to at most `max`, about `count` of them.
fn nice_ticks(max: f64, count: usize) -> Vec<f64> {
    if !(max > 0.0) || !max.is_finite() {
        return vec![0.0];
    }
    let raw = max / count as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * magnitude).find(|s| *s >= raw).unwrap_or(10.0 * magnitude);
    (0..).map(|k| f64::from(k) * step).take_while(|t| *t <= max * (1.0 + 1e-9)).take(50).collect()
}

fn format_tick(value: f64) -> String {
    if value == value.round() && value.abs() < 1e9 {
        format!("{value:.0}")
    } else if (value * 10.0).round() == value * 10.0 {
        format!("{value:.1}")
    } else {
        format!("{value:.2}")
    }
}

/// Escapes text for SVG and HTML.
#[must_use]
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_binned_by_column_and_spikes_survive() {
        let mut plot = Plot::new("jerk", "Jerk", "m/s^3", 100.0, Combine::Max).with_series("jerk", "#000");
        for k in 0..100_000 {
            let t = f64::from(k) * 0.001;
            plot.add(0, t, if k == 50_000 { 42.0 } else { 1.0 });
        }
        assert_eq!(plot.series[0].columns.iter().flatten().count(), COLUMNS);
        assert_eq!(plot.series[0].columns.iter().flatten().copied().fold(0.0, f64::max), 42.0);
        let svg = plot.with_reference("limit 10", 10.0).to_svg();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
        assert!(svg.contains("limit 10") && svg.contains("stroke-dasharray"));
    }

    #[test]
    fn ticks_are_round() {
        assert_eq!(nice_ticks(10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(nice_ticks(0.0, 5), vec![0.0]);
        assert_eq!(nice_ticks(217.0, 8).last(), Some(&200.0));
        assert_eq!(short_state("PrepareLaneChangeLeft"), "Prep. LC left");
    }
}
