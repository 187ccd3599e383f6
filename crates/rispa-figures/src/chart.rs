//! The drawing model of a figure (panels of series, a title, a legend) and its rendering to SVG with plotters.
//!
//! A [`Figure`] is data only: what to draw, in the units of its axes. [`render_svg`]
//! lays it out — title and subtitle on top, the panels in a grid, the legend
//! in a spare grid cell or in rows below — and draws it with plotters on the
//! [`SvgCanvas`](crate::svg::SvgCanvas). Text sizes are in figure pixels and
//! chosen for both a screen and a paper column (see [`TextSizes`]).

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Once;

use plotters::chart::ChartContext;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::{Circle, Cross, PathElement, Polygon, Rectangle, Text};
use plotters::prelude::{
    ChartBuilder, DrawingArea, IntoDrawingArea, IntoFont, LineSeries, RGBColor, ShapeStyle,
    TextStyle, BLACK, WHITE,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{Color as _, FontStyle};

use crate::error::{Error, Result};
use crate::svg::{document, SvgBody, SvgCanvas, SUBPIXELS};

/// An opaque colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    pub(crate) const BLACK: Rgb = Rgb(0, 0, 0);
    pub(crate) const GREY: Rgb = Rgb(110, 110, 110);
    pub(crate) const LIGHT_GREY: Rgb = Rgb(190, 190, 190);
    pub(crate) const RED: Rgb = Rgb(200, 30, 30);

    fn plotters(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// Colour-blind-safe colours for SPAs and files (Okabe and Ito), cycled.
pub(crate) fn palette(i: usize) -> Rgb {
    const COLOURS: [Rgb; 7] = [
        Rgb(0, 114, 178),   // blue
        Rgb(213, 94, 0),    // vermillion
        Rgb(0, 158, 115),   // bluish green
        Rgb(204, 121, 167), // reddish purple
        Rgb(230, 159, 0),   // orange
        Rgb(86, 180, 233),  // sky blue
        Rgb(120, 90, 40),   // brown
    ];
    COLOURS[i % COLOURS.len()]
}

/// How a line is dashed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pattern {
    Solid,
    Dashed,
    Dotted,
    DashDot,
}

impl Pattern {
    /// `stroke-dasharray` in figure pixels, for a line `width_px` wide.
    fn pattern_px(self, width_px: f64) -> Option<Vec<f64>> {
        let w = width_px.max(1.0);
        match self {
            Pattern::Solid => None,
            Pattern::Dashed => Some(vec![4.0 * w, 2.5 * w]),
            Pattern::Dotted => Some(vec![w, 1.8 * w]),
            Pattern::DashDot => Some(vec![5.0 * w, 2.0 * w, w, 2.0 * w]),
        }
    }
}

/// A line's colour, width and dash.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Stroke {
    pub color: Rgb,
    pub width_px: f64,
    pub dash: Pattern,
    pub opacity: f64,
}

impl Stroke {
    pub(crate) fn solid(color: Rgb, width_px: f64) -> Self {
        Self {
            color,
            width_px,
            dash: Pattern::Solid,
            opacity: 1.0,
        }
    }

    pub(crate) fn dashed(color: Rgb, width_px: f64, dash: Pattern) -> Self {
        Self {
            color,
            width_px,
            dash,
            opacity: 1.0,
        }
    }
}

/// A marker's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Mark {
    Dot,
    Ring,
    Cross,
}

/// What a series draws, in the axes' units.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Shape {
    /// A polyline; NaN breaks it; `closed` joins the last point to the first.
    Line {
        points: Vec<(f64, f64)>,
        stroke: Stroke,
        closed: bool,
    },
    /// A shaded band between `low` and `high` at each `x` (NaN breaks it).
    Band {
        points: Vec<(f64, f64, f64)>,
        color: Rgb,
        opacity: f64,
    },
    /// Markers at points.
    Markers {
        points: Vec<(f64, f64)>,
        mark: Mark,
        color: Rgb,
        size_px: f64,
    },
    /// A shaded vertical strip from `x0` to `x1` over the whole height.
    Span {
        x0: f64,
        x1: f64,
        color: Rgb,
        opacity: f64,
    },
    /// Text at a point.
    Label {
        x: f64,
        y: f64,
        text: String,
        color: Rgb,
    },
}

impl Shape {
    /// The name the SVG gives this kind of series (`data-kind`).
    fn kind(&self) -> &'static str {
        match self {
            Shape::Line { .. } => "line",
            Shape::Band { .. } => "band",
            Shape::Markers { .. } => "markers",
            Shape::Span { .. } => "span",
            Shape::Label { .. } => "label",
        }
    }

    /// Every finite (x, y) the series covers, for the automatic axis ranges.
    fn extent(&self, xs: &mut Vec<f64>, ys: &mut Vec<f64>) {
        let mut push = |x: f64, y: f64| {
            if x.is_finite() && y.is_finite() {
                xs.push(x);
                ys.push(y);
            }
        };
        match self {
            Shape::Line { points, .. } | Shape::Markers { points, .. } => {
                points.iter().for_each(|&(x, y)| push(x, y))
            }
            Shape::Band { points, .. } => points.iter().for_each(|&(x, lo, hi)| {
                push(x, lo);
                push(x, hi);
            }),
            Shape::Span { .. } | Shape::Label { .. } => {}
        }
    }
}

/// One series of a panel: a name (the SVG's `data-series`) and, if it belongs in the legend, its legend text.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Series {
    pub name: String,
    pub legend: Option<String>,
    pub shape: Shape,
    /// How the legend draws the entry, when not like the series (a shared entry in neutral grey).
    pub swatch: Option<Shape>,
}

impl Series {
    pub(crate) fn new(name: impl Into<String>, shape: Shape) -> Self {
        let name = name.into();
        Self {
            legend: Some(name.clone()),
            name,
            shape,
            swatch: None,
        }
    }

    /// A series whose legend entry `legend` is drawn as `swatch`.
    pub(crate) fn with_swatch(mut self, legend: impl Into<String>, swatch: Shape) -> Self {
        self.legend = Some(legend.into());
        self.swatch = Some(swatch);
        self
    }

    /// A series whose legend entry says `legend` (shared by several series).
    pub(crate) fn with_legend(mut self, legend: impl Into<String>) -> Self {
        self.legend = Some(legend.into());
        self
    }

    /// A series left out of the legend.
    pub(crate) fn unlisted(mut self) -> Self {
        self.legend = None;
        self
    }
}

/// An axis: its label (with the unit) and its range (automatic when `None`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Axis {
    pub label: String,
    pub range: Option<(f64, f64)>,
    /// Values the automatic range must include (e.g. 0 %).
    pub include: Vec<f64>,
    /// Whether the automatic range gets a margin beyond the data.
    pub pad: bool,
}

impl Axis {
    /// An axis whose range follows the data, with a margin.
    pub(crate) fn auto(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            range: None,
            include: Vec::new(),
            pad: true,
        }
    }

    /// An axis whose range is exactly the data's (times).
    pub(crate) fn tight(label: impl Into<String>) -> Self {
        Self {
            pad: false,
            ..Self::auto(label)
        }
    }

    pub(crate) fn including(mut self, values: &[f64]) -> Self {
        self.include.extend_from_slice(values);
        self
    }

    pub(crate) fn fixed(mut self, low: f64, high: f64) -> Self {
        self.range = Some((low, high));
        self
    }
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Panel {
    pub caption: Option<String>,
    pub x: Axis,
    pub y: Axis,
    pub series: Vec<Series>,
    /// Same scale on both axes (ring shapes).
    pub equal_aspect: bool,
}

impl Panel {
    pub(crate) fn new(caption: Option<String>, x: Axis, y: Axis) -> Self {
        Self {
            caption,
            x,
            y,
            series: Vec::new(),
            equal_aspect: false,
        }
    }

    pub(crate) fn push(&mut self, series: Series) {
        self.series.push(series);
    }
}

/// A whole figure: title, panels in a grid, a legend, a size.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Figure {
    /// What kind of figure (the SVG's `data-figure`).
    pub kind: &'static str,
    pub title: String,
    pub subtitle: Option<String>,
    pub panels: Vec<Panel>,
    pub columns: usize,
    pub width_px: u32,
    pub height_px: u32,
}

impl Figure {
    /// Series over all panels.
    pub(crate) fn series_count(&self) -> usize {
        self.panels.iter().map(|p| p.series.len()).sum()
    }
}

/// Text sizes (figure pixels, ascender to descender; the em is 0.86 of it,
/// see [`EM_PER_TEXT_SIZE`](crate::svg::EM_PER_TEXT_SIZE)). At a 480 px wide
/// figure printed one paper column wide (3.5 in), the 12 px em of the tick
/// labels is 6.3 pt and the 13 px em of the axis labels 6.8 pt; on a screen
/// they are the sizes of body text.
struct TextSizes;

impl TextSizes {
    const TITLE: f64 = 17.5;
    const SUBTITLE: f64 = 14.5;
    const CAPTION: f64 = 15.0;
    const AXIS: f64 = 15.0;
    const TICKS: f64 = 14.0;
    const LEGEND: f64 = 14.0;
}

/// The font family every figure registers and asks for.
const FAMILY: &str = "sans-serif";

/// Registers the bundled DejaVu Sans with plotters (once per process).
pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font shipped by the `dejavu` crate; a
        // failure would leave text measurement to fail with a clear error.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// Canvas units of `px` figure pixels.
fn c(px: f64) -> i32 {
    (px * f64::from(SUBPIXELS)).round() as i32
}

fn cu(px: f64) -> u32 {
    c(px).max(0) as u32
}

fn font(size_px: f64) -> TextStyle<'static> {
    (FAMILY, f64::from(cu(size_px)).max(1.0)).into_font().into()
}

fn drawing<T, E: std::fmt::Display>(result: std::result::Result<T, E>) -> Result<T> {
    result.map_err(|e| Error::Figure(format!("drawing the figure failed: {e}")))
}

/// A number as a tick label: at most 3 decimals, no trailing zeros, a real minus sign.
pub(crate) fn tick(value: f64) -> String {
    let text = format!("{value:.3}");
    let text = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    };
    match text.as_str() {
        "-0" => "0".into(),
        t if t.starts_with('-') => format!("\u{2212}{}", &t[1..]),
        _ => text,
    }
}

/// The range an axis shows for `values`.
fn range_of(axis: &Axis, values: &[f64]) -> (f64, f64) {
    if let Some(range) = axis.range {
        return range;
    }
    let all = values.iter().chain(&axis.include).copied();
    let (mut low, mut high) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !(low.is_finite() && high.is_finite()) {
        return (0.0, 1.0);
    }
    if high - low < 1e-12 {
        let half = if low.abs() > 1e-12 {
            0.05 * low.abs()
        } else {
            0.5
        };
        low -= half;
        high += half;
    } else if axis.pad {
        let margin = 0.05 * (high - low);
        low -= margin;
        high += margin;
    }
    (low, high)
}

/// Lays out and draws `figure` as an SVG document.
///
/// # Errors
/// [`Error::Figure`] for a figure with no panel or a zero size, or when drawing fails.
pub(crate) fn render_svg(figure: &Figure) -> Result<String> {
    if figure.panels.is_empty() || figure.width_px == 0 || figure.height_px == 0 {
        return Err(Error::Figure(format!(
            "a {} figure of {} panels at {}x{} px cannot be drawn",
            figure.kind,
            figure.panels.len(),
            figure.width_px,
            figure.height_px
        )));
    }
    register_font();
    let (canvas, body) = SvgCanvas::new(figure.width_px, figure.height_px);
    let root = canvas.into_drawing_area();
    drawing(root.fill(&WHITE))?;
    let top = draw_titles(&root, figure, &body)?;
    draw_grid(&root, figure, top, &body)?;
    drop(root);
    let body = body.borrow();
    Ok(document(
        figure.width_px,
        figure.height_px,
        &figure_title(figure),
        figure.kind,
        &body,
    ))
}

/// Draws the title and subtitle, wrapped to the width; returns where the panels start (canvas units from the top).
fn draw_titles(root: &Area, figure: &Figure, body: &Rc<RefCell<SvgBody>>) -> Result<i32> {
    let (width, _) = root.dim_in_pixel();
    body.borrow_mut().begin_group("title");
    let mut top = c(6.0);
    let title_style = font(TextSizes::TITLE).pos(Pos::new(HPos::Center, VPos::Top));
    let room = width as i32 - c(16.0);
    for line in wrap(root, &figure.title, &title_style, room)? {
        drawing(root.draw(&Text::new(
            line,
            (width as i32 / 2, top),
            title_style.clone(),
        )))?;
        top += c(TextSizes::TITLE * 1.25);
    }
    if let Some(subtitle) = &figure.subtitle {
        let grey = Rgb::GREY.plotters();
        let style = font(TextSizes::SUBTITLE)
            .color(&grey)
            .pos(Pos::new(HPos::Center, VPos::Top));
        for line in wrap(root, subtitle, &style, room)? {
            drawing(root.draw(&Text::new(line, (width as i32 / 2, top), style.clone())))?;
            top += c(TextSizes::SUBTITLE * 1.25);
        }
    }
    body.borrow_mut().end_group();
    Ok(top + c(4.0))
}

/// Draws the panels in their grid below `top`, and the legend in the grid's spare cell or in rows below it.
fn draw_grid(root: &Area, figure: &Figure, top: i32, body: &Rc<RefCell<SvgBody>>) -> Result<()> {
    let (width, _) = root.dim_in_pixel();
    let legend = legend_entries(figure);
    let columns = figure.columns.clamp(1, figure.panels.len());
    let rows = figure.panels.len().div_ceil(columns);
    let spare_cell = rows * columns > figure.panels.len();
    let (_, rest) = root.split_vertically(top);
    let (grid, legend_area) = if spare_cell || legend.is_empty() {
        let h = rest.dim_in_pixel().1;
        rest.split_vertically(h)
    } else {
        let rows_needed = legend_rows(root, &legend, width as i32 - c(20.0))?;
        let legend_h = c(8.0) + rows_needed.len() as i32 * c(TextSizes::LEGEND * 1.6);
        let h = rest.dim_in_pixel().1 as i32 - legend_h;
        rest.split_vertically(h.max(1))
    };
    let cells = grid.split_evenly((rows, columns));
    for (panel, cell) in figure.panels.iter().zip(&cells) {
        draw_panel(cell, panel, body)?;
    }
    if legend.is_empty() {
        return Ok(());
    }
    body.borrow_mut().begin_group("legend");
    if spare_cell {
        // `spare_cell` means the grid has a cell past the last panel.
        draw_legend_column(&cells[figure.panels.len()], &legend)?;
    } else {
        let width = legend_area.dim_in_pixel().0 as i32;
        let rows = legend_rows(root, &legend, width - c(20.0))?;
        draw_legend_rows(&legend_area, &legend, &rows, width)?;
    }
    body.borrow_mut().end_group();
    Ok(())
}

/// `text` broken at spaces into lines no wider than `width` canvas units.
fn wrap(area: &Area, text: &str, style: &TextStyle<'_>, width: i32) -> Result<Vec<String>> {
    let mut lines: Vec<String> = Vec::new();
    let mut current = String::new();
    for word in text.split(' ') {
        let candidate = if current.is_empty() {
            word.to_string()
        } else {
            format!("{current} {word}")
        };
        let (w, _) = drawing(area.estimate_text_size(&candidate, style))?;
        if w as i32 > width && !current.is_empty() {
            lines.push(std::mem::replace(&mut current, word.to_string()));
        } else {
            current = candidate;
        }
    }
    if !current.is_empty() || lines.is_empty() {
        lines.push(current);
    }
    Ok(lines)
}

fn figure_title(figure: &Figure) -> String {
    match &figure.subtitle {
        Some(sub) => format!("{} — {sub}", figure.title),
        None => figure.title.clone(),
    }
}

type Area = DrawingArea<SvgCanvas, Shift>;

/// A panel's chart: plotters' context over the panel's axes.
type Chart<'a> = ChartContext<'a, SvgCanvas, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The x and y ranges a panel shows.
#[derive(Debug, Clone, Copy)]
struct Ranges {
    x: (f64, f64),
    y: (f64, f64),
}

fn draw_panel(cell: &Area, panel: &Panel, body: &Rc<RefCell<SvgBody>>) -> Result<()> {
    body.borrow_mut().begin_group("panel");
    let cell = cell.margin(c(4.0), c(10.0), c(2.0), c(4.0));
    let cell = draw_caption(cell, panel.caption.as_deref())?;
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for series in &panel.series {
        series.shape.extent(&mut xs, &mut ys);
    }
    let mut ranges = Ranges {
        x: range_of(&panel.x, &xs),
        y: range_of(&panel.y, &ys),
    };
    let (x_area, y_area) = label_areas(&cell, ranges)?;
    if panel.equal_aspect {
        ranges = equal_aspect(&cell, ranges, x_area, y_area);
    }
    let mut chart = drawing(
        ChartBuilder::on(&cell)
            .margin_top(c(6.0))
            .margin_right(c(14.0))
            .x_label_area_size(x_area)
            .y_label_area_size(y_area)
            .build_cartesian_2d(ranges.x.0..ranges.x.1, ranges.y.0..ranges.y.1),
    )?;
    draw_mesh(&mut chart, panel)?;
    for series in &panel.series {
        body.borrow_mut()
            .begin_series(&series.name, series.shape.kind());
        draw_shape(&mut chart, &series.shape, ranges, body)?;
        body.borrow_mut().end_group();
    }
    body.borrow_mut().end_group();
    Ok(())
}

/// Draws the caption, if any, on top of `cell`; returns the area below it.
fn draw_caption(cell: Area, caption: Option<&str>) -> Result<Area> {
    let Some(caption) = caption else {
        return Ok(cell);
    };
    let (w, _) = cell.dim_in_pixel();
    let style = font(TextSizes::CAPTION).pos(Pos::new(HPos::Center, VPos::Top));
    drawing(cell.draw(&Text::new(caption.to_string(), (w as i32 / 2, 0), style)))?;
    Ok(cell.split_vertically(c(TextSizes::CAPTION * 1.45)).1)
}

/// The heights of the x labels' area and the widths of the y labels' (canvas units): room for the widest of a few tick labels.
fn label_areas(cell: &Area, ranges: Ranges) -> Result<(i32, i32)> {
    let (y0, y1) = ranges.y;
    let tick_style = font(TextSizes::TICKS);
    let widest = [y0, y1, 0.5 * (y0 + y1)]
        .iter()
        .map(|&v| {
            cell.estimate_text_size(&tick(v), &tick_style)
                .map(|(w, _)| w)
        })
        .collect::<std::result::Result<Vec<_>, _>>();
    let widest = drawing(widest)?.into_iter().max().unwrap_or(0) as i32;
    let y_area = widest + c(TextSizes::AXIS * 1.2 + 12.0);
    let x_area = c(TextSizes::TICKS * 1.2 + TextSizes::AXIS * 1.2 + 10.0);
    Ok((x_area, y_area))
}

/// `ranges` widened on one axis so that a unit is as long on both.
fn equal_aspect(cell: &Area, ranges: Ranges, x_area: i32, y_area: i32) -> Ranges {
    let ((mut x0, mut x1), (mut y0, mut y1)) = (ranges.x, ranges.y);
    let (w, h) = cell.dim_in_pixel();
    let plot_w = f64::from((w as i32 - y_area - c(14.0)).max(1));
    let plot_h = f64::from((h as i32 - x_area - c(6.0)).max(1));
    let per_x = (x1 - x0) / plot_w;
    let per_y = (y1 - y0) / plot_h;
    if per_x > per_y {
        let extra = per_x * plot_h - (y1 - y0);
        y0 -= extra / 2.0;
        y1 += extra / 2.0;
    } else {
        let extra = per_y * plot_w - (x1 - x0);
        x0 -= extra / 2.0;
        x1 += extra / 2.0;
    }
    Ranges {
        x: (x0, x1),
        y: (y0, y1),
    }
}

/// The axes, their labels and ticks, and the light grid.
fn draw_mesh(chart: &mut Chart<'_>, panel: &Panel) -> Result<()> {
    let formatter = |v: &f64| tick(*v);
    let grid_style = ShapeStyle {
        color: BLACK.mix(0.1),
        filled: false,
        stroke_width: cu(1.0),
    };
    drawing(
        chart
            .configure_mesh()
            .x_desc(panel.x.label.clone())
            .y_desc(panel.y.label.clone())
            .label_style(font(TextSizes::TICKS))
            .axis_desc_style(font(TextSizes::AXIS))
            .x_labels(6)
            .y_labels(6)
            .x_label_formatter(&formatter)
            .y_label_formatter(&formatter)
            .bold_line_style(grid_style)
            .light_line_style(WHITE.mix(0.0))
            .axis_style(ShapeStyle {
                color: BLACK.mix(0.8),
                filled: false,
                stroke_width: cu(1.0),
            })
            .set_all_tick_mark_size(c(3.0))
            .draw(),
    )
}

/// Draws one series' shape on the chart.
fn draw_shape(
    chart: &mut Chart<'_>,
    shape: &Shape,
    ranges: Ranges,
    body: &Rc<RefCell<SvgBody>>,
) -> Result<()> {
    match shape {
        Shape::Line {
            points,
            stroke,
            closed,
        } => draw_line(chart, points, stroke, *closed, body),
        Shape::Band {
            points,
            color,
            opacity,
        } => draw_band(chart, points, color.plotters().mix(*opacity).filled()),
        Shape::Markers {
            points,
            mark,
            color,
            size_px,
        } => draw_markers(chart, points, *mark, *color, *size_px),
        Shape::Span {
            x0: from,
            x1: to,
            color,
            opacity,
        } => {
            let style = color.plotters().mix(*opacity).filled();
            let corners = [
                (from.max(ranges.x.0), ranges.y.0),
                (to.min(ranges.x.1), ranges.y.1),
            ];
            drawing(chart.draw_series(std::iter::once(Rectangle::new(corners, style))))?;
            Ok(())
        }
        Shape::Label { x, y, text, color } => {
            let color = color.plotters();
            let style = font(TextSizes::TICKS)
                .color(&color)
                .pos(Pos::new(HPos::Left, VPos::Bottom));
            let label = Text::new(text.clone(), (*x, *y), style);
            drawing(chart.draw_series(std::iter::once(label)))?;
            Ok(())
        }
    }
}

/// A polyline, broken at NaNs, dashed through the backend's shared state.
fn draw_line(
    chart: &mut Chart<'_>,
    points: &[(f64, f64)],
    stroke: &Stroke,
    closed: bool,
    body: &Rc<RefCell<SvgBody>>,
) -> Result<()> {
    let mut points = points.to_vec();
    if closed {
        if let Some(&first) = points.first() {
            points.push(first);
        }
    }
    body.borrow_mut().dash = dash_attribute(stroke);
    let style = stroke_style(stroke);
    for run in finite_runs(&points) {
        drawing(chart.draw_series(LineSeries::new(run, style)))?;
    }
    body.borrow_mut().dash = None;
    Ok(())
}

/// A band as one polygon per run of finite points (a NaN ends one).
fn draw_band(chart: &mut Chart<'_>, points: &[(f64, f64, f64)], style: ShapeStyle) -> Result<()> {
    let runs = points
        .split(|p| !(p.0.is_finite() && p.1.is_finite() && p.2.is_finite()))
        .filter(|run| run.len() >= 2);
    for run in runs {
        let mut outline: Vec<(f64, f64)> = run.iter().map(|p| (p.0, p.2)).collect();
        outline.extend(run.iter().rev().map(|p| (p.0, p.1)));
        drawing(chart.draw_series(std::iter::once(Polygon::new(outline, style))))?;
    }
    Ok(())
}

/// Markers at the finite points.
fn draw_markers(
    chart: &mut Chart<'_>,
    points: &[(f64, f64)],
    mark: Mark,
    color: Rgb,
    size_px: f64,
) -> Result<()> {
    let r = c(size_px / 2.0).max(1);
    let color = color.plotters();
    let finite = points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    match mark {
        Mark::Dot => {
            drawing(chart.draw_series(finite.map(|&p| Circle::new(p, r, color.filled()))))?
        }
        Mark::Ring => drawing(
            chart.draw_series(finite.map(|&p| Circle::new(p, r, color.stroke_width(cu(1.2))))),
        )?,
        Mark::Cross => drawing(
            chart.draw_series(finite.map(|&p| Cross::new(p, r, color.stroke_width(cu(1.5))))),
        )?,
    };
    Ok(())
}

fn stroke_style(stroke: &Stroke) -> ShapeStyle {
    ShapeStyle {
        color: stroke.color.plotters().mix(stroke.opacity),
        filled: false,
        stroke_width: cu(stroke.width_px).max(1),
    }
}

fn dash_attribute(stroke: &Stroke) -> Option<String> {
    stroke.dash.pattern_px(stroke.width_px).map(|pattern| {
        pattern
            .iter()
            .map(|px| c(*px).max(1).to_string())
            .collect::<Vec<_>>()
            .join(" ")
    })
}

/// The runs of finite points (a NaN ends one).
fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![Vec::new()];
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            if let Some(run) = runs.last_mut() {
                run.push((x, y));
            }
        } else if runs.last().is_some_and(|r| !r.is_empty()) {
            runs.push(Vec::new());
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

/// A legend entry: its text and how its swatch looks.
#[derive(Debug, Clone, PartialEq)]
struct LegendEntry {
    text: String,
    shape: Shape,
}

/// The legend: one entry per distinct legend text, in order of appearance.
fn legend_entries(figure: &Figure) -> Vec<LegendEntry> {
    let mut entries: Vec<LegendEntry> = Vec::new();
    for series in figure.panels.iter().flat_map(|p| &p.series) {
        let Some(text) = &series.legend else {
            continue;
        };
        if matches!(series.shape, Shape::Label { .. }) {
            continue;
        }
        if !entries.iter().any(|e| &e.text == text) {
            entries.push(LegendEntry {
                text: text.clone(),
                shape: series
                    .swatch
                    .clone()
                    .unwrap_or_else(|| series.shape.clone()),
            });
        }
    }
    entries
}

const SWATCH_PX: f64 = 24.0;

fn entry_width(root: &Area, entry: &LegendEntry) -> Result<i32> {
    let (w, _) = drawing(root.estimate_text_size(&entry.text, &font(TextSizes::LEGEND)))?;
    Ok(c(SWATCH_PX + 6.0 + 16.0) + w as i32)
}

/// Entries per row, filling rows of `width` canvas units.
fn legend_rows(root: &Area, legend: &[LegendEntry], width: i32) -> Result<Vec<Vec<usize>>> {
    let mut rows: Vec<Vec<usize>> = vec![Vec::new()];
    let mut used = 0;
    for (i, entry) in legend.iter().enumerate() {
        let w = entry_width(root, entry)?;
        if used + w > width && rows.last().is_some_and(|r| !r.is_empty()) {
            rows.push(Vec::new());
            used = 0;
        }
        used += w;
        if let Some(row) = rows.last_mut() {
            row.push(i);
        }
    }
    Ok(rows)
}

fn draw_swatch(area: &Area, shape: &Shape, x: i32, y: i32) -> Result<()> {
    let end = x + c(SWATCH_PX);
    match shape {
        Shape::Line { stroke, .. } => {
            // The legend cannot dash through the backend's shared state, so
            // dashes are drawn as segments here.
            let style = stroke_style(stroke);
            match stroke.dash.pattern_px(stroke.width_px) {
                None => drawing(area.draw(&PathElement::new(vec![(x, y), (end, y)], style)))?,
                Some(pattern) => {
                    let mut at = x;
                    let mut k = 0;
                    while at < end {
                        let len = c(pattern[k % pattern.len()]).max(1);
                        if k % 2 == 0 {
                            drawing(area.draw(&PathElement::new(
                                vec![(at, y), ((at + len).min(end), y)],
                                style,
                            )))?;
                        }
                        at += len;
                        k += 1;
                    }
                }
            }
        }
        Shape::Band { color, opacity, .. } | Shape::Span { color, opacity, .. } => {
            drawing(area.draw(&Rectangle::new(
                [(x, y - c(5.0)), (end, y + c(5.0))],
                color.plotters().mix(*opacity).filled(),
            )))?;
        }
        Shape::Markers {
            mark,
            color,
            size_px,
            ..
        } => {
            let r = c(*size_px / 2.0).max(1);
            let centre = ((x + end) / 2, y);
            let color = color.plotters();
            match mark {
                Mark::Dot => drawing(area.draw(&Circle::new(centre, r, color.filled())))?,
                Mark::Ring => {
                    drawing(area.draw(&Circle::new(centre, r, color.stroke_width(cu(1.2)))))?
                }
                Mark::Cross => {
                    drawing(area.draw(&Cross::new(centre, r, color.stroke_width(cu(1.5)))))?
                }
            }
        }
        Shape::Label { .. } => {}
    }
    Ok(())
}

fn draw_legend_rows(
    area: &Area,
    legend: &[LegendEntry],
    rows: &[Vec<usize>],
    width: i32,
) -> Result<()> {
    let line_h = c(TextSizes::LEGEND * 1.6);
    let text_style = font(TextSizes::LEGEND).pos(Pos::new(HPos::Left, VPos::Center));
    for (r, row) in rows.iter().enumerate() {
        let widths = row
            .iter()
            .map(|&i| entry_width(area, &legend[i]))
            .collect::<Result<Vec<_>>>()?;
        let total: i32 = widths.iter().sum();
        let mut x = ((width - total) / 2).max(c(6.0));
        let y = c(4.0) + r as i32 * line_h + line_h / 2;
        for (&i, w) in row.iter().zip(widths) {
            draw_swatch(area, &legend[i].shape, x, y)?;
            drawing(area.draw(&Text::new(
                legend[i].text.clone(),
                (x + c(SWATCH_PX + 6.0), y),
                text_style.clone(),
            )))?;
            x += w;
        }
    }
    Ok(())
}

fn draw_legend_column(cell: &Area, legend: &[LegendEntry]) -> Result<()> {
    let line_h = c(TextSizes::LEGEND * 1.7);
    let (w, h) = cell.dim_in_pixel();
    let text_style = font(TextSizes::LEGEND).pos(Pos::new(HPos::Left, VPos::Center));
    let total = legend.len() as i32 * line_h;
    let mut y = ((h as i32 - total) / 2).max(c(4.0)) + line_h / 2;
    let widest = legend
        .iter()
        .map(|e| entry_width(cell, e))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .max()
        .unwrap_or(0);
    let x = ((w as i32 - widest) / 2).max(c(6.0));
    for entry in legend {
        draw_swatch(cell, &entry.shape, x, y)?;
        drawing(cell.draw(&Text::new(
            entry.text.clone(),
            (x + c(SWATCH_PX + 6.0), y),
            text_style.clone(),
        )))?;
        y += line_h;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_as_numbers() {
        assert_eq!(tick(10.0), "10");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(-80.0), "\u{2212}80");
        assert_eq!(tick(-0.0001), "0");
        assert_eq!(tick(0.1 + 0.2), "0.3");
    }

    #[test]
    fn ranges_follow_the_data_and_its_includes() {
        let axis = Axis::auto("occlusion (%)").including(&[0.0]);
        let (lo, hi) = range_of(&axis, &[40.0, 80.0]);
        assert!(lo < 0.0 && hi > 80.0);
        assert_eq!(range_of(&Axis::tight("t (s)"), &[1.0, 3.0]), (1.0, 3.0));
        let (lo, hi) = range_of(&Axis::tight("t (s)"), &[2.0]);
        assert!(lo < 2.0 && hi > 2.0);
        assert_eq!(
            range_of(&Axis::auto("x").fixed(-1.0, 1.0), &[5.0]),
            (-1.0, 1.0)
        );
    }

    #[test]
    fn nan_splits_a_line() {
        let runs = finite_runs(&[(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0), (3.0, 4.0)]);
        assert_eq!(runs, vec![vec![(0.0, 1.0)], vec![(2.0, 3.0), (3.0, 4.0)]]);
    }
}
