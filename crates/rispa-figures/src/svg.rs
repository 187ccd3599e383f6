//! A plotters drawing backend that writes SVG, with the hooks the figures need.
//!
//! plotters' own SVG backend writes every element in whole pixels and knows
//! nothing of series. This one draws on a canvas [`SUBPIXELS`] times larger
//! than the figure and scales it back with the `viewBox` (so a line moves in
//! quarter pixels, not whole ones), wraps each series in a
//! `<g data-series="…" data-kind="…">` group (what the tests count), and
//! draws dashed series with `stroke-dasharray` rather than as many short lines.

use std::cell::RefCell;
use std::fmt::Write as _;
use std::rc::Rc;

use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
    FontTransform,
};

/// Canvas units per figure pixel.
pub(crate) const SUBPIXELS: u32 = 4;

/// The font stack the SVG asks for: DejaVu Sans (bundled for PNGs), else a
/// look-alike of its metrics, else any sans-serif.
pub(crate) const FONT_STACK: &str = "DejaVu Sans, Verdana, Bitstream Vera Sans, sans-serif";

/// SVG `font-size` per plotters text size, for DejaVu Sans.
///
/// plotters measures text with ab_glyph, whose size is the height from the
/// font's descender to its ascender (2384 font units for DejaVu Sans); SVG's
/// `font-size` is the em (2048 units). Writing `size × 2048 / 2384` makes the
/// drawn text exactly as wide as plotters laid it out.
pub(crate) const EM_PER_TEXT_SIZE: f64 = 2048.0 / (1901.0 + 483.0);

/// What the figure code and the backend share: the elements written so far and the dash in force.
#[derive(Debug, Default)]
pub(crate) struct SvgBody {
    /// The elements, in drawing order.
    pub(crate) text: String,
    /// `stroke-dasharray` for the lines drawn now (canvas units), if dashed.
    pub(crate) dash: Option<String>,
    /// Open `<g>` groups.
    open_groups: usize,
}

impl SvgBody {
    /// Opens a group for one series.
    pub(crate) fn begin_series(&mut self, name: &str, kind: &str) {
        let _ = write!(
            self.text,
            "<g data-series=\"{}\" data-kind=\"{kind}\">",
            escape(name)
        );
        self.open_groups += 1;
    }

    /// Opens a group with a class (panels, legends, titles).
    pub(crate) fn begin_group(&mut self, class: &str) {
        let _ = write!(self.text, "<g class=\"{class}\">");
        self.open_groups += 1;
    }

    /// Closes the innermost group.
    pub(crate) fn end_group(&mut self) {
        if self.open_groups > 0 {
            self.text.push_str("</g>\n");
            self.open_groups -= 1;
        }
    }
}

/// The backend: draws into a shared [`SvgBody`].
pub(crate) struct SvgCanvas {
    width: u32,
    height: u32,
    body: Rc<RefCell<SvgBody>>,
}

impl SvgCanvas {
    /// A canvas for a figure of `width_px` × `height_px`, and the body it fills.
    pub(crate) fn new(width_px: u32, height_px: u32) -> (Self, Rc<RefCell<SvgBody>>) {
        let body = Rc::new(RefCell::new(SvgBody::default()));
        (
            Self {
                width: width_px * SUBPIXELS,
                height: height_px * SUBPIXELS,
                body: Rc::clone(&body),
            },
            body,
        )
    }
}

/// The whole document around `body`, `title` as its accessible name.
pub(crate) fn document(
    width_px: u32,
    height_px: u32,
    title: &str,
    kind: &str,
    body: &SvgBody,
) -> String {
    let mut out = String::with_capacity(body.text.len() + 512);
    let _ = write!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width_px}\" height=\"{height_px}\" \
         viewBox=\"0 0 {} {}\" font-family=\"{FONT_STACK}\" data-figure=\"{kind}\">\n<title>{}</title>\n",
        width_px * SUBPIXELS,
        height_px * SUBPIXELS,
        escape(title)
    );
    out.push_str(&body.text);
    for _ in 0..body.open_groups {
        out.push_str("</g>");
    }
    out.push_str("</svg>\n");
    out
}

/// The XML escaper of the figures' text and of the report's template
/// (`askama.toml`): the five XML specials as their named entities.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Xml;

impl askama::filters::Escaper for Xml {
    fn write_escaped_str<W: std::fmt::Write>(&self, mut dest: W, text: &str) -> std::fmt::Result {
        let mut plain_from = 0;
        for (at, c) in text.char_indices() {
            let entity = match c {
                '&' => "&amp;",
                '<' => "&lt;",
                '>' => "&gt;",
                '"' => "&quot;",
                '\'' => "&apos;",
                _ => continue,
            };
            dest.write_str(&text[plain_from..at])?;
            dest.write_str(entity)?;
            plain_from = at + c.len_utf8();
        }
        dest.write_str(&text[plain_from..])
    }
}

/// `text` with the five XML specials escaped.
pub(crate) fn escape(text: &str) -> String {
    use askama::filters::Escaper as _;
    let mut out = String::with_capacity(text.len());
    // Writing to a `String` cannot fail.
    let _ = Xml.write_escaped_str(&mut out, text);
    out
}

fn rgb(color: &BackendColor) -> String {
    let (r, g, b) = color.rgb;
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// ` opacity="…"` unless the colour is opaque.
fn opacity(name: &str, color: &BackendColor) -> String {
    if color.alpha >= 1.0 {
        String::new()
    } else {
        format!(" {name}=\"{:.3}\"", color.alpha.max(0.0))
    }
}

/// `points="…"`'s value: `x,y` pairs separated by spaces.
fn points_attribute(points: impl IntoIterator<Item = BackendCoord>) -> String {
    let mut text = String::new();
    for (x, y) in points {
        let _ = write!(text, "{x},{y} ");
    }
    text.trim_end().to_string()
}

/// The error type of a backend that cannot fail (writing to a `String`).
#[derive(Debug)]
pub(crate) struct NeverFails;

impl std::fmt::Display for NeverFails {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the SVG canvas failed")
    }
}

impl std::error::Error for NeverFails {}

type Drawn = Result<(), DrawingErrorKind<NeverFails>>;

impl SvgCanvas {
    fn stroke<S: BackendStyle>(&self, style: &S) -> String {
        let color = style.color();
        let dash = self
            .body
            .borrow()
            .dash
            .as_ref()
            .map(|d| format!(" stroke-dasharray=\"{d}\""))
            .unwrap_or_default();
        format!(
            "fill=\"none\" stroke=\"{}\" stroke-width=\"{}\"{}{dash} stroke-linejoin=\"round\" stroke-linecap=\"butt\"",
            rgb(&color),
            style.stroke_width().max(1),
            opacity("stroke-opacity", &color),
        )
    }

    /// A filled shape's paint (`fill`), or an outline's (`stroke`).
    fn paint<S: BackendStyle>(&self, style: &S, fill: bool) -> String {
        if fill {
            let color = style.color();
            format!(
                "fill=\"{}\"{} stroke=\"none\"",
                rgb(&color),
                opacity("fill-opacity", &color)
            )
        } else {
            self.stroke(style)
        }
    }

    fn push(&self, element: &str) {
        let mut body = self.body.borrow_mut();
        body.text.push_str(element);
        body.text.push('\n');
    }

    /// Pushes the element that `element` writes around a shape's paint (see
    /// [`SvgCanvas::paint`]); a style without alpha draws nothing.
    fn push_shape<S: BackendStyle>(
        &self,
        style: &S,
        fill: bool,
        element: impl FnOnce(&str) -> String,
    ) -> Drawn {
        if style.color().alpha > 0.0 {
            self.push(&element(&self.paint(style, fill)));
        }
        Ok(())
    }
}

impl DrawingBackend for SvgCanvas {
    type ErrorType = NeverFails;

    fn get_size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn ensure_prepared(&mut self) -> Drawn {
        Ok(())
    }

    fn present(&mut self) -> Drawn {
        Ok(())
    }

    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Drawn {
        if color.alpha > 0.0 {
            self.push(&format!(
                "<rect x=\"{}\" y=\"{}\" width=\"1\" height=\"1\" fill=\"{}\"{}/>",
                point.0,
                point.1,
                rgb(&color),
                opacity("fill-opacity", &color)
            ));
        }
        Ok(())
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Drawn {
        self.push_shape(style, false, |stroke| {
            format!(
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" {stroke}/>",
                from.0, from.1, to.0, to.1
            )
        })
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Drawn {
        self.push_shape(style, fill, |paint| {
            format!(
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {paint}/>",
                upper_left.0.min(bottom_right.0),
                upper_left.1.min(bottom_right.1),
                (bottom_right.0 - upper_left.0).abs(),
                (bottom_right.1 - upper_left.1).abs(),
            )
        })
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Drawn {
        self.push_shape(style, false, |stroke| {
            format!("<polyline points=\"{}\" {stroke}/>", points_attribute(path))
        })
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Drawn {
        self.push_shape(style, fill, |paint| {
            format!(
                "<circle cx=\"{}\" cy=\"{}\" r=\"{radius}\" {paint}/>",
                center.0, center.1
            )
        })
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Drawn {
        self.push_shape(style, true, |paint| {
            format!("<polygon points=\"{}\" {paint}/>", points_attribute(vert))
        })
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Drawn {
        let color = style.color();
        if color.alpha <= 0.0 || text.is_empty() {
            return Ok(());
        }
        let anchor = style.anchor();
        let h = match anchor.h_pos {
            HPos::Left => "start",
            HPos::Center => "middle",
            HPos::Right => "end",
        };
        // The baseline shift that puts the anchor at the top, middle or bottom
        // of the text (DejaVu's cap height is about 0.73 em).
        let dy = match anchor.v_pos {
            VPos::Top => "0.76em",
            VPos::Center => "0.36em",
            VPos::Bottom => "-0.02em",
        };
        let rotate = match style.transform() {
            FontTransform::None => String::new(),
            FontTransform::Rotate90 => format!(" transform=\"rotate(90 {} {})\"", pos.0, pos.1),
            FontTransform::Rotate180 => format!(" transform=\"rotate(180 {} {})\"", pos.0, pos.1),
            FontTransform::Rotate270 => format!(" transform=\"rotate(-90 {} {})\"", pos.0, pos.1),
        };
        let weight = match style.style() {
            plotters_backend::FontStyle::Bold => " font-weight=\"bold\"",
            _ => "",
        };
        self.push(&format!(
            "<text x=\"{}\" y=\"{}\" dy=\"{dy}\" text-anchor=\"{h}\" font-size=\"{:.1}\"{weight} fill=\"{}\"{}{rotate}>{}</text>",
            pos.0,
            pos.1,
            style.size() * EM_PER_TEXT_SIZE,
            rgb(&color),
            opacity("fill-opacity", &color),
            escape(text)
        ));
        Ok(())
    }
}
