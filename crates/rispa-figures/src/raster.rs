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
    let width = (f64::from(size.width()) * scale).round() as u32;
    let height = (f64::from(size.height()) * scale).round() as u32;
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
