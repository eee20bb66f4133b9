//! The mean belief entropy against the step, one line per policy.

use super::*;

/// Mean belief entropy against the step, one line per policy.
pub(super) struct EntropyFigure<'a, 'b>(pub(super) &'a Figures<'b>);

impl Figure for EntropyFigure<'_, '_> {
    fn size(&self) -> (u32, u32) {
        (1000, 620)
    }

    // Long: one figure's plotters calls (axes, series, legend) in drawing order.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let figures = self.0;
        let policies = figures.policies;
        root.fill(&WHITE)?;
        let top = header(root, "Mean belief entropy over time", &figures.caption)?;
        let area = root.margin(top, 10, 10, 30);

        let t_max = policies
            .iter()
            .map(|p| p.entropy.len())
            .max()
            .unwrap_or(0)
            .saturating_sub(1)
            .max(1);
        let h_max = policies
            .iter()
            .flat_map(|p| p.entropy.iter().copied())
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max);
        let y1 = if h_max > 0.0 { h_max * 1.08 } else { 1.0 };

        let mut chart = ChartBuilder::on(&area)
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_max as f64, 0.0..y1)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(220, 220, 220))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style(font(16.0).color(&INK))
            .axis_desc_style(font(17.0).color(&INK))
            .x_desc("step t (mean over the runs still going at t)")
            .y_desc("mean belief entropy (nats)")
            .draw()?;

        for (i, p) in policies.iter().enumerate() {
            let color = policy_color(i);
            let points: Vec<(f64, f64)> = p
                .entropy
                .iter()
                .enumerate()
                .filter(|(_, h)| h.is_finite())
                .map(|(t, &h)| (t as f64, h))
                .collect();
            let line = color.stroke_width(3);
            let anno = chart
                .draw_series(LineSeries::new(points.clone(), line))?
                .label(p.name.clone());
            // A marker every fifth step tells the lines apart without colour:
            // circle, triangle, cross, square, repeating.
            let icon = move |(x, y)| {
                EmptyElement::at((x, y)) + PathElement::new(vec![(0, 0), (30, 0)], line)
            };
            match i % 4 {
                0 => anno.legend(move |c| icon(c) + Circle::new((15, 0), 5, color.filled())),
                1 => {
                    anno.legend(move |c| icon(c) + TriangleMarker::new((15, 0), 7, color.filled()))
                }
                2 => anno.legend(move |c| icon(c) + Cross::new((15, 0), 5, color.stroke_width(3))),
                _ => anno
                    .legend(move |c| icon(c) + Rectangle::new([(10, -5), (20, 5)], color.filled())),
            };
            let marks = points
                .into_iter()
                .filter(|(t, _)| (*t as usize).is_multiple_of(5));
            match i % 4 {
                0 => chart.draw_series(marks.map(|c| Circle::new(c, 5, color.filled())))?,
                1 => chart.draw_series(marks.map(|c| TriangleMarker::new(c, 7, color.filled())))?,
                2 => chart.draw_series(marks.map(|c| Cross::new(c, 5, color.stroke_width(3))))?,
                _ => chart.draw_series(marks.map(|c| {
                    EmptyElement::at(c) + Rectangle::new([(-5, -5), (5, 5)], color.filled())
                }))?,
            };
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .margin(12)
            .legend_area_size(40)
            .label_font(font(16.0).color(&INK))
            .background_style(WHITE.mix(0.9))
            .border_style(MUTED)
            .draw()?;
        Ok(())
    }
}
