//! A small line chart written straight into an RGB image: log-log axes, one panel per group,
//! a legend, and a 3 × 5 pixel font (capitals, digits, a little punctuation) so that no font
//! file or font library is needed.

use image::{Rgb, RgbImage};

/// One line of a panel: a label and (x, y) points, x and y positive.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points, x ascending.
    pub points: Vec<(f64, f64)>,
}

/// One panel: a title and its lines (series with the same label share a colour across panels).
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Its lines.
    pub series: Vec<Series>,
}

/// Twelve distinguishable colours (the charts have up to nine series), so no two lines share
/// one.
const PALETTE: [[u8; 3]; 12] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
    [0, 0, 0],
    [255, 215, 0],
];

/// The glyph rows (3 bits each, MSB left) of `c`, uppercased; unknown characters are blank.
fn glyph(c: char) -> [u8; 5] {
    match c.to_ascii_uppercase() {
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [6, 1, 2, 4, 7],
        '3' => [6, 1, 2, 1, 6],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 6, 1, 6],
        '6' => [3, 4, 7, 5, 7],
        '7' => [7, 1, 2, 2, 2],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 6],
        '.' => [0, 0, 0, 0, 2],
        ',' => [0, 0, 0, 2, 4],
        '-' => [0, 0, 7, 0, 0],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        '/' => [1, 1, 2, 4, 4],
        ':' => [0, 2, 0, 2, 0],
        '=' => [0, 7, 0, 7, 0],
        '%' => [5, 1, 2, 4, 5],
        _ => [0; 5],
    }
}

/// Draws `text` with its top-left at (x, y), each font pixel `scale` image pixels.
fn text(img: &mut RgbImage, x: i64, y: i64, scale: i64, color: Rgb<u8>, text: &str) {
    for (i, c) in text.chars().enumerate() {
        let rows = glyph(c);
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    let (px, py) = (x + (i as i64 * 4 + col) * scale, y + r as i64 * scale);
                    rect(img, px, py, scale, scale, color);
                }
            }
        }
    }
}

fn rect(img: &mut RgbImage, x: i64, y: i64, w: i64, h: i64, color: Rgb<u8>) {
    for yy in y.max(0)..(y + h).min(img.height() as i64) {
        for xx in x.max(0)..(x + w).min(img.width() as i64) {
            img.put_pixel(xx as u32, yy as u32, color);
        }
    }
}

/// A line `width` pixels thick from a to b.
fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), width: i64, color: Rgb<u8>) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i64).max(1);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        rect(
            img,
            x as i64 - width / 2,
            y as i64 - width / 2,
            width,
            width,
            color,
        );
    }
}

fn nice_label(v: f64) -> String {
    if v >= 1.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

/// Renders `panels` side by side (each `w × h` pixels) with log axes titled `x_title` and
/// `y_title`, and a legend of every series label below.
pub fn render(panels: &[Panel], x_title: &str, y_title: &str, w: u32, h: u32) -> RgbImage {
    let labels: Vec<String> = {
        let mut l: Vec<String> = Vec::new();
        for p in panels {
            for s in &p.series {
                if !l.contains(&s.label) {
                    l.push(s.label.clone());
                }
            }
        }
        l
    };
    let legend_h = 20 * labels.len() as u32 + 20;
    let mut img = RgbImage::from_pixel(w * panels.len().max(1) as u32, h + legend_h, Rgb([255, 255, 255]));
    let black = Rgb([30, 30, 30]);
    let grey = Rgb([215, 215, 215]);
    let all: Vec<(f64, f64)> = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter().copied()))
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .collect();
    if all.is_empty() {
        return img;
    }
    let (x0, x1) = all
        .iter()
        .fold((f64::MAX, 0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = all
        .iter()
        .fold((f64::MAX, 0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (lx0, lx1) = (x0.log10(), x1.log10().max(x0.log10() + 1e-6));
    let (ly0, ly1) = (
        10f64.powf(y0.log10().floor()).log10(),
        10f64.powf(y1.log10().ceil()).log10(),
    );
    let (left, right, top, bottom) = (70.0, 16.0, 34.0, 46.0);
    for (pi, panel) in panels.iter().enumerate() {
        let ox = (pi as u32 * w) as f64;
        let pw = w as f64 - left - right;
        let ph = h as f64 - top - bottom;
        let px = |x: f64| ox + left + (x.log10() - lx0) / (lx1 - lx0) * pw;
        let py = |y: f64| top + ph - (y.log10() - ly0) / (ly1 - ly0) * ph;
        text(&mut img, (ox + left) as i64, 10, 3, black, &panel.title);
        // Decade grid lines on y, the x values of the data on x.
        let mut decade = ly0;
        while decade <= ly1 + 1e-9 {
            let v = 10f64.powf(decade);
            for m in [1.0, 2.0, 5.0] {
                let y = py(v * m);
                if v * m <= 10f64.powf(ly1) * 1.0001 {
                    line(&mut img, (ox + left, y), (ox + left + pw, y), 1, grey);
                    let label = nice_label(v * m);
                    text(
                        &mut img,
                        (ox + left) as i64 - 8 * label.len() as i64 - 6,
                        y as i64 - 5,
                        2,
                        black,
                        &label,
                    );
                }
            }
            decade += 1.0;
        }
        let mut xs: Vec<f64> = all.iter().map(|p| p.0).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        for x in xs {
            let sx = px(x);
            line(&mut img, (sx, top), (sx, top + ph), 1, grey);
            let label = nice_label(x);
            text(
                &mut img,
                sx as i64 - 4 * label.len() as i64,
                (top + ph) as i64 + 8,
                2,
                black,
                &label,
            );
        }
        line(&mut img, (ox + left, top), (ox + left, top + ph), 2, black);
        line(
            &mut img,
            (ox + left, top + ph),
            (ox + left + pw, top + ph),
            2,
            black,
        );
        text(
            &mut img,
            (ox + left + pw / 2.0) as i64 - 4 * x_title.len() as i64,
            (top + ph) as i64 + 28,
            2,
            black,
            x_title,
        );
        for s in &panel.series {
            let k = labels.iter().position(|l| *l == s.label).unwrap_or(0);
            let color = Rgb(PALETTE[k % PALETTE.len()]);
            for pair in s.points.windows(2) {
                line(
                    &mut img,
                    (px(pair[0].0), py(pair[0].1)),
                    (px(pair[1].0), py(pair[1].1)),
                    3,
                    color,
                );
            }
            for p in &s.points {
                rect(&mut img, px(p.0) as i64 - 3, py(p.1) as i64 - 3, 7, 7, color);
            }
        }
    }
    text(&mut img, 8, h as i64 + 4, 2, black, y_title);
    for (k, label) in labels.iter().enumerate() {
        let y = h as i64 + 22 + 20 * k as i64;
        rect(&mut img, 16, y + 2, 24, 6, Rgb(PALETTE[k % PALETTE.len()]));
        text(&mut img, 50, y, 2, black, label);
    }
    img
}
