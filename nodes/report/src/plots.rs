//! Learning curves as the paper draws them: mean reward per metrics row (1000 steps), each seed
//! smoothed by an exponential moving average, then per algorithm the median across seeds with the
//! interquartile range as a band, shift periods shaded. PNG and SVG of the same figure.

use crate::runs::RunData;
use crate::stats::{ema, quantile};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Weight of each new row in the smoothing (a half-life of about 7 rows, 7000 steps).
pub const EMA_ALPHA: f64 = 0.1;
/// Figure size in pixels.
pub const SIZE: (u32, u32) = (1000, 520);

/// One algorithm's curve: steps, median, first and third quartile.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Algorithm label.
    pub label: String,
    /// Seeds behind it.
    pub seeds: usize,
    /// Row end steps.
    pub steps: Vec<u64>,
    /// Median across seeds of the smoothed reward.
    pub median: Vec<f64>,
    /// First quartile.
    pub q1: Vec<f64>,
    /// Third quartile.
    pub q3: Vec<f64>,
}

/// The curves of one experiment's runs (all of one experiment), one per label, over the rows
/// every seed has.
pub fn curves(runs: &[&RunData]) -> Vec<Curve> {
    let mut labels: Vec<&str> = runs.iter().map(|r| r.label.as_str()).collect();
    labels.sort_unstable();
    labels.dedup();
    labels
        .into_iter()
        .map(|label| {
            let seeds: Vec<&&RunData> = runs.iter().filter(|r| r.label == label).collect();
            let rows = seeds.iter().map(|r| r.rewards.len()).min().unwrap_or(0);
            let smoothed: Vec<Vec<f64>> = seeds
                .iter()
                .map(|r| {
                    let v: Vec<f64> = r.rewards[..rows].iter().map(|x| x.1).collect();
                    ema(&v, EMA_ALPHA)
                })
                .collect();
            let at = |i: usize| smoothed.iter().map(|s| s[i]).collect::<Vec<f64>>();
            Curve {
                label: label.to_string(),
                seeds: seeds.len(),
                steps: seeds
                    .first()
                    .map(|r| r.rewards[..rows].iter().map(|x| x.0).collect())
                    .unwrap_or_default(),
                median: (0..rows).map(|i| quantile(&at(i), 0.5)).collect(),
                q1: (0..rows).map(|i| quantile(&at(i), 0.25)).collect(),
                q3: (0..rows).map(|i| quantile(&at(i), 0.75)).collect(),
            }
        })
        .collect()
}

/// A colour per algorithm, fixed by its position in the label order.
fn colour(i: usize) -> RGBColor {
    const PALETTE: [RGBColor; 8] = [
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(31, 119, 180),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    PALETTE[i % PALETTE.len()]
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    curves: &[Curve],
    shaded: &[(u64, u64)],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let x_max = curves
        .iter()
        .filter_map(|c| c.steps.last())
        .max()
        .copied()
        .unwrap_or(1)
        .max(1) as f64;
    let values = curves.iter().flat_map(|c| c.q1.iter().chain(&c.q3));
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
        (l.min(v), h.max(v))
    });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    } else {
        (-1.0, 1.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..x_max, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("environment step")
        .y_desc("reward per step (EMA)")
        .x_label_formatter(&|x| format!("{:.1e}", x))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    for &(a, b) in shaded {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a as f64, lo), (b as f64, hi)],
                RGBColor(128, 128, 128).mix(0.15).filled(),
            )))
            .map_err(err)?;
    }
    for (i, c) in curves.iter().enumerate() {
        let col = colour(i);
        let band: Vec<(f64, f64)> = c
            .steps
            .iter()
            .zip(&c.q3)
            .map(|(&s, &v)| (s as f64, v))
            .chain(
                c.steps
                    .iter()
                    .zip(&c.q1)
                    .rev()
                    .map(|(&s, &v)| (s as f64, v)),
            )
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, col.mix(0.2).filled())))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                c.steps.iter().zip(&c.median).map(|(&s, &v)| (s as f64, v)),
                col.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("{} ({} seeds)", c.label, c.seeds))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Draws the learning curves of one experiment's runs to `<stem>.png` and `<stem>.svg`.
/// Returns the two paths.
pub fn learning_curves(
    runs: &[&RunData],
    title: &str,
    stem: &Path,
) -> Result<(PathBuf, PathBuf), String> {
    let c = curves(runs);
    let shaded = runs
        .first()
        .map(|r| r.shift_intervals())
        .unwrap_or_default();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(
        BitMapBackend::new(&png, SIZE).into_drawing_area(),
        title,
        &c,
        &shaded,
    )
    .map_err(|e| format!("{}: {e}", png.display()))?;
    draw(
        SVGBackend::new(&svg, SIZE).into_drawing_area(),
        title,
        &c,
        &shaded,
    )
    .map_err(|e| format!("{}: {e}", svg.display()))?;
    Ok((png, svg))
}
