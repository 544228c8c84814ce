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
/// The strip right of a learning-curve plot that holds its legend: outside the plot area, so
/// it hides no curve (inside, it once hid a curve at zero through a whole interval).
const LEGEND_WIDTH: u32 = 240;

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
    let (width, _) = root.dim_in_pixel();
    let (plot, legend) = root.split_horizontally(width.saturating_sub(LEGEND_WIDTH));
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
    let mut chart = ChartBuilder::on(&plot)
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
            .map_err(err)?;
        // The legend, one entry per curve, top down from the plot's top edge.
        let y = 60 + 22 * i as i32;
        legend
            .draw(&PathElement::new(
                vec![(4, y), (28, y)],
                col.stroke_width(3),
            ))
            .map_err(err)?;
        let label = format!(
            "{} ({} seed{})",
            c.label,
            c.seeds,
            if c.seeds == 1 { "" } else { "s" }
        );
        legend
            .draw(&Text::new(
                label,
                (34, y - 7),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draws one figure with `$draw` (which takes the drawing area as `$root`) to `<stem>.png` and
/// `<stem>.svg`, and returns the two paths. A macro, as the two backends are different types.
macro_rules! png_and_svg {
    ($stem:expr, $size:expr, |$root:ident| $draw:expr) => {{
        let png = $stem.with_extension("png");
        let svg = $stem.with_extension("svg");
        {
            let $root = BitMapBackend::new(&png, $size).into_drawing_area();
            $draw
        }
        .map_err(|e| format!("{}: {e}", png.display()))?;
        {
            let $root = SVGBackend::new(&svg, $size).into_drawing_area();
            $draw
        }
        .map_err(|e| format!("{}: {e}", svg.display()))?;
        Ok((png, svg))
    }};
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
    png_and_svg!(stem, SIZE, |root| draw(root, title, &c, &shaded))
}

/// The signals a changepoint figure shows: the curiosity models' errors when the run has them,
/// else the first four of the cheap statistics.
pub fn changepoint_signals(run: &RunData) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for s in &run.signals {
        if !names.contains(&s.component) {
            names.push(s.component.clone());
        }
    }
    let models: Vec<String> = names
        .iter()
        .filter(|n| {
            n.contains('/')
                && !n.starts_with("colour_histogram")
                && !n.starts_with("reward_per_item")
        })
        .cloned()
        .collect();
    if models.is_empty() {
        names.into_iter().take(4).collect()
    } else {
        models
    }
}

/// A short axis label: plain between 0.01 and 10^4, else one digit and an exponent.
fn compact(y: f64) -> String {
    if y == 0.0 || (0.01..1e4).contains(&y.abs()) {
        let s = format!("{y:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{y:.0e}")
    }
}

fn draw_changepoints<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    run: &RunData,
    names: &[String],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let x_max = run.rewards.last().map_or(1, |r| r.0).max(1) as f64;
    let panels = root.split_evenly((names.len().max(1), 1));
    for (panel, name) in panels.into_iter().zip(names) {
        let points: Vec<(f64, f64, bool)> = run
            .signals
            .iter()
            .filter(|s| &s.component == name && s.value.is_finite())
            .map(|s| (s.step as f64, s.value, s.detected))
            .collect();
        // Errors span orders of magnitude (1 before a swap, hundreds after): log scale when all
        // are positive.
        let positive = points.iter().all(|p| p.1 > 0.0) && !points.is_empty();
        let (lo, hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p.1), h.max(p.1))
            });
        let (lo, hi) = if lo.is_finite() && hi > lo {
            (lo, hi)
        } else {
            (0.0, 1.0)
        };
        let detector = run
            .signals
            .iter()
            .find(|s| &s.component == name)
            .map_or("", |s| s.detector.as_str());
        let caption =
            format!("{name} ({detector}): value per window, detections (dots), true shifts (red)");
        macro_rules! body {
            ($chart:expr, $lo:expr, $hi:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_label_formatter(&|x| format!("{:.1e}", x))
                    .y_label_formatter(&|y| compact(*y))
                    .max_light_lines(0)
                    .draw()
                    .map_err(err)?;
                for &s in &run.shifts {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(s as f64, $lo), (s as f64, $hi)],
                            RED.stroke_width(1),
                        )))
                        .map_err(err)?;
                }
                chart
                    .draw_series(LineSeries::new(
                        points.iter().map(|p| (p.0, p.1)),
                        BLUE.stroke_width(1),
                    ))
                    .map_err(err)?;
                chart
                    .draw_series(
                        points
                            .iter()
                            .filter(|p| p.2)
                            .map(|p| Circle::new((p.0, p.1), 4, BLACK.filled())),
                    )
                    .map_err(err)?;
            }};
        }
        if positive {
            let chart = ChartBuilder::on(&panel)
                .caption(&caption, ("sans-serif", 14))
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(0f64..x_max, (lo * 0.8..hi * 1.25).log_scale())
                .map_err(err)?;
            body!(chart, lo * 0.8, hi * 1.25);
        } else {
            let pad = 0.05 * (hi - lo);
            let chart = ChartBuilder::on(&panel)
                .caption(&caption, ("sans-serif", 14))
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(0f64..x_max, lo - pad..hi + pad)
                .map_err(err)?;
            body!(chart, lo - pad, hi + pad);
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draws one run's changepoint figure (each signal of [`changepoint_signals`] with its
/// detections and the true shift steps) to `<stem>.png` and `<stem>.svg`.
pub fn changepoints(run: &RunData, stem: &Path) -> Result<(PathBuf, PathBuf), String> {
    let names = changepoint_signals(run);
    let size = (SIZE.0, 60 + 200 * names.len().max(1) as u32);
    png_and_svg!(stem, size, |root| draw_changepoints(root, run, &names))
}

/// A per-run figure's axes over environment steps (x in scientific notation, no light lines)
/// and a grey line from `lo` to `hi` at each true shift.
fn step_axes_and_shifts<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    shifts: &[u64],
    (lo, hi): (f64, f64),
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    chart
        .configure_mesh()
        .x_label_formatter(&|x| format!("{:.1e}", x))
        .max_light_lines(0)
        .draw()
        .map_err(err)?;
    for &s in shifts {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(s as f64, lo), (s as f64, hi)],
                RGBColor(150, 150, 150).stroke_width(1),
            )))
            .map_err(err)?;
    }
    Ok(())
}

fn draw_predictions<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    run: &RunData,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let x_max = run.rewards.last().map_or(1, |r| r.0).max(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "reward model: predicted reward of a green item (green) and a red item (red) per rollout; true shifts (grey)",
            ("sans-serif", 14),
        )
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..x_max, -1.5f64..1.5)
        .map_err(err)?;
    step_axes_and_shifts(&mut chart, &run.shifts, (-1.5, 1.5))?;
    for (colour, pick) in [(RGBColor(0, 150, 0), 0usize), (RGBColor(200, 0, 0), 1usize)] {
        // A rollout without a step onto that colour has no prediction: the line skips it.
        let points = run.predictions.iter().filter_map(|&(step, g, r)| {
            let v = if pick == 0 { g } else { r };
            v.is_finite().then_some((step as f64, v.clamp(-1.5, 1.5)))
        });
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(1)))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draws one run's reward-model predictions per item colour (the paper's Figure 11) to
/// `<stem>.png` and `<stem>.svg`.
pub fn predictions(run: &RunData, stem: &Path) -> Result<(PathBuf, PathBuf), String> {
    let size = (SIZE.0, 300);
    png_and_svg!(stem, size, |root| draw_predictions(root, run))
}

fn draw_plasticity<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    run: &RunData,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let x_max = run.rewards.last().map_or(1, |r| r.0).max(1) as f64;
    let srank_max = run.plasticity.iter().map(|p| p.2).fold(1.0, f64::max);
    let panels = root.split_evenly((2, 1));
    let captions = [
        "dormant units (ReDo score <= 0.025) per update: conv1 (red), conv2 (green), features (blue); true shifts (grey)",
        "srank of the 128 features over a minibatch (99% of the singular values' sum)",
    ];
    for (k, panel) in panels.iter().enumerate() {
        let y_max = if k == 0 { 1.0 } else { srank_max * 1.05 };
        let mut chart = ChartBuilder::on(panel)
            .caption(captions[k], ("sans-serif", 13))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(50)
            .build_cartesian_2d(0f64..x_max, 0f64..y_max)
            .map_err(err)?;
        step_axes_and_shifts(&mut chart, &run.shifts, (0.0, y_max))?;
        let series: Vec<Vec<(f64, f64)>> = if k == 0 {
            (0..3)
                .map(|l| {
                    run.plasticity
                        .iter()
                        .map(|p| (p.0 as f64, p.1[l]))
                        .collect()
                })
                .collect()
        } else {
            vec![run.plasticity.iter().map(|p| (p.0 as f64, p.2)).collect()]
        };
        for (i, points) in series.into_iter().enumerate() {
            chart
                .draw_series(LineSeries::new(points, colour(i).stroke_width(1)))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draws one run's plasticity diagnostics (dormant units per hidden layer and the features'
/// srank, per update) to `<stem>.png` and `<stem>.svg`: whether a collapse is dead units or not.
pub fn plasticity(run: &RunData, stem: &Path) -> Result<(PathBuf, PathBuf), String> {
    let size = (SIZE.0, 420);
    png_and_svg!(stem, size, |root| draw_plasticity(root, run))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_of_the_learning_curves_lies_outside_the_plot_area() {
        let runs: Vec<RunData> = (1..=2)
            .map(|seed| RunData::for_test("ppo_ref", seed, &[0.0; 30], &[10_000]))
            .collect();
        let refs: Vec<&RunData> = runs.iter().collect();
        let stem = std::env::temp_dir().join(format!("lifelong-legend-{}", std::process::id()));
        let (png, svg) = learning_curves(&refs, "e", &stem).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        // The label's text element, and where it starts.
        let at = text.find("ppo_ref (2 seeds)").expect("the legend's label");
        let element = &text[text[..at].rfind("<text").unwrap()..at];
        let x: f64 = element
            .split("x=\"")
            .nth(1)
            .and_then(|r| r.split('"').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no x in {element}"));
        assert!(x > f64::from(SIZE.0 - LEGEND_WIDTH), "x = {x}: {element}");
        let _ = std::fs::remove_file(png);
        let _ = std::fs::remove_file(svg);
    }

    #[test]
    fn axis_labels_stay_short() {
        assert_eq!(compact(100.0), "100");
        assert_eq!(compact(0.25), "0.25");
        assert_eq!(compact(1e-5), "1e-5");
        assert_eq!(compact(0.0), "0");
    }
}
