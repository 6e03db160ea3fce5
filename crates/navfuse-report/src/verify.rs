//! Checks of written reports: each SVG is well-formed XML with drawn shapes, and the HTML
//! page inlines every figure. `navfuse report` runs them on what it wrote; the end-to-end
//! tests run them on the files.

/// What an SVG document contains.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SvgStats {
    pub width: Option<String>,
    pub height: Option<String>,
    /// `polyline`, `path`, `polygon`, `line` elements.
    pub strokes: usize,
    /// `circle` and `rect` elements.
    pub marks: usize,
    /// `text` elements.
    pub texts: usize,
}

/// Parse `svg` as XML and count its drawing elements. Fails on malformed XML or a root that
/// is not `<svg>`.
pub fn svg_stats(svg: &str) -> Result<SvgStats, String> {
    let doc = roxmltree::Document::parse(svg).map_err(|e| e.to_string())?;
    let root = doc.root_element();
    if root.tag_name().name() != "svg" {
        return Err(format!(
            "root element is <{}>, not <svg>",
            root.tag_name().name()
        ));
    }
    let mut s = SvgStats {
        width: root.attribute("width").map(str::to_string),
        height: root.attribute("height").map(str::to_string),
        ..SvgStats::default()
    };
    for n in root.descendants().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "polyline" | "path" | "polygon" | "line" => s.strokes += 1,
            "circle" | "rect" => s.marks += 1,
            "text" => s.texts += 1,
            _ => {}
        }
    }
    Ok(s)
}

/// The inline SVG of each `<figure ... data-plot="NAME">` of a report page, by name.
pub fn html_figures(html: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("<figure") {
        rest = &rest[i..];
        let name = rest
            .find("data-plot=\"")
            .map(|j| &rest[j + 11..])
            .and_then(|s| s.find('"').map(|k| s[..k].to_string()))
            .unwrap_or_default();
        let end = rest.find("</figure>").unwrap_or(rest.len());
        let body = &rest[..end];
        let svg = match (body.find("<svg"), body.rfind("</svg>")) {
            (Some(a), Some(b)) if b > a => body[a..b + 6].to_string(),
            _ => String::new(),
        };
        out.push((name, svg));
        rest = &rest[end..];
        if rest.len() > 9 {
            rest = &rest[9..];
        } else {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_rejects() {
        let s = svg_stats("<svg width=\"10\" xmlns=\"http://www.w3.org/2000/svg\"><g><polyline points=\"0,0 1,1\"/><circle r=\"1\"/><text>a</text></g></svg>")
            .expect("valid");
        assert_eq!((s.strokes, s.marks, s.texts), (1, 1, 1));
        assert_eq!(s.width.as_deref(), Some("10"));
        assert!(svg_stats("<svg><polyline></svg>").is_err());
        assert!(svg_stats("<html/>").is_err());
    }

    #[test]
    fn finds_inline_figures() {
        let h = "<p><figure class=\"plot\" data-plot=\"a\"><svg><rect/></svg></figure>\
                 <figure data-plot=\"b\"><svg></svg></figure></p>";
        let f = html_figures(h);
        assert_eq!(f.len(), 2);
        assert_eq!(f[0], ("a".to_string(), "<svg><rect/></svg>".to_string()));
        assert_eq!(f[1].0, "b");
    }
}
