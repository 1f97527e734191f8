//! Pictures, drawn with plotters only: one drawing ([`Picture`]) rendered as SVG
//! ([`write_svg`]) or PNG ([`write_png`]) in memory and written with
//! [`runtime::fsio::write_atomic`], so a picture on disk is always a whole one.
//!
//! Shared by `ecoscan train` (paper fig. 4–6, [`crate::train::plot`]) and the demo's
//! learning curves: the bundled font, the colours, the chart frame (caption, axes, mesh)
//! and the value range of the y axis. Text is drawn with the bundled DejaVu Sans Mono
//! (Bitstream Vera licence, `src/plot/fonts/`), so no system font is needed.
//!
//! Nothing here panics; a drawing or encoding failure is a [`PlotError`] naming the file.

use std::error::Error;
use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// The family name the bundled font is registered under.
pub const FONT: &str = "ecoscan-sans";
const FONT_BYTES: &[u8] = include_bytes!("fonts/DejaVuSansMono.ttf");

/// Series colours, in the order series are drawn (blue, red, green, purple, orange).
pub const PALETTE: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

/// A chart with f64 axes, as [`frame`] builds it.
pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bundled font is a valid TrueType file; if it were not, text would be missing
        // from the pictures and drawing would report the font error.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES);
    });
}

/// A plotters error while drawing, whatever the backend.
#[derive(Debug)]
pub struct DrawError(Box<dyn Error + Send + Sync>);

impl std::fmt::Display for DrawError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl Error for DrawError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        self.0.source()
    }
}

/// Turn a plotters drawing error into a [`DrawError`] (for `map_err`).
pub fn drawing<E: Error + Send + Sync + 'static>(e: DrawingAreaErrorKind<E>) -> DrawError {
    DrawError(Box::new(e))
}

/// Why a picture could not be written.
#[derive(Debug)]
pub enum PlotError {
    /// Drawing failed.
    Draw {
        /// The picture's file.
        file: PathBuf,
        /// The drawing error.
        source: DrawError,
    },
    /// Encoding the PNG failed.
    Encode {
        /// The picture's file.
        file: PathBuf,
        /// The encoder's error.
        source: image::ImageError,
    },
    /// Writing the file failed.
    Write(runtime::fsio::WriteError),
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::Draw { file, .. } => {
                write!(f, "{}: cannot draw the picture", file.display())
            }
            PlotError::Encode { file, .. } => {
                write!(f, "{}: cannot encode the PNG", file.display())
            }
            PlotError::Write(e) => e.fmt(f),
        }
    }
}

impl Error for PlotError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            PlotError::Draw { source, .. } => Some(source),
            PlotError::Encode { source, .. } => Some(source),
            PlotError::Write(e) => e.source(),
        }
    }
}

/// A picture that draws itself on any plotters backend.
pub trait Picture {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);

    /// Draw on `root` (the whole picture; the caller presents it).
    ///
    /// # Errors
    /// The backend's drawing error.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
    where
        DB::ErrorType: 'static;
}

/// Render `picture` as SVG and write it to `path` atomically.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn write_svg(path: &Path, picture: &impl Picture) -> Result<(), PlotError> {
    register_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, picture.size()).into_drawing_area();
        render(&root, picture).map_err(|source| PlotError::Draw {
            file: path.to_owned(),
            source,
        })?;
    }
    runtime::fsio::write_atomic(path, svg.as_bytes()).map_err(PlotError::Write)
}

/// Render `picture` as an RGB PNG and write it to `path` atomically.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn write_png(path: &Path, picture: &impl Picture) -> Result<(), PlotError> {
    use image::ImageEncoder as _;
    register_font();
    let (w, h) = picture.size();
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        render(&root, picture).map_err(|source| PlotError::Draw {
            file: path.to_owned(),
            source,
        })?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&rgb, w, h, image::ColorType::Rgb8)
        .map_err(|source| PlotError::Encode {
            file: path.to_owned(),
            source,
        })?;
    runtime::fsio::write_atomic(path, &png).map_err(PlotError::Write)
}

fn render<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    picture: &impl Picture,
) -> Result<(), DrawError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(drawing)?;
    picture.draw(root)?;
    root.present().map_err(drawing)
}

/// The chart every picture uses: the `caption` on top (none when the caller titles a wider
/// area itself), f64 axes over `x` (episodes: whole-number labels) and `y` with their
/// descriptions, a light mesh, the bundled font.
///
/// # Errors
/// The backend's drawing error.
pub fn frame<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: Option<&str>,
    x: (Range<f64>, &str),
    y: (Range<f64>, &str),
) -> Result<Chart<'a, DB>, DrawError>
where
    DB::ErrorType: 'static,
{
    frame_with_y_labels(area, caption, x, y, None)
}

/// [`frame`] with the y axis' labels from `y_label` (e.g. names of lanes) instead of numbers.
///
/// # Errors
/// The backend's drawing error.
pub fn frame_with_y_labels<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: Option<&str>,
    (x, x_desc): (Range<f64>, &str),
    (y, y_desc): (Range<f64>, &str),
    y_label: Option<&dyn Fn(&f64) -> String>,
) -> Result<Chart<'a, DB>, DrawError>
where
    DB::ErrorType: 'static,
{
    let mut builder = ChartBuilder::on(area);
    if let Some(caption) = caption {
        builder.caption(caption, (FONT, 20));
    }
    let mut chart = builder
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)
        .map_err(drawing)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_desc(y_desc)
        .label_style((FONT, 14));
    if let Some(f) = y_label {
        mesh.y_label_formatter(f);
    }
    mesh.draw().map_err(drawing)?;
    Ok(chart)
}

/// The y range of the finite `values`, widened on each side by 5 % of their span but at
/// least `min_pad`; `0..1` when there is no finite value or the range would be empty.
pub fn padded_range(values: impl IntoIterator<Item = f64>, min_pad: f64) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return 0.0..1.0;
    }
    let pad = (0.05 * (hi - lo)).max(min_pad);
    if hi + pad > lo - pad {
        lo - pad..hi + pad
    } else {
        0.0..1.0
    }
}

/// `points` cut into runs of finite values (a gap where a value is not finite), for line
/// series that must not bridge missing values.
pub fn finite_runs(points: impl IntoIterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for (x, y) in points {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_range_table() {
        // (values, min_pad, range)
        let cases: [(&[f64], f64, Range<f64>); 6] = [
            (&[], 0.0, 0.0..1.0),
            (&[f64::NAN, f64::INFINITY], 0.0, 0.0..1.0),
            (&[0.0, 100.0], 0.0, -5.0..105.0),
            (&[0.0, 100.0, f64::NAN], 10.0, -10.0..110.0),
            (&[3.0, 3.0], 0.0, 0.0..1.0),
            (&[3.0, 3.0], 1.0, 2.0..4.0),
        ];
        for (values, min_pad, expected) in cases {
            let r = padded_range(values.iter().copied(), min_pad);
            assert!(
                (r.start - expected.start).abs() < 1e-12 && (r.end - expected.end).abs() < 1e-12,
                "{values:?} pad {min_pad}: {r:?} vs {expected:?}"
            );
        }
    }

    #[test]
    fn finite_runs_break_at_missing_values() {
        let nan = f64::NAN;
        let points = [
            (1.0, 1.0),
            (2.0, nan),
            (3.0, 3.0),
            (4.0, 4.0),
            (5.0, nan),
            (6.0, nan),
        ];
        assert_eq!(
            finite_runs(points),
            vec![vec![(1.0, 1.0)], vec![(3.0, 3.0), (4.0, 4.0)]]
        );
        assert!(finite_runs([(1.0, nan)]).is_empty());
    }

    struct Dot;

    impl Picture for Dot {
        fn size(&self) -> (u32, u32) {
            (64, 48)
        }

        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>
        where
            DB::ErrorType: 'static,
        {
            root.draw(&Circle::new((32, 24), 5, PALETTE[0].filled()))
                .map_err(drawing)
        }
    }

    #[test]
    fn pictures_are_written_whole_as_svg_and_png() {
        let dir = std::env::temp_dir().join(format!("ecoscan-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let svg = dir.join("dot.svg");
        write_svg(&svg, &Dot).expect("svg");
        let text = std::fs::read_to_string(&svg).expect("read svg");
        assert!(
            text.starts_with("<svg") && text.trim_end().ends_with("</svg>"),
            "{text}"
        );
        let png = dir.join("dot.png");
        write_png(&png, &Dot).expect("png");
        let bytes = std::fs::read(&png).expect("read png");
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"));
        let missing = dir.join("no-such-dir").join("dot.svg");
        let e = write_svg(&missing, &Dot).expect_err("no directory");
        assert!(e.to_string().contains("no-such-dir"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
