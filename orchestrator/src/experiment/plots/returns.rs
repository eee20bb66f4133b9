//! Fig. 3: the mean discounted return per policy, ±1 standard error.

use super::*;

/// Fig. 3: mean discounted return per policy, ±1 SE.
pub(super) struct ReturnsFigure<'a, 'b>(pub(super) &'a Figures<'b>);

/// Decimals that show a value with standard error `se` to about two
/// significant digits of the error.
fn decimals_for(se: f64) -> usize {
    if se.is_finite() && se > 0.0 {
        (1.0 - se.log10().floor()).clamp(1.0, 5.0) as usize
    } else {
        2
    }
}

impl Figure for ReturnsFigure<'_, '_> {
    fn size(&self) -> (u32, u32) {
        let n = self.0.policies.len().max(1) as u32;
        ((260 + 150 * n).max(900), 620)
    }

    // Long: one figure's plotters calls (axes, series, legend) in drawing order.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let figures = self.0;
        let policies = figures.policies;
        root.fill(&WHITE)?;
        let top = header(
            root,
            "Fig. 3: mean discounted return per policy (\u{b1}1 standard error)",
            &figures.caption,
        )?;
        let area = root.margin(top, 10, 10, 30);

        let finite = |v: f64| v.is_finite().then_some(v);
        let se = |p: &PolicyFigure| finite(p.se_return).unwrap_or(0.0).abs();
        let lo = policies
            .iter()
            .filter_map(|p| finite(p.mean_return).map(|m| m - se(p)))
            .fold(f64::INFINITY, f64::min);
        let hi = policies
            .iter()
            .filter_map(|p| finite(p.mean_return).map(|m| m + se(p)))
            .fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            (lo, hi)
        } else {
            (0.0, 1.0)
        };
        let span = (hi - lo).max(hi.abs().max(lo.abs()) * 0.05).max(1e-6);
        // Room above for the value labels.
        let (y0, y1) = (lo - 0.12 * span, hi + 0.22 * span);
        let n = policies.len().max(1);

        let mut chart = ChartBuilder::on(&area)
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..n as f64 - 0.5, y0..y1)?;
        let names: Vec<&str> = policies.iter().map(|p| p.name.as_str()).collect();
        let x_fmt = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 {
                names
                    .get(i as usize)
                    .map(|s| s.to_string())
                    .unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&x_fmt)
            .y_labels(8)
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(220, 220, 220))
            .label_style(font(16.0).color(&INK))
            .axis_desc_style(font(17.0).color(&INK))
            .x_desc("policy")
            .y_desc("mean discounted return")
            .draw()?;

        if y0 < 0.0 && y1 > 0.0 {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(-0.5, 0.0), (n as f64 - 0.5, 0.0)],
                MUTED.stroke_width(1),
            )))?;
        }
        for (i, p) in policies.iter().enumerate() {
            let Some(mean) = finite(p.mean_return) else {
                continue;
            };
            let (x, s) = (i as f64, se(p));
            let color = policy_color(i);
            let style = color.stroke_width(3);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, mean - s), (x, mean + s)],
                style,
            )))?;
            for end in [mean - s, mean + s] {
                chart.draw_series(std::iter::once(
                    EmptyElement::at((x, end)) + PathElement::new(vec![(-14, 0), (14, 0)], style),
                ))?;
            }
            chart.draw_series(std::iter::once(Circle::new((x, mean), 7, color.filled())))?;
            let d = decimals_for(s);
            chart.draw_series(std::iter::once(
                EmptyElement::at((x, mean + s))
                    + Text::new(
                        format!("{mean:.d$} \u{b1} {s:.d$}"),
                        (0, -14),
                        text(16.0, INK, HPos::Center, VPos::Bottom),
                    ),
            ))?;
        }
        Ok(())
    }
}
