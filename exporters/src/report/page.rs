//! The report's HTML: one self-contained page (inline SVG and data: images, one style sheet, no
//! script that runs), sections of figures each with its one-line reading, and each figure's
//! numbers as JSON Pointers into report.json (`data-values`) so that a test can hold the page to
//! the report. It owns the markup and escaping; the figures' content is `sections`'.

use serde_json::{Map, Value};

/// A figure: its drawing (inline SVG, or PNG bytes shown as a data: image), its reading, and the
/// report.json values it shows, keyed by JSON Pointer.
pub struct Figure {
    /// `fig-...`, unique in the page.
    pub id: String,
    /// The drawing.
    pub body: Drawing,
    /// The one-line reading under it.
    pub caption: String,
    /// JSON Pointer (RFC 6901) into report.json -> the value the figure shows.
    pub values: Map<String, Value>,
}

/// What a figure draws with.
pub enum Drawing {
    /// An SVG document from `plot`.
    Svg(String),
    /// A PNG image (an overlay frame).
    Png(Vec<u8>),
}

/// A section of the page: its title, a few sentences or a table, and its figures; or, when the
/// fit has nothing for it, why not.
pub struct Section {
    /// The anchor: capture, calibration, bones, residuals, angles, wingbeat, trajectories, mesh,
    /// overlay.
    pub id: &'static str,
    /// Its heading.
    pub title: &'static str,
    /// HTML put before the figures (already escaped).
    pub intro: String,
    /// Its figures, in order.
    pub figures: Vec<Figure>,
    /// Why the section has no figure (no calibration, no footage), shown instead.
    pub absent: Option<String>,
}

impl Section {
    /// A section with nothing yet.
    pub fn new(id: &'static str, title: &'static str) -> Section {
        Section {
            id,
            title,
            intro: String::new(),
            figures: Vec::new(),
            absent: None,
        }
    }
}

/// Text escaped for HTML element content and attribute values.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A table from a header and rows of cells (escaped here).
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut t = String::from("<table><thead><tr>");
    for h in header {
        t.push_str(&format!("<th>{}</th>", esc(h)));
    }
    t.push_str("</tr></thead><tbody>");
    for r in rows {
        t.push_str("<tr>");
        for c in r {
            t.push_str(&format!("<td>{}</td>", esc(c)));
        }
        t.push_str("</tr>");
    }
    t.push_str("</tbody></table>");
    t
}

const STYLE: &str = "
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1000px;padding:16px 20px;color:#1b1b1b;line-height:1.4}
h1{font-size:1.6em;margin:.2em 0}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
nav a{margin-right:.8em;color:#0060a0;text-decoration:none}
section{break-inside:avoid-page}
figure{margin:1em 0;break-inside:avoid}
figure svg,figure img{max-width:100%;height:auto;display:block;border:1px solid #e4e4e4}
figcaption{font-size:.92em;color:#333;margin-top:.3em}
table{border-collapse:collapse;font-size:.9em;margin:.6em 0}
td,th{border:1px solid #ddd;padding:2px 8px;text-align:right}th{background:#f4f4f4}
td:first-child,th:first-child{text-align:left}
.wf-absent{color:#666;font-style:italic}
.wf-warn{color:#8a4b00}
@media print{nav{display:none}body{max-width:none}}
";

/// The whole page.
pub fn document(title: &str, subtitle: &str, sections: &[Section]) -> String {
    let mut h = String::with_capacity(1 << 20);
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    // No request may leave the file: the policy says so to the browser as well.
    h.push_str("<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'\">\n");
    h.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    h.push_str(&format!(
        "<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        esc(title)
    ));
    h.push_str(&format!(
        "<header><h1>{}</h1><p>{}</p><nav>",
        esc(title),
        esc(subtitle)
    ));
    for s in sections {
        h.push_str(&format!("<a href=\"#{}\">{}</a>", s.id, esc(s.title)));
    }
    h.push_str("</nav></header>\n");
    for s in sections {
        h.push_str(&format!(
            "<section class=\"wf-section\" id=\"{}\">\n<h2>{}</h2>\n{}",
            s.id,
            esc(s.title),
            s.intro
        ));
        if let Some(why) = &s.absent {
            h.push_str(&format!("<p class=\"wf-absent\">{}</p>\n", esc(why)));
        }
        for f in &s.figures {
            let values = Value::Object(f.values.clone()).to_string();
            h.push_str(&format!(
                "<figure class=\"wf-figure\" id=\"{}\" data-values=\"{}\">\n",
                esc(&f.id),
                esc(&values)
            ));
            match &f.body {
                Drawing::Svg(svg) => h.push_str(svg),
                Drawing::Png(png) => {
                    use base64::Engine as _;
                    h.push_str(&format!(
                        "<img alt=\"{}\" src=\"data:image/png;base64,{}\">",
                        esc(&f.caption),
                        base64::engine::general_purpose::STANDARD.encode(png)
                    ));
                }
            }
            h.push_str(&format!(
                "\n<figcaption>{}</figcaption>\n</figure>\n",
                esc(&f.caption)
            ));
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_and_values_are_escaped() {
        let mut s = Section::new("capture", "The capture");
        let mut values = Map::new();
        values.insert("/a".into(), Value::String("x\"<y>'".into()));
        s.figures.push(Figure {
            id: "fig-a".into(),
            body: Drawing::Svg("<svg></svg>".into()),
            caption: "a < b & c".into(),
            values,
        });
        let h = document("t", "s", &[s]);
        assert!(h.contains("a &lt; b &amp; c"));
        assert!(h.contains("data-values=\"{&quot;/a&quot;:&quot;x\\&quot;&lt;y&gt;&#39;&quot;}\""));
        assert!(!h.contains("<script"));
    }
}
