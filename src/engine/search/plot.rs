//! PNG plots of the corpus statistics (Fig. 17 of the paper), drawn with plotters into an
//! in-memory RGB buffer and encoded with `png`. Text uses the Ubuntu Light font compiled in
//! from `epaint_default_fonts` through plotters' `ab_glyph` backend, so no system font
//! library is needed at run time.
//!
//! Must not write files: it returns PNG bytes for `stats_files::write_corpus_stats`.

use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

use super::stats::CorpusStats;
use super::SearchError;

const W: u32 = 900;
const H: u32 = 560;
const FONT: &str = "sans-serif";

fn plot_err(e: impl std::fmt::Display) -> SearchError {
    SearchError::Plot(e.to_string())
}

fn register_font() -> Result<(), SearchError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(SearchError::Plot(
            "the embedded font could not be loaded".into(),
        ))
    }
}

fn encode_png(rgb: &[u8]) -> Result<Vec<u8>, SearchError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, W, H);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(plot_err)?;
        writer.write_image_data(rgb).map_err(plot_err)?;
    }
    Ok(out)
}

/// Fig. 17 left: probability of an exact match against K, phonemes and visemes.
pub(crate) fn exact_match_png(stats: &CorpusStats) -> Result<Vec<u8>, SearchError> {
    register_font()?;
    let mut buf = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let max_k = stats.exact_match.len().max(1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Exact match elsewhere in the recording (leave-one-out)",
                (FONT, 24),
            )
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(0.5f64..max_k + 0.5, 0.0f64..1.05)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("subsequence length K")
            .y_desc("probability of a match")
            .label_style((FONT, 16))
            .x_labels(stats.exact_match.len().max(2))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .draw()
            .map_err(plot_err)?;
        let series = [
            ("phonemes", RGBColor(31, 119, 180), true),
            ("visemes", RGBColor(214, 39, 40), false),
        ];
        for (name, color, phoneme) in series {
            let pts: Vec<(f64, f64)> = stats
                .exact_match
                .iter()
                .filter_map(|r| {
                    let p = if phoneme { r.phoneme } else { r.viseme };
                    p.map(|p| (r.k as f64, p))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(3)))
                .map_err(plot_err)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 5, color.filled())))
                .map_err(plot_err)?;
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 18))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    encode_png(&buf)
}

/// Fig. 17 right: length of each viseme's instances (box: quartiles, line: median,
/// whiskers: 5th–95th percentile, dots: min and max), log scale.
pub(crate) fn viseme_durations_png(stats: &CorpusStats) -> Result<Vec<u8>, SearchError> {
    register_font()?;
    let mut buf = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let rows = &stats.viseme_durations;
        let lo = rows
            .iter()
            .map(|r| r.min)
            .filter(|m| *m > 0.0)
            .fold(0.1f64, f64::min);
        let hi = rows.iter().map(|r| r.max).fold(0.2f64, f64::max);
        let n = rows.len().max(1);
        let mut chart = ChartBuilder::on(&root)
            .caption("Length of viseme instances", (FONT, 24))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(
                0f64..n as f64,
                ((lo * 0.8).max(1e-3)..hi * 1.25).log_scale(),
            )
            .map_err(plot_err)?;
        let labels: Vec<String> = rows.iter().map(|r| r.viseme.to_string()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("viseme (Table 1)")
            .y_desc("length (s)")
            .label_style((FONT, 15))
            .x_labels(2 * n + 1)
            .x_label_formatter(&|x| {
                let i = (x - 0.5).round();
                if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
                    labels.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_labels(12)
            .y_label_formatter(&|y| format!("{y:.2}"))
            .draw()
            .map_err(plot_err)?;
        let floor = (lo * 0.8).max(1e-3);
        let color = RGBColor(31, 119, 180);
        for (i, r) in rows.iter().enumerate() {
            let x = i as f64 + 0.5;
            let f = |v: f64| v.max(floor);
            chart
                .draw_series([
                    PathElement::new(vec![(x, f(r.p05)), (x, f(r.p25))], BLACK.stroke_width(1)),
                    PathElement::new(vec![(x, f(r.p75)), (x, f(r.p95))], BLACK.stroke_width(1)),
                    PathElement::new(
                        vec![(x - 0.15, f(r.p05)), (x + 0.15, f(r.p05))],
                        BLACK.stroke_width(1),
                    ),
                    PathElement::new(
                        vec![(x - 0.15, f(r.p95)), (x + 0.15, f(r.p95))],
                        BLACK.stroke_width(1),
                    ),
                ])
                .map_err(plot_err)?;
            chart
                .draw_series([Rectangle::new(
                    [(x - 0.3, f(r.p25)), (x + 0.3, f(r.p75))],
                    color.mix(0.5).filled(),
                )])
                .map_err(plot_err)?;
            chart
                .draw_series([PathElement::new(
                    vec![(x - 0.3, f(r.median)), (x + 0.3, f(r.median))],
                    BLACK.stroke_width(3),
                )])
                .map_err(plot_err)?;
            chart
                .draw_series([f(r.min), f(r.max)].map(|v| Circle::new((x, v), 3, BLACK.filled())))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    encode_png(&buf)
}
