//! Line plots (SVG and PNG) with plotters.

use std::path::Path;

use plotters::prelude::*;

/// One named series of (x, y) points.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Points.
    pub points: &'a [(f64, f64)],
}

/// Errors drawing a plot.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// The file.
    pub path: String,
    /// What failed.
    pub message: String,
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let finite = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in finite {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 - x0 < 1e-12 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                s.points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite()),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(s.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// A unique temporary path beside `path` that keeps its extension (the PNG encoder picks the
/// format from it).
fn temp_with_extension(path: &Path) -> std::path::PathBuf {
    let tmp = super::run_dir::temp_path(path);
    match path.extension() {
        Some(ext) => {
            let mut name = tmp.file_name().unwrap_or_default().to_os_string();
            name.push(".");
            name.push(ext);
            tmp.with_file_name(name)
        }
        None => tmp,
    }
}

/// Draws the series into `<stem>.svg` and `<stem>.png` (640 × 400), each into a temporary
/// file renamed into place, so an error or an interruption never leaves a half-drawn plot.
pub fn line_plot(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(), PlotError> {
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    let err = |path: &Path, message: String| PlotError {
        path: path.display().to_string(),
        message,
    };
    let (svg_tmp, png_tmp) = (temp_with_extension(&svg), temp_with_extension(&png));
    let drawn = draw(
        SVGBackend::new(&svg_tmp, (640, 400)).into_drawing_area(),
        title,
        x_label,
        y_label,
        series,
    )
    .map_err(|m| err(&svg, m))
    .and_then(|()| {
        super::run_dir::commit_temp(&svg_tmp, &svg).map_err(|e| err(&svg, e.to_string()))
    });
    if drawn.is_err() {
        let _ = std::fs::remove_file(&svg_tmp);
    }
    drawn?;
    let drawn = draw(
        BitMapBackend::new(&png_tmp, (640, 400)).into_drawing_area(),
        title,
        x_label,
        y_label,
        series,
    )
    .map_err(|m| err(&png, m))
    .and_then(|()| {
        super::run_dir::commit_temp(&png_tmp, &png).map_err(|e| err(&png, e.to_string()))
    });
    if drawn.is_err() {
        let _ = std::fs::remove_file(&png_tmp);
    }
    drawn
}
