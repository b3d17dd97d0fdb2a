//! Plots with plotters: SVG and PNG of a few series, and `grist plot DIR` for a run's `report.json`
//! (power vs speed with the measured values and error bars; torque vs time per speed).
//!
//! Text layout needs a TrueType font, found at run time among the usual system locations (DejaVu,
//! Liberation, …); without one the plots are skipped with a clear error (JSON and tables are unaffected).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::protocol::report::RunReport;

pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/matplotlib/mpl-data/fonts/ttf/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
];

/// Register a system font for the bitmap backend once; false when none was found.
pub fn ensure_font() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        for path in FONT_CANDIDATES {
            if let Ok(bytes) = std::fs::read(path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// One curve: label, colour, points.
pub struct Series<'a> {
    pub label: &'a str,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
    /// 1σ error bars (same length as points) or empty.
    pub err: Vec<f64>,
    pub dashed: bool,
}

/// Draw series on any plotters backend.
pub fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let ys = series.iter().flat_map(|s| s.points.iter().enumerate().map(|(k, p)| p.1 + s.err.get(k).copied().unwrap_or(0.0)));
    let y1 = ys.fold(0.0f64, f64::max) * 1.1 + 1e-9;
    let pad = 0.05 * (x1 - x0).max(1e-9);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d((x0 - pad)..(x1 + pad), 0.0..y1)
        .map_err(e)?;
    chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw().map_err(e)?;
    for s in series {
        let style = ShapeStyle::from(&s.color).stroke_width(2);
        if s.dashed {
            chart.draw_series(DashedLineSeries::new(s.points.clone(), 8, 5, style)).map_err(e)?;
        } else {
            chart.draw_series(LineSeries::new(s.points.clone(), style)).map_err(e)?;
        }
        let c = s.color;
        chart
            .draw_series(s.points.iter().map(|&(x, y)| Circle::new((x, y), 4, c.filled())))
            .map_err(e)?
            .label(s.label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        if !s.err.is_empty() {
            chart
                .draw_series(s.points.iter().zip(&s.err).map(|(&(x, y), &d)| ErrorBar::new_vertical(x, y - d, y, y + d, c.filled(), 8)))
                .map_err(e)?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Draw `series` to `stem.svg` and `stem.png` in `dir`; returns the files.
pub fn save(dir: &Path, stem: &str, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<Vec<PathBuf>, String> {
    if !ensure_font() {
        return Err(format!("no TrueType font found ({}); plots not written", FONT_CANDIDATES.join(", ")));
    }
    let svg = dir.join(format!("{stem}.svg"));
    draw(SVGBackend::new(&svg, (900, 600)).into_drawing_area(), title, x_label, y_label, series)?;
    let png = dir.join(format!("{stem}.png"));
    draw(BitMapBackend::new(&png, (900, 600)).into_drawing_area(), title, x_label, y_label, series)?;
    Ok(vec![svg, png])
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(30, 100, 200),
    RGBColor(200, 60, 40),
    RGBColor(40, 150, 70),
    RGBColor(150, 60, 170),
    RGBColor(230, 140, 20),
    RGBColor(20, 160, 170),
    RGBColor(120, 120, 120),
    RGBColor(180, 40, 120),
];

/// `grist plot DIR`: read `DIR/report.json` and write `power.svg/png` and `torque.svg/png` beside it.
pub fn plot_run(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let path = dir.join("report.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let r: RunReport = serde_json::from_str(&text).map_err(|e| format!("{} is not a grist run report: {e}", path.display()))?;
    if r.speeds.is_empty() {
        return Err(format!("{}: the report holds no speeds", path.display()));
    }
    let sim: Vec<(f64, f64)> = r.speeds.iter().map(|s| (s.sim.rev_per_s, s.sim.observed_power_w.max(s.sim.power_w))).collect();
    let sim_err: Vec<f64> = r.speeds.iter().map(|s| s.sim.power_std_w.unwrap_or(0.0)).collect();
    let measured: Vec<(f64, f64)> = r.speeds.iter().filter_map(|s| s.measured_power_w.map(|m| (s.sim.rev_per_s, m))).collect();
    let paper: Vec<(f64, f64)> = r.speeds.iter().filter_map(|s| s.paper_simulated_power_w.map(|m| (s.sim.rev_per_s, m))).collect();
    let mut series = vec![Series { label: "grist (± std of window means)", color: PALETTE[0], points: sim, err: sim_err, dashed: false }];
    if !measured.is_empty() {
        series.push(Series { label: "measured", color: RGBColor(20, 20, 20), points: measured, err: vec![], dashed: false });
    }
    if !paper.is_empty() {
        series.push(Series { label: "paper's simulation", color: PALETTE[1], points: paper, err: vec![], dashed: true });
    }
    let mut files = save(dir, "power", &format!("{}: mixing power", r.scene), "agitator speed [rev/s]", "power [W]", &series)?;
    let labels: Vec<String> = r.speeds.iter().map(|s| format!("{} rev/s", s.sim.rev_per_s)).collect();
    let torque: Vec<Series> = r
        .speeds
        .iter()
        .enumerate()
        .map(|(k, s)| Series {
            label: &labels[k],
            color: PALETTE[k % PALETTE.len()],
            // the motor's torque: the particles' torque on the agitator with the sign flipped
            points: s.sim.torque_trace.iter().map(|(t, q)| (*t, -q)).collect(),
            err: vec![],
            dashed: false,
        })
        .collect();
    files.extend(save(
        dir,
        "torque",
        &format!("{}: shaft torque while measuring", r.scene),
        "time since start of measurement [s]",
        "torque [N·m]",
        &torque,
    )?);
    Ok(files)
}
