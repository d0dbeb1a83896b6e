//! The PNG backend: plotters' bitmap backend with its own text drawing.
//!
//! plotters 0.3.7 draws ab_glyph text with each glyph's left side bearing dropped and its
//! position truncated to whole pixels, so letters sit unevenly ("b ound"). Here glyphs are laid
//! out with kerning at sub-pixel positions, and sized and anchored as the SVG backend writes
//! them (`font-size` = size / 1.24, the baseline 0.76 em below a top anchor, 0.5 ex below a
//! centre, 0.5 ex above a bottom), so the PNG shows what an SVG viewer shows. Everything else
//! is forwarded unchanged.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use plotters::backend::BitMapBackend;
use plotters::prelude::DrawingBackend;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

/// DejaVu Sans' x-height (1120 of 2048 units per em), for the SVG's `ex`.
const X_HEIGHT_EM: f64 = 1120.0 / 2048.0;

pub(crate) struct Raster<'a> {
    inner: BitMapBackend<'a>,
    font: &'static FontRef<'static>,
}

impl<'a> Raster<'a> {
    pub fn new(inner: BitMapBackend<'a>, font: &'static FontRef<'static>) -> Self {
        Self { inner, font }
    }

    /// The glyphs of `text` on a baseline from x = 0, and the width of the run.
    fn layout(&self, text: &str, size: f64) -> (PxScale, Vec<ab_glyph::Glyph>, f32) {
        let em = size / 1.24;
        // ab_glyph scales by the height (ascent − descent), CSS by the em.
        let per_em = f64::from(self.font.height_unscaled())
            / f64::from(self.font.units_per_em().unwrap_or(2048.0));
        let scale = PxScale::from((em * per_em) as f32);
        let scaled = self.font.as_scaled(scale);
        let mut caret = 0.0f32;
        let mut previous = None;
        let mut glyphs = Vec::with_capacity(text.len());
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = previous {
                caret += scaled.kern(p, id);
            }
            glyphs.push(id.with_scale_and_position(scale, point(caret, 0.0)));
            caret += scaled.h_advance(id);
            previous = Some(id);
        }
        (scale, glyphs, caret)
    }
}

type Error<'a> = DrawingErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>;

impl<'a> DrawingBackend for Raster<'a> {
    type ErrorType = <BitMapBackend<'a> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), Error<'a>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), Error<'a>> {
        self.inner.present()
    }

    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<(), Error<'a>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), Error<'a>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), Error<'a>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), Error<'a>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), Error<'a>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), Error<'a>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), Error<'a>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), Error<'a>> {
        let (_, _, width) = self.layout(text, style.size());
        // The height plotters' own estimate gives, so layouts match the SVG's.
        Ok((width.ceil() as u32, (style.size() / 1.24) as u32))
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), Error<'a>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let em = style.size() / 1.24;
        let (_, glyphs, width) = self.layout(text, style.size());
        let dx = match style.anchor().h_pos {
            HPos::Left => 0.0,
            HPos::Center => -f64::from(width) / 2.0,
            HPos::Right => -f64::from(width),
        };
        let baseline = match style.anchor().v_pos {
            VPos::Top => 0.76 * em,
            VPos::Center => 0.5 * X_HEIGHT_EM * em,
            VPos::Bottom => -0.5 * X_HEIGHT_EM * em,
        };
        let shift = point(dx as f32, baseline as f32);
        let transform = style.transform();
        for mut glyph in glyphs {
            glyph.position += shift;
            let Some(outline) = self.font.outline_glyph(glyph) else {
                continue;
            };
            let bounds = outline.px_bounds();
            let mut pixels = Vec::new();
            outline.draw(|x, y, coverage| {
                let x = bounds.min.x as i32 + x as i32;
                let y = bounds.min.y as i32 + y as i32;
                pixels.push((transform.transform(x, y), coverage));
            });
            for ((x, y), coverage) in pixels {
                let alpha = color.alpha * f64::from(coverage.min(1.0));
                if alpha > 0.0 {
                    let c = BackendColor {
                        alpha,
                        rgb: color.rgb,
                    };
                    self.inner.draw_pixel((pos.0 + x, pos.1 + y), c)?;
                }
            }
        }
        Ok(())
    }
}
