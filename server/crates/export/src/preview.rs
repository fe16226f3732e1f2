//! A PNG contact sheet for people who would rather look than read: both dancers as stick
//! figures (lead blue, follow orange) at evenly spaced instants, a front view (looking along −Z,
//! floor line drawn) above a top view (looking down, +Z towards the bottom) for each instant.
//! Every panel shows the same 2.4 m square centred on the couple, so sizes compare across panels.

use duodance_motion::rotation::Vec3;
use duodance_motion::{Dance, DancerMotion};
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

use crate::error::ExportError;

/// Side of the square of floor (or of air above it) that one panel shows, metres.
const PANEL_EXTENT_M: f32 = 2.4;
/// Height of the floor line from the bottom of a front-view panel, as a fraction of the panel.
const FLOOR_MARGIN: f32 = 0.08;
/// Bone stroke width as a fraction of the panel side.
const BONE_WIDTH: f32 = 0.012;
const LEAD_RGB: [u8; 3] = [26, 77, 217];
const FOLLOW_RGB: [u8; 3] = [242, 102, 26];
const BACKGROUND_RGB: [u8; 3] = [250, 250, 250];
const GUIDE_RGB: [u8; 3] = [190, 190, 190];

/// Layout of the contact sheet: `panels` columns × 2 views, each `panel_px` square.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PreviewOptions {
    /// Instants shown, evenly spaced from the first to the last frame (1…=24).
    pub panels: usize,
    /// Side of one square panel in pixels (64…=1024).
    pub panel_px: u32,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        PreviewOptions { panels: 6, panel_px: 240 }
    }
}

impl PreviewOptions {
    fn check(&self) -> Result<(), ExportError> {
        if !(1..=24).contains(&self.panels) {
            return Err(ExportError::InvalidPreviewOption {
                name: "panels",
                message: format!("{} is not in 1…24", self.panels),
            });
        }
        if !(64..=1024).contains(&self.panel_px) {
            return Err(ExportError::InvalidPreviewOption {
                name: "panel_px",
                message: format!("{} is not in 64…1024", self.panel_px),
            });
        }
        Ok(())
    }
}

/// Which projection a row shows.
#[derive(Clone, Copy)]
enum View {
    /// Screen x = world x, screen up = world y.
    Front,
    /// Screen x = world x, screen down = world z.
    Top,
}

pub fn render_png(dance: &Dance, options: &PreviewOptions) -> Result<Vec<u8>, ExportError> {
    options.check()?;
    let side = options.panel_px as f32;
    let width = options.panel_px * options.panels as u32;
    let height = options.panel_px * 2;
    let mut pixmap = Pixmap::new(width, height)
        .ok_or_else(|| ExportError::Png(format!("cannot allocate {width}×{height} pixels")))?;
    pixmap.fill(rgb(BACKGROUND_RGB));
    let last = dance.frame_count() - 1;
    for panel in 0..options.panels {
        let frame =
            if options.panels == 1 { 0 } else { (panel * last + (options.panels - 1) / 2) / (options.panels - 1) };
        let centre = couple_centre(dance, frame);
        for (row, view) in [View::Front, View::Top].into_iter().enumerate() {
            let origin = (panel as f32 * side, row as f32 * side);
            let project = |p: Vec3| -> (f32, f32) {
                let pixels_per_m = side / PANEL_EXTENT_M;
                let x = origin.0 + 0.5 * side + (p[0] - centre[0]) * pixels_per_m;
                let y = match view {
                    View::Front => origin.1 + side * (1.0 - FLOOR_MARGIN) - p[1] * pixels_per_m,
                    View::Top => origin.1 + 0.5 * side + (p[2] - centre[2]) * pixels_per_m,
                };
                (x, y)
            };
            draw_guides(&mut pixmap, origin, side, view);
            for (motion, colour) in [(&dance.lead, LEAD_RGB), (&dance.follow, FOLLOW_RGB)] {
                draw_stick_figure(&mut pixmap, motion, frame, &project, side * BONE_WIDTH, colour);
            }
        }
    }
    pixmap.encode_png().map_err(|e| ExportError::Png(e.to_string()))
}

/// Horizontal midpoint of the two pelvises at `frame` (y = 0).
fn couple_centre(dance: &Dance, frame: usize) -> Vec3 {
    let (lead, follow) = (dance.lead.root_translation[frame], dance.follow.root_translation[frame]);
    [0.5 * (lead[0] + follow[0]), 0.0, 0.5 * (lead[2] + follow[2])]
}

/// The panel's border and, in the front view, the floor line.
fn draw_guides(pixmap: &mut Pixmap, origin: (f32, f32), side: f32, view: View) {
    let paint = paint(GUIDE_RGB);
    let mut path = PathBuilder::new();
    if let Some(border) = Rect::from_xywh(origin.0 + 0.5, origin.1 + 0.5, side - 1.0, side - 1.0) {
        path.push_rect(border);
    }
    if let View::Front = view {
        let floor_y = origin.1 + side * (1.0 - FLOOR_MARGIN);
        path.move_to(origin.0, floor_y);
        path.line_to(origin.0 + side, floor_y);
    }
    if let Some(path) = path.finish() {
        pixmap.stroke_path(&path, &paint, &Stroke { width: 1.0, ..Stroke::default() }, Transform::identity(), None);
    }
}

/// One line per bone (joint to parent) and a dot at every leaf joint (head, hands, toes).
fn draw_stick_figure(
    pixmap: &mut Pixmap,
    motion: &DancerMotion,
    frame: usize,
    project: &dyn Fn(Vec3) -> (f32, f32),
    width: f32,
    colour: [u8; 3],
) {
    let positions = motion.frame_positions(frame);
    let parents = &motion.skeleton.parents;
    let mut bones = PathBuilder::new();
    for (joint, parent) in parents.iter().enumerate() {
        if let Some(parent) = parent {
            let (x0, y0) = project(positions[*parent]);
            let (x1, y1) = project(positions[joint]);
            bones.move_to(x0, y0);
            bones.line_to(x1, y1);
        }
    }
    let paint = paint(colour);
    let stroke = Stroke { width, line_cap: tiny_skia::LineCap::Round, ..Stroke::default() };
    if let Some(path) = bones.finish() {
        pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    }
    for joint in (0..parents.len()).filter(|&j| !parents.contains(&Some(j))) {
        let (x, y) = project(positions[joint]);
        if let Some(dot) = PathBuilder::from_circle(x, y, 1.5 * width) {
            pixmap.fill_path(&dot, &paint, tiny_skia::FillRule::Winding, Transform::identity(), None);
        }
    }
}

fn rgb([r, g, b]: [u8; 3]) -> Color {
    Color::from_rgba8(r, g, b, 255)
}

fn paint(colour: [u8; 3]) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color(rgb(colour));
    paint.anti_alias = true;
    paint
}
