//! `power.svg` / `power.png`: measured (with 1σ error bars), baseline and corrected power vs speed.
//!
//! Text layout needs a TrueType font, found at run time among the usual system locations (DejaVu,
//! Liberation, …); without one the plots are skipped with a warning (the JSON and tables are written).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

use super::Discovery;

const FONT_CANDIDATES: &[&str] = &[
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
pub fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<(), String>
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
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).position(SeriesLabelPosition::UpperLeft).draw().map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Write `power.svg` (and `power.png` when a font is available); returns the files written.
pub fn power_plot(d: &Discovery, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let measured: Vec<(f64, f64)> = d.residuals.rows.iter().map(|r| (r.rev_per_s, r.measured_w)).collect();
    let err: Vec<f64> = d.residuals.rows.iter().map(|r| r.measured_std_w).collect();
    let baseline: Vec<(f64, f64)> = d.residuals.rows.iter().map(|r| (r.rev_per_s, r.simulated_w)).collect();
    let corrected: Vec<(f64, f64)> = d.table.iter().map(|r| (r.rev_per_s, r.corrected_w)).collect();
    let corrected_label = format!("corrected ({})", d.corrected_effects.iter().map(|e| format!("{} = {}", e.name, e.value)).collect::<Vec<_>>().join(", "));
    let mut series = vec![
        Series { label: "measured", color: RGBColor(20, 20, 20), points: measured, err, dashed: false },
        Series { label: "baseline model", color: RGBColor(200, 60, 40), points: baseline, err: vec![], dashed: true },
    ];
    if !corrected.is_empty() {
        series.push(Series { label: &corrected_label, color: RGBColor(30, 100, 200), points: corrected, err: vec![], dashed: false });
    }
    if !ensure_font() {
        return Err(format!("no TrueType font found ({}); plots not written", FONT_CANDIDATES.join(", ")));
    }
    let title = format!("{}: mixing power, verdict {:?}", d.scene, d.verdict.kind);
    let svg = dir.join("power.svg");
    draw(SVGBackend::new(&svg, (900, 600)).into_drawing_area(), &title, "agitator speed [rev/s]", "power [W]", &series)?;
    let png = dir.join("power.png");
    draw(BitMapBackend::new(&png, (900, 600)).into_drawing_area(), &title, "agitator speed [rev/s]", "power [W]", &series)?;
    Ok(vec![svg, png])
}
