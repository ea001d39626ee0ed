//! The paper's figures from records (Sec. IV-B), each as SVG and PNG (plotters; text in DejaVu
//! Sans embedded from the `dejavu` crate, so no system font is needed):
//!
//! * `fig3_overdue_by_hour_rv<N>`: overdue orders per hour, hour by hour, per model, morning
//!   (7-9), noon (11-13) and evening (17-19) peaks shaded (Fig. 3);
//! * `fig4_income_by_rvs`: courier income as the paper defines it (couriers' Eq. (1) revenue
//!   minus `sim.overdue_penalty` per courier-held overdue order, per courier-hour; summary.csv's
//!   `courier_income_per_hour`) by fleet size (Fig. 4);
//! * `fig5_ablation_{overdue,coverage}_rv<N>`: UrbanHuRo and its ablations by hour (Fig. 5), when
//!   ablation runs are present (not the models beyond the paper);
//! * `coverage_by_hour_rv<N>`: distinct cells sensed per hour per model;
//! * `heatmap_<model>_rv<N>`: per 500 m block, the share of its open cell-hours sensed (so a
//!   block of the street lattice, with two or three streets, is not drawn darker than its
//!   neighbour for having fewer open cells), one fleet size, first seed, the whole grid, with a
//!   colour scale (0 to the largest block).
//!
//! [`crate::load`] draws its two-panel figure (`load_overdue_income`) with the same line style
//! through [`panels_chart`].

use crate::records::{display_name, mean_sd, HourlyRow, Records, ReportError};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Once;
use urbanhuro_policy::ModelKind;

const SIZE: (u32, u32) = (960, 560);
const HEAT_SIZE: (u32, u32) = (760, 720);

/// The figure size of a heat map of `width x height` blocks: [`HEAT_SIZE`]'s width, and a
/// height that keeps the map's aspect (the map takes the width less the colour scale and the
/// axes, about 600 pixels, and the caption and axes about 120 pixels of height).
fn heat_size(width: u32, height: u32) -> (u32, u32) {
    let map_h = 600.0 * f64::from(height.max(1)) / f64::from(width.max(1));
    (HEAT_SIZE.0, (map_h.round() as u32 + 120).clamp(320, 1_200))
}
const PEAKS: [(f64, f64); 3] = [(7.0, 9.0), (11.0, 13.0), (17.0, 19.0)];

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for (style, bytes) in [
            (FontStyle::Normal, dejavu::sans::regular()),
            (FontStyle::Bold, dejavu::sans::bold()),
        ] {
            // The embedded font is valid TrueType; a failure here would leave text undrawn,
            // which the tests of this module catch (they check the files are written).
            let _ = plotters::style::register_font("sans-serif", style, bytes);
        }
    });
}

/// A line chart: named series of (x, y) points (series `i` in colour `Palette99::pick(i)`).
pub(crate) struct LineSpec {
    pub(crate) title: String,
    pub(crate) x_label: String,
    pub(crate) y_label: String,
    pub(crate) series: Vec<(String, Vec<(f64, f64)>)>,
    pub(crate) shade: Vec<(f64, f64)>,
}

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError {
        file: path.to_path_buf(),
        message: format!("plot: {e}"),
    }
}

/// A plotters backend whose errors can be reported (every backend of this module: SVG, PNG).
trait Backend: DrawingBackend<ErrorType: 'static> {}
impl<B: DrawingBackend<ErrorType: 'static>> Backend for B {}

/// A whole drawing or a panel of one.
type Area<DB> = DrawingArea<DB, Shift>;

/// What drawing a figure returns.
type Drawn = Result<(), ReportError>;

/// A figure that draws itself on any plotters backend: [`write_figure`] writes it as SVG and
/// PNG.
trait Figure {
    /// Draws on `root`, already filled white and presented afterwards (`path` names the file in
    /// errors).
    fn draw<DB: Backend>(&self, root: &Area<DB>, path: &Path) -> Drawn;
}

/// Fills `root` white, draws `fig` on it and presents it.
fn draw_to<DB: Backend, F: Figure>(root: Area<DB>, fig: &F, path: &Path) -> Drawn {
    root.fill(&WHITE).map_err(err(path))?;
    fig.draw(&root, path)?;
    root.present().map_err(err(path))
}

/// Writes `fig` as `stem.svg` and `stem.png` of `size` pixels in `dir`; appends the files
/// written to `out`.
fn write_figure<F: Figure>(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    fig: &F,
    out: &mut Vec<PathBuf>,
) -> Result<(), ReportError> {
    fonts();
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    draw_to(SVGBackend::new(&svg, size).into_drawing_area(), fig, &svg)?;
    draw_to(
        BitMapBackend::new(&png, size).into_drawing_area(),
        fig,
        &png,
    )?;
    out.push(svg);
    out.push(png);
    Ok(())
}

impl Figure for LineSpec {
    /// One line chart on `root` (a whole drawing or a panel of it).
    fn draw<DB: Backend>(&self, root: &Area<DB>, path: &Path) -> Drawn {
        let (s, e) = (self, err(path));
        let pts = s.series.iter().flat_map(|(_, p)| p.iter());
        // The y axis starts at 0, or lower when a value is negative (courier income after overdue
        // penalties can be).
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, 0.0f64);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        let y1 = if y1 > 0.0 { y1 * 1.1 } else { 1.0 };
        let y0 = y0 * 1.1;
        let mut chart = ChartBuilder::on(root)
            .caption(&s.title, ("sans-serif", 22))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(&e)?;
        for &(a, b) in &s.shade {
            if b >= x0 && a <= x1 {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a.max(x0), y0), (b.min(x1), y1)],
                        RGBColor(235, 235, 235).filled(),
                    )))
                    .map_err(&e)?;
            }
        }
        chart
            .configure_mesh()
            .x_desc(&s.x_label)
            .y_desc(&s.y_label)
            .axis_desc_style(("sans-serif", 16))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(&e)?;
        for (i, (name, p)) in s.series.iter().enumerate() {
            let c = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(p.clone(), c.stroke_width(2)))
                .map_err(&e)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(3))
                });
            chart
                .draw_series(p.iter().map(|&q| Circle::new(q, 3, c.filled())))
                .map_err(&e)?;
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(&e)?;
        Ok(())
    }
}

/// Line charts side by side, each panel the size of one figure of this module.
struct Panels<'a>(&'a [LineSpec]);

impl Figure for Panels<'_> {
    fn draw<DB: Backend>(&self, root: &Area<DB>, path: &Path) -> Drawn {
        for (area, s) in root
            .split_evenly((1, self.0.len().max(1)))
            .iter()
            .zip(self.0)
        {
            // Room on the right for the last x label, which a panel beside it would cut.
            s.draw(&area.margin(0, 0, 0, 24), path)?;
        }
        Ok(())
    }
}

/// Writes `stem.svg` and `stem.png` in `dir`: the line charts `specs` side by side, each panel
/// the size of one figure of this module; appends the files written to `out`.
pub(crate) fn panels_chart(
    dir: &Path,
    stem: &str,
    specs: &[LineSpec],
    out: &mut Vec<PathBuf>,
) -> Result<(), ReportError> {
    let size = (SIZE.0 * specs.len().max(1) as u32, SIZE.1);
    write_figure(dir, stem, size, &Panels(specs), out)
}

/// A heat map of one run: blocks coloured by the share of their open cell-hours sensed.
struct HeatSpec {
    title: String,
    width: u32,
    height: u32,
    values: Vec<f64>,
}

/// A blue-to-yellow colour ramp.
fn ramp(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let stops = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let f = t * (stops.len() - 1) as f64;
    let i = (f.floor() as usize).min(stops.len() - 2);
    let u = f - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * u).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

impl Figure for HeatSpec {
    fn draw<DB: Backend>(&self, root: &Area<DB>, path: &Path) -> Drawn {
        let (s, e) = (self, err(path));
        let max = s.values.iter().copied().fold(0.0f64, f64::max).max(1e-3);
        let (w, h) = (s.width.max(1) as f64 * 0.5, s.height.max(1) as f64 * 0.5);
        // The map on the left, its colour scale (0 to the largest block) on the right.
        let (px, _) = root.dim_in_pixel();
        let (map, scale) = root.split_horizontally(px.saturating_sub(110));
        let mut bar = ChartBuilder::on(&scale)
            .margin_top(48)
            .margin_bottom(58)
            .margin_right(8)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..1.0, 0.0..max)
            .map_err(&e)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc("share of open cell-hours sensed")
            .axis_desc_style(("sans-serif", 13))
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(&e)?;
        const STEPS: usize = 100;
        bar.draw_series((0..STEPS).map(|i| {
            let (lo, hi) = (i as f64 / STEPS as f64, (i + 1) as f64 / STEPS as f64);
            Rectangle::new(
                [(0.0, lo * max), (1.0, hi * max)],
                ramp((lo + hi) / 2.0).filled(),
            )
        }))
        .map_err(&e)?;
        let mut chart = ChartBuilder::on(&map)
            .caption(
                format!("{} (max {max:.2} per block)", s.title),
                ("sans-serif", 20),
            )
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..w, 0.0..h)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("east (km)")
            .y_desc("north (km)")
            .axis_desc_style(("sans-serif", 16))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(&e)?;
        chart
            .draw_series(s.values.iter().enumerate().map(|(i, &v)| {
                let (x, y) = (
                    (i as u32 % s.width) as f64 * 0.5,
                    (i as u32 / s.width) as f64 * 0.5,
                );
                Rectangle::new([(x, y), (x + 0.5, y + 0.5)], ramp(v / max).filled())
            }))
            .map_err(&e)?;
        Ok(())
    }
}

/// Per model: mean over seeds of `metric` by hour, for fleet size `rvs`.
fn by_hour(
    rec: &Records,
    models: &[String],
    rvs: u64,
    metric: fn(&HourlyRow) -> f64,
) -> Vec<(String, Vec<(f64, f64)>)> {
    models
        .iter()
        .filter_map(|m| {
            let mut acc: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
            for r in rec.hourly.iter().filter(|r| &r.model == m && r.rvs == rvs) {
                let e = acc.entry(r.hour).or_default();
                e.0 += metric(r);
                e.1 += 1.0;
            }
            (!acc.is_empty()).then(|| {
                (
                    display_name(m),
                    acc.into_iter()
                        .map(|(h, (s, n))| (h as f64, s / n))
                        .collect(),
                )
            })
        })
        .collect()
}

/// Writes every plot for the records; returns the files written.
pub fn all_plots(dir: &Path, rec: &Records) -> Result<Vec<PathBuf>, ReportError> {
    fonts();
    let mut out = Vec::new();
    let models = rec.models();
    let rvs = rec.fleet_sizes();
    for &r in &rvs {
        let spec = LineSpec {
            title: format!("Overdue orders per hour, {r} RVs (peaks shaded)"),
            x_label: "hour of the day".into(),
            y_label: "overdue orders per hour".into(),
            series: by_hour(rec, &models, r, |h| h.overdue),
            shade: PEAKS.to_vec(),
        };
        write_figure(
            dir,
            &format!("fig3_overdue_by_hour_rv{r}"),
            SIZE,
            &spec,
            &mut out,
        )?;
        let spec = LineSpec {
            title: format!("Sensing coverage by hour, {r} RVs"),
            x_label: "hour of the day".into(),
            y_label: "distinct cells sensed in the hour".into(),
            series: by_hour(rec, &models, r, |h| h.coverage_cells),
            shade: PEAKS.to_vec(),
        };
        write_figure(
            dir,
            &format!("coverage_by_hour_rv{r}"),
            SIZE,
            &spec,
            &mut out,
        )?;
        let ablation: Vec<String> = models
            .iter()
            // UrbanHuRo and its ablations, not the models beyond the paper.
            .filter(|m| {
                ModelKind::from_name(m).is_some_and(|k| {
                    k == ModelKind::Urbanhuro || k.family() == urbanhuro_policy::Family::Ablation
                })
            })
            .cloned()
            .collect();
        if ablation.len() > 1 {
            for (what, label, f) in [
                (
                    "overdue",
                    "overdue orders per hour",
                    (|h: &HourlyRow| h.overdue) as fn(&HourlyRow) -> f64,
                ),
                (
                    "coverage",
                    "distinct cells sensed in the hour",
                    |h: &HourlyRow| h.coverage_cells,
                ),
            ] {
                let spec = LineSpec {
                    title: format!("Ablation: {what} by hour, {r} RVs"),
                    x_label: "hour of the day".into(),
                    y_label: label.into(),
                    series: by_hour(rec, &ablation, r, f),
                    shade: PEAKS.to_vec(),
                };
                write_figure(
                    dir,
                    &format!("fig5_ablation_{what}_rv{r}"),
                    SIZE,
                    &spec,
                    &mut out,
                )?;
            }
        }
    }
    let income: Vec<(String, Vec<(f64, f64)>)> = models
        .iter()
        .map(|m| {
            let pts = rvs
                .iter()
                .filter_map(|&r| {
                    let v: Vec<f64> = rec
                        .summary
                        .iter()
                        .filter(|s| &s.model == m && s.rvs == r)
                        .map(|s| s.courier_income_per_hour)
                        .collect();
                    mean_sd(&v).map(|(mean, _)| (r as f64, mean))
                })
                .collect();
            (display_name(m), pts)
        })
        .collect();
    let spec = LineSpec {
        title: "Average courier income (revenue minus overdue penalties) by fleet size".into(),
        x_label: "number of RVs".into(),
        y_label: "courier income per courier-hour, after overdue penalties (CNY/h)".into(),
        series: income,
        shade: Vec::new(),
    };
    write_figure(dir, "fig4_income_by_rvs", SIZE, &spec, &mut out)?;
    if !rec.heat.is_empty() {
        let r = crate::records::heat_fleet(&rvs);
        let seed = rec.heat.iter().filter(|h| h.rvs == r).map(|h| h.seed).min();
        for m in &models {
            let cells: Vec<_> = rec
                .heat
                .iter()
                .filter(|h| &h.model == m && h.rvs == r && Some(h.seed) == seed)
                .collect();
            if cells.is_empty() {
                continue;
            }
            let width = cells.iter().map(|c| c.x).max().unwrap_or(0) + 1;
            let height = cells.iter().map(|c| c.y).max().unwrap_or(0) + 1;
            let mut values = vec![0.0; (width * height) as usize];
            for c in &cells {
                values[(c.y * width + c.x) as usize] = c.share;
            }
            let spec = HeatSpec {
                title: format!(
                    "{}: share of open cell-hours sensed, {r} RVs",
                    display_name(m)
                ),
                width,
                height,
                values,
            };
            write_figure(
                dir,
                &format!("heatmap_{m}_rv{r}"),
                heat_size(width, height),
                &spec,
                &mut out,
            )?;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_maps_carry_a_colour_scale_from_zero_to_the_largest_block() {
        let (w, h) = HEAT_SIZE;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        fonts();
        let spec = HeatSpec {
            title: "t".into(),
            width: 4,
            height: 4,
            values: (0..16).map(f64::from).collect(),
        };
        draw_to(
            BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area(),
            &spec,
            Path::new("mem.png"),
        )
        .unwrap();
        let px = |x: u32, y: u32| {
            let i = ((y * w + x) * 3) as usize;
            RGBColor(buf[i], buf[i + 1], buf[i + 2])
        };
        // The bar's column, just inside its top and bottom ends: the ramp's two ends.
        let x = w - 20;
        let near = |a: RGBColor, b: RGBColor| {
            (a.0 as i32 - b.0 as i32).abs()
                + (a.1 as i32 - b.1 as i32).abs()
                + (a.2 as i32 - b.2 as i32).abs()
                < 40
        };
        assert!(
            near(px(x, 52), ramp(1.0)),
            "top of the bar: {:?}",
            px(x, 52)
        );
        assert!(
            near(px(x, h - 62), ramp(0.0)),
            "bottom of the bar: {:?}",
            px(x, h - 62)
        );
    }
}
