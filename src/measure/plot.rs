//! SVG plots of `frameless bench` with plotters (SVG backend only, no font files needed).

use plotters::prelude::*;

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn finite_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

type XyChart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// An x-y chart over the finite range of `series`, each series drawn by `draw` (with its
/// finite points and colour) and labelled in a legend.
fn xy_chart(title: &str, x_label: &str, y_label: &str, series: &[(String, Vec<(f64, f64)>)], mut draw: impl FnMut(&mut XyChart, usize, &str, Vec<(f64, f64)>, RGBColor)) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 420)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (x0, x1) = finite_range(series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
        let (y0, y1) = finite_range(series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
        let chart = ChartBuilder::on(&root).caption(title, ("sans-serif", 18)).margin(12).x_label_area_size(36).y_label_area_size(56).build_cartesian_2d(x0..x1, y0..y1);
        if let Ok(mut chart) = chart {
            let _ = chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw();
            for (k, (name, points)) in series.iter().enumerate() {
                let finite: Vec<(f64, f64)> = points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
                draw(&mut chart, k, name, finite, COLOURS[k % COLOURS.len()]);
            }
            let _ = chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).draw();
        }
        let _ = root.present();
    }
    svg
}

/// Line series (name, points) in one chart.
pub fn lines(title: &str, x_label: &str, y_label: &str, series: &[(String, Vec<(f64, f64)>)]) -> String {
    xy_chart(title, x_label, y_label, series, |chart, _, name, points, colour| {
        if let Ok(drawn) = chart.draw_series(LineSeries::new(points, colour.stroke_width(2))) {
            drawn.label(name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
        }
    })
}

/// Scatter series (the first as points, the others as points joined by lines).
pub fn scatter(title: &str, x_label: &str, y_label: &str, series: &[(String, Vec<(f64, f64)>)]) -> String {
    xy_chart(title, x_label, y_label, series, |chart, k, name, points, colour| {
        if k > 0 {
            let _ = chart.draw_series(LineSeries::new(points.clone(), colour.stroke_width(1)));
        }
        if let Ok(drawn) = chart.draw_series(points.iter().map(|&p| Circle::new(p, if k == 0 { 4 } else { 6 }, colour.stroke_width(2)))) {
            drawn.label(name).legend(move |(x, y)| Circle::new((x + 8, y), 4, colour.stroke_width(2)));
        }
    })
}

/// Horizontal stacked bars: per row (name, value per part), each row scaled to 100%.
pub fn stacked_bars(title: &str, parts: &[&str], rows: &[(String, Vec<f64>)]) -> String {
    let mut svg = String::new();
    {
        let height = 80 + 28 * rows.len() as u32;
        let root = SVGBackend::with_string(&mut svg, (820, height)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let chart = ChartBuilder::on(&root).caption(title, ("sans-serif", 18)).margin(12).x_label_area_size(30).y_label_area_size(200).build_cartesian_2d(0.0..100.0, 0.0..rows.len() as f64);
        if let Ok(mut chart) = chart {
            let labels: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
            let _ = chart
                .configure_mesh()
                .disable_y_mesh()
                .y_labels(rows.len())
                .y_label_formatter(&|y| labels.get(y.floor() as usize).cloned().unwrap_or_default())
                .x_desc("% of the iteration")
                .draw();
            for (k, part) in parts.iter().enumerate() {
                let colour = COLOURS[k % COLOURS.len()];
                let bars: Vec<Rectangle<(f64, f64)>> = rows
                    .iter()
                    .enumerate()
                    .map(|(r, (_, values))| {
                        let total: f64 = values.iter().sum::<f64>().max(1e-12);
                        let before: f64 = values[..k].iter().sum::<f64>() / total * 100.0;
                        let width = values[k] / total * 100.0;
                        Rectangle::new([(before, r as f64 + 0.15), (before + width, r as f64 + 0.85)], colour.filled())
                    })
                    .collect();
                if let Ok(drawn) = chart.draw_series(bars) {
                    drawn.label(*part).legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
                }
            }
            let _ = chart.configure_series_labels().position(SeriesLabelPosition::UpperRight).background_style(WHITE.mix(0.85)).border_style(BLACK).draw();
        }
        let _ = root.present();
    }
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_are_svg_with_their_labels() {
        let svg = lines("t", "x", "y", &[("raw".into(), vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)])]);
        assert!(svg.starts_with("<svg") && svg.contains("raw"));
        let bars = stacked_bars("shares", &["sample", "sort"], &[("bucky".into(), vec![3.0, 1.0])]);
        assert!(bars.contains("<rect") && bars.contains("bucky"));
    }
}
