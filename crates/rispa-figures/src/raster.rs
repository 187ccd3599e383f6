//! SVG to PNG with resvg, text set in the bundled DejaVu Sans (no system fonts are read).

use std::sync::{Arc, OnceLock};

use resvg::tiny_skia::{Pixmap, Transform};
use resvg::usvg::{fontdb, Options, Tree};

use crate::error::{Error, Result};

/// The font database every PNG is rendered with: DejaVu Sans regular and bold, nothing else.
fn fonts() -> Arc<fontdb::Database> {
    static FONTS: OnceLock<Arc<fontdb::Database>> = OnceLock::new();
    Arc::clone(FONTS.get_or_init(|| {
        let mut db = fontdb::Database::new();
        db.load_font_data(dejavu::sans::regular().to_vec());
        db.load_font_data(dejavu::sans::bold().to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        Arc::new(db)
    }))
}

/// Most pixels a PNG may have: 64 megapixels (an RGBA canvas of 256 MiB),
/// e.g. 8000 × 8000 px; a figure of 6000 × 6000 px fits at `--png-scale 1.33`.
pub const MAX_PNG_PIXELS: u64 = 64 * 1024 * 1024;

/// Refuses a PNG of `width_px` × `height_px` device pixels beyond [`MAX_PNG_PIXELS`].
///
/// # Errors
/// [`Error::Options`] in one line naming the size and the cap.
pub(crate) fn check_png_size(width_px: f64, height_px: f64) -> Result<()> {
    let pixels = width_px.round() * height_px.round();
    if pixels.is_finite() && pixels <= MAX_PNG_PIXELS as f64 {
        return Ok(());
    }
    Err(Error::Options(format!(
        "a {width_px:.0} x {height_px:.0} px PNG (figure size times --png-scale) is not allowed: \
         a PNG has at most {} megapixels ({MAX_PNG_PIXELS} px, e.g. 8192 x 8192); \
         lower --png-scale, --width-px or --height-px, or write an .svg",
        MAX_PNG_PIXELS / (1024 * 1024)
    )))
}

/// Rasterises `svg` at `scale` device pixels per figure pixel; returns the PNG and its size (px).
///
/// # Errors
/// [`Error::Figure`] for an SVG resvg cannot read, a zero or absurd size, or a failed encoding.
pub(crate) fn png_from_svg(svg: &str, scale: f64) -> Result<(Vec<u8>, u32, u32)> {
    let failed = |what: String| Error::Figure(format!("rendering the PNG failed: {what}"));
    let options = Options {
        fontdb: fonts(),
        font_family: "DejaVu Sans".into(),
        ..Options::default()
    };
    let tree = Tree::from_str(svg, &options).map_err(|e| failed(e.to_string()))?;
    let size = tree.size();
    let width_px = f64::from(size.width()) * scale;
    let height_px = f64::from(size.height()) * scale;
    check_png_size(width_px, height_px)?;
    let width = width_px.round() as u32;
    let height = height_px.round() as u32;
    let mut pixmap = Pixmap::new(width, height)
        .ok_or_else(|| failed(format!("a {width}x{height} px image cannot be made")))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        Transform::from_scale(scale as f32, scale as f32),
        &mut pixmap.as_mut(),
    );
    let png = pixmap.encode_png().map_err(|e| failed(e.to_string()))?;
    Ok((png, width, height))
}
