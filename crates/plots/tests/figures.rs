//! Every figure, read back: the SVG as XML, the PNG decoded.

use armcal_plots::{
    Figure, HEIGHT, PlotError, Series, WIDTH, before_after, convergence, distribution,
    error_vs_noise,
};

/// The SVG's text elements, trimmed (plotters puts each text on its own line).
fn svg_texts(figure: &Figure) -> Vec<String> {
    let doc = roxmltree::Document::parse(&figure.svg).expect("the SVG parses as XML");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect()
}

/// Elements named `tag` whose `attr` is `value`.
fn svg_count(figure: &Figure, tag: &str, attr: &str, value: &str) -> usize {
    let doc = roxmltree::Document::parse(&figure.svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name(tag) && n.attribute(attr) == Some(value))
        .count()
}

/// The points of the polylines stroked in `colour`.
fn polyline_points(figure: &Figure, colour: &str) -> Vec<usize> {
    let doc = roxmltree::Document::parse(&figure.svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline") && n.attribute("stroke") == Some(colour))
        .map(|n| {
            n.attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .count()
        })
        .collect()
}

struct Decoded {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

fn decode(figure: &Figure) -> Decoded {
    let decoder = png::Decoder::new(std::io::Cursor::new(&figure.png));
    let mut reader = decoder.read_info().expect("the PNG decodes");
    let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut rgb).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    rgb.truncate(info.buffer_size());
    Decoded {
        width: info.width,
        height: info.height,
        rgb,
    }
}

impl Decoded {
    fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y * self.width + x) as usize;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Share of pixels in rows `rows` that are not the white background.
    fn inked(&self, rows: std::ops::Range<u32>) -> f64 {
        let mut inked = 0;
        for y in rows.clone() {
            for x in 0..self.width {
                inked += usize::from(self.pixel(x, y) != [255, 255, 255]);
            }
        }
        inked as f64 / f64::from(self.width * (rows.end - rows.start))
    }

    /// Near-black pixels in rows `rows`: where text is.
    fn dark(&self, rows: std::ops::Range<u32>) -> usize {
        rows.flat_map(|y| (0..self.width).map(move |x| (x, y)))
            .filter(|&(x, y)| self.pixel(x, y).iter().all(|c| *c < 90))
            .count()
    }
}

/// What every figure must be: XML with its title and the given legend texts in sans-serif,
/// a PNG of the right size with ink in the plot and dark text in the title band.
fn check(figure: &Figure, title: &str, legend: &[&str]) {
    check_inked(figure, title, legend, 0.02);
}

/// `check` with the share of non-background pixels the PNG must reach.
fn check_inked(figure: &Figure, title: &str, legend: &[&str], ink: f64) {
    let texts = svg_texts(figure);
    for expected in std::iter::once(&title).chain(legend) {
        assert!(
            texts.iter().any(|t| t == expected),
            "{expected:?} not among {texts:?}"
        );
    }
    let doc = roxmltree::Document::parse(&figure.svg).unwrap();
    assert!(
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .all(|n| n.attribute("font-family") == Some("sans-serif"))
    );
    let png = decode(figure);
    assert_eq!((png.width, png.height), (WIDTH, HEIGHT));
    let inked = png.inked(0..HEIGHT);
    assert!(inked > ink, "the PNG of {title:?} is nearly blank: {inked}");
    assert!(png.dark(0..35) > 50, "no title text in the PNG");
}

fn solvers() -> Vec<Series> {
    let noise = [0.5, 1.0, 2.0, 4.0];
    vec![
        Series::new("zhu2019", noise.map(|k| (k, 0.06 * k))),
        Series::new("lm", noise.map(|k| (k, 0.03 * k))),
    ]
}

#[test]
fn convergence_has_title_legend_and_one_marker_per_point() {
    let series = [
        Series::new(
            "simulation",
            [(1.0, 0.3), (2.0, 2e-2), (3.0, 1e-3), (4.0, 7e-5)],
        ),
        Series::new(
            "hardware",
            (1..=20).map(|i| (f64::from(i), 0.5 * 0.8f64.powi(i))),
        ),
    ];
    let figure = convergence("Rotation estimate", "‖Δω‖ (rad)", &series).unwrap();
    check(
        &figure,
        "Rotation estimate",
        &["simulation", "hardware", "‖Δω‖ (rad)", "iteration"],
    );
    // The first series: circles in the first palette colour, one line through all four.
    assert_eq!(svg_count(&figure, "circle", "fill", "#1F77B4"), 4);
    // Each series' line, then its legend sample.
    assert_eq!(polyline_points(&figure, "#1F77B4"), [4, 2]);
    assert_eq!(polyline_points(&figure, "#FF7F0E"), [20, 2]);
}

#[test]
fn a_log_axis_skips_zero_and_negative_values_instead_of_failing() {
    let points = [
        (1.0, 0.1),
        (2.0, 0.0),
        (3.0, -1.0),
        (4.0, 0.01),
        (5.0, 1e-3),
    ];
    let figure = convergence("With a zero", "step", &[Series::new("step", points)]).unwrap();
    check(&figure, "With a zero", &["step"]);
    // The line through the three positive values, then the legend's sample.
    assert_eq!(polyline_points(&figure, "#1F77B4"), [3, 2]);
    assert_eq!(svg_count(&figure, "circle", "fill", "#1F77B4"), 3);
    assert!(!svg_texts(&figure).iter().any(|t| t == "no data"));
}

#[test]
fn non_finite_points_are_left_out() {
    let series = [Series::new(
        "odd",
        [
            (1.0, f64::NAN),
            (2.0, 0.5),
            (f64::INFINITY, 0.2),
            (4.0, 0.1),
            (5.0, f64::NEG_INFINITY),
            (6.0, 0.05),
        ],
    )];
    let figure = convergence("Odd values", "step", &series).unwrap();
    check(&figure, "Odd values", &["odd"]);
    assert_eq!(polyline_points(&figure, "#1F77B4"), [3, 2]);
    assert!(!figure.svg.contains("NaN") && !figure.svg.contains("inf"));
}

#[test]
fn before_after_draws_two_bars_per_point_with_its_label() {
    let labels: Vec<String> = (1..=6).map(|i| format!("P{i}")).collect();
    let before = [52.0, 61.0, 48.0, 65.8, 55.0, 50.0];
    let after = [0.07, 0.11, 0.06, 0.08, 0.05, 0.09];
    let figure = before_after("Validation", "mismatch (mm)", &labels, &before, &after).unwrap();
    let mut legend = vec!["before", "after", "mismatch (mm)"];
    legend.extend(labels.iter().map(String::as_str));
    check(&figure, "Validation", &legend);
    // Six bars of each colour, and one legend swatch each.
    assert_eq!(svg_count(&figure, "rect", "fill", "#1F77B4"), 7);
    assert_eq!(svg_count(&figure, "rect", "fill", "#FF7F0E"), 7);
}

#[test]
fn before_after_leaves_out_bars_it_cannot_draw_on_a_log_axis() {
    let labels: Vec<String> = ["A", "B", "C"].map(String::from).to_vec();
    let figure = before_after(
        "Odd",
        "mm",
        &labels,
        &[1.0, 0.0, f64::NAN],
        &[1e-3, -1.0, 2e-3],
    )
    .unwrap();
    check(&figure, "Odd", &["A", "B", "C", "before", "after"]);
    assert_eq!(svg_count(&figure, "rect", "fill", "#1F77B4"), 2);
    assert_eq!(svg_count(&figure, "rect", "fill", "#FF7F0E"), 3);
}

#[test]
fn before_after_rejects_lengths_that_differ() {
    let labels = vec!["P1".to_string()];
    let err = before_after("t", "y", &labels, &[1.0, 2.0], &[0.1]).unwrap_err();
    assert!(
        matches!(
            err,
            PlotError::LengthMismatch {
                labels: 1,
                before: 2,
                after: 1
            }
        ),
        "{err}"
    );
}

#[test]
fn error_vs_noise_draws_solvers_and_a_dashed_black_bound() {
    let bound = Series::new(
        "Cramér–Rao bound",
        [0.5, 1.0, 2.0, 4.0].map(|k| (k, 0.02 * k)),
    );
    let figure = error_vs_noise(
        "Error against noise",
        "noise factor",
        "RMS (mm)",
        &solvers(),
        Some(&bound),
    )
    .unwrap();
    check(
        &figure,
        "Error against noise",
        &["zhu2019", "lm", "Cramér–Rao bound", "noise factor"],
    );
    assert_eq!(polyline_points(&figure, "#1F77B4"), [4, 2]);
    // Dashes: many short black pieces, none of them a single line through all points.
    assert!(polyline_points(&figure, "#000000").len() > 10);
}

#[test]
fn a_series_keeps_its_colour_across_figures() {
    let a = error_vs_noise("a", "x", "y", &solvers(), None).unwrap();
    let b = convergence("b", "y", &solvers()).unwrap();
    for figure in [&a, &b] {
        assert_eq!(polyline_points(figure, "#FF7F0E"), [4, 2]);
    }
}

#[test]
fn distribution_draws_a_box_per_group_and_the_reference() {
    let groups = vec![
        ("zhu2019".to_string(), vec![1.0, 1.2, 0.9, 1.4, 1.1, 5.0]),
        ("lm".to_string(), vec![0.3, 0.35, 0.28, 0.4]),
    ];
    let figure = distribution("Spread", "error (mm)", &groups, Some(("bound RMS", 0.25))).unwrap();
    check(
        &figure,
        "Spread",
        &["zhu2019", "lm", "bound RMS", "error (mm)"],
    );
    // The outlier 5.0 of the first group, as a ring in its colour.
    assert_eq!(svg_count(&figure, "circle", "stroke", "#1F77B4"), 1);
    assert_eq!(svg_count(&figure, "circle", "stroke", "#FF7F0E"), 0);
}

#[test]
fn empty_inputs_give_a_frame_saying_no_data() {
    let labels: Vec<String> = vec![];
    let figures = [
        (
            "empty convergence",
            convergence("empty convergence", "y", &[]).unwrap(),
        ),
        (
            "empty series",
            convergence("empty series", "y", &[Series::new("s", [])]).unwrap(),
        ),
        (
            "empty bars",
            before_after("empty bars", "y", &labels, &[], &[]).unwrap(),
        ),
        (
            "empty noise",
            error_vs_noise("empty noise", "x", "y", &[], None).unwrap(),
        ),
        (
            "empty groups",
            distribution("empty groups", "y", &[], Some(("r", 1.0))).unwrap(),
        ),
        (
            "nan groups",
            distribution("nan groups", "y", &[("a".into(), vec![f64::NAN])], None).unwrap(),
        ),
    ];
    for (title, figure) in &figures {
        // A frame and three texts: little ink, but some.
        check_inked(figure, title, &["no data"], 0.005);
    }
}

#[test]
fn one_point_and_equal_values_still_draw() {
    let one = [Series::new("one", [(3.0, 0.2)])];
    let figure = convergence("One point", "y", &one).unwrap();
    // Grid, text and one marker: sparse.
    check_inked(&figure, "One point", &["one"], 0.015);
    assert_eq!(svg_count(&figure, "circle", "fill", "#1F77B4"), 1);

    let flat = [Series::new("flat", [(1.0, 0.02), (2.0, 0.02), (4.0, 0.02)])];
    let figure = error_vs_noise(
        "Flat",
        "x",
        "y",
        &flat,
        Some(&Series::new("b", [(2.0, 0.01)])),
    );
    check(&figure.unwrap(), "Flat", &["flat", "b"]);

    let labels = vec!["only".to_string()];
    check(
        &before_after("One bar", "y", &labels, &[5.0], &[5.0]).unwrap(),
        "One bar",
        &["only"],
    );

    let same = vec![
        ("same".to_string(), vec![2.0; 5]),
        ("zero".to_string(), vec![0.0]),
    ];
    check(
        &distribution("Equal", "y", &same, None).unwrap(),
        "Equal",
        &["same", "zero"],
    );
}

#[test]
fn many_categories_get_thinned_labels_not_overlapping_ones() {
    let labels: Vec<String> = (1..=60).map(|i| format!("point {i}")).collect();
    let values = vec![1.0; 60];
    let figure = before_after("Many", "y", &labels, &values, &values).unwrap();
    let texts = svg_texts(&figure);
    let shown = labels.iter().filter(|l| texts.contains(l)).count();
    assert!((5..30).contains(&shown), "{shown} of 60 labels shown");
    assert!(texts.contains(&"point 1".to_string()));
}

#[test]
fn write_creates_the_svg_and_the_png() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("figures");
    let figure = convergence("Written", "y", &solvers()).unwrap();
    figure.write(&target, "convergence").unwrap();
    let svg = std::fs::read_to_string(target.join("convergence.svg")).unwrap();
    let png = std::fs::read(target.join("convergence.png")).unwrap();
    assert_eq!((svg, png), (figure.svg, figure.png));
}

#[test]
fn write_reports_the_path_it_could_not_write() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a file");
    std::fs::write(&file, "").unwrap();
    let figure = convergence("t", "y", &[]).unwrap();
    let err = figure.write(&file, "x").unwrap_err();
    assert!(
        matches!(&err, PlotError::Io { path, .. } if path == &file),
        "{err}"
    );
}

#[test]
fn markup_characters_in_texts_are_escaped() {
    let series = [Series::new("a < b & c", [(1.0, 0.1), (2.0, 0.01)])];
    let figure = convergence("\"Δω\" <rad> & more", "y", &series).unwrap();
    check(&figure, "\"Δω\" <rad> & more", &["a < b & c"]);
}
