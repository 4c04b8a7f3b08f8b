//! `evaluate --plot OUT.png|OUT.svg`: the speed histograms of a [`Report`] drawn with
//! plotters: the pooled one on top, one small chart per joint below, generated against
//! reference, each titled with its Hellinger distance.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::genea::{Report, SPEED_BIN};

/// Labels are drawn with this font (embedded, so plots look the same everywhere).
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");
const GENERATED: RGBColor = RGBColor(214, 39, 40);
const REFERENCE: RGBColor = RGBColor(31, 119, 180);
const WIDTH: u32 = 1200;
const TOP_HEIGHT: u32 = 420;
const CELL_HEIGHT: u32 = 200;
const COLUMNS: usize = 4;

/// The picture formats a plot can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Png,
    Svg,
}

/// The format `path`'s extension names (checked before the measuring starts).
pub fn format_of(path: &Path) -> Result<Format> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("png") => Ok(Format::Png),
        Some("svg") => Ok(Format::Svg),
        _ => bail!("{}: the plot must be .png or .svg", path.display()),
    }
}

/// Writes the figure to `path`: PNG or SVG by its extension, atomically.
pub fn write(report: &Report, path: &Path) -> Result<()> {
    let bytes = match format_of(path)? {
        Format::Png => png(report)?,
        Format::Svg => svg(report)?.into_bytes(),
    };
    crate::io::files::write_atomic(path, &bytes)
}

fn size(report: &Report) -> (u32, u32) {
    let rows = report.joint_speed_hellinger.len().div_ceil(COLUMNS) as u32;
    (WIDTH, TOP_HEIGHT + rows * CELL_HEIGHT)
}

/// The figure as SVG text.
pub fn svg(report: &Report) -> Result<String> {
    register_font()?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size(report)).into_drawing_area();
        draw(report, &root)?;
        root.present()
            .map_err(|e| anyhow!("cannot draw the plot: {e}"))?;
    }
    Ok(text)
}

/// The figure as PNG bytes (RGB, 8 bits).
pub fn png(report: &Report) -> Result<Vec<u8>> {
    register_font()?;
    let (w, h) = size(report);
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(report, &root)?;
        root.present()
            .map_err(|e| anyhow!("cannot draw the plot: {e}"))?;
    }
    let mut out = Vec::new();
    let mut encoder = ::png::Encoder::new(&mut out, w, h);
    encoder.set_color(::png::ColorType::Rgb);
    encoder.set_depth(::png::BitDepth::Eight);
    let mut writer = encoder.write_header().context("cannot encode PNG")?;
    writer.write_image_data(&rgb).context("cannot encode PNG")?;
    writer.finish().context("cannot encode PNG")?;
    Ok(out)
}

fn register_font() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        bail!("the embedded plot font does not load")
    }
}

fn draw<DB: DrawingBackend>(report: &Report, root: &DrawingArea<DB, Shift>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let fail = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("cannot draw the plot: {e}");
    root.fill(&WHITE).map_err(fail)?;
    let (top, rest) = root.split_vertically(TOP_HEIGHT);
    histogram_chart(
        &top,
        &format!(
            "Speed histogram, all joints (Hellinger distance {:.3})",
            report.speed_hellinger
        ),
        &report.speed_histogram_generated,
        &report.speed_histogram_reference,
        22,
        true,
    )?;
    let joints = &report.joint_speed_hellinger;
    if !joints.is_empty() {
        let rows = joints.len().div_ceil(COLUMNS);
        let cells = rest.split_evenly((rows, COLUMNS));
        for (((name, h), [gen, reference]), cell) in joints
            .iter()
            .zip(&report.joint_speed_histograms)
            .zip(&cells)
        {
            histogram_chart(cell, &format!("{name} ({h:.3})"), gen, reference, 15, false)?;
        }
    }
    Ok(())
}

/// One chart: the two histograms as steps over speed bins (the last bin holds every speed
/// above the top one).
fn histogram_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    generated: &[f64],
    reference: &[f64],
    font: u32,
    legend: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let fail = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("cannot draw the plot: {e}");
    let bins = generated.len().max(reference.len()).max(1);
    let top = generated
        .iter()
        .chain(reference)
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-9)
        * 1.08;
    let x_max = bins as f64 * SPEED_BIN;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", font))
        .margin(8)
        .x_label_area_size(if legend { 40 } else { 24 })
        .y_label_area_size(if legend { 60 } else { 44 })
        .build_cartesian_2d(0.0..x_max, 0.0..top)
        .map_err(fail)?;
    let mut mesh = chart.configure_mesh();
    mesh.label_style(("sans-serif", font.saturating_sub(4).max(9)))
        .light_line_style(WHITE);
    if legend {
        mesh.x_desc("speed (BVH units per second; the last bin is everything faster)")
            .y_desc("share of frames and joints");
    }
    mesh.draw().map_err(fail)?;
    for (values, colour, label) in [
        (reference, REFERENCE, "reference"),
        (generated, GENERATED, "generated"),
    ] {
        let steps = values.iter().enumerate().flat_map(|(i, &v)| {
            let x = i as f64 * SPEED_BIN;
            [(x, v), (x + SPEED_BIN, v)]
        });
        let series = chart
            .draw_series(LineSeries::new(steps, colour.stroke_width(2)))
            .map_err(fail)?;
        if legend {
            series.label(label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 16))
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .draw()
            .map_err(fail)?;
    }
    Ok(())
}
