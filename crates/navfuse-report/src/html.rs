//! One self-contained HTML page: the summary table and every figure's SVG inlined (no
//! external file, script or font). A few lines of script mark each figure once the browser
//! has laid its SVG out (`data-rendered="yes"` on the figure, and the count in
//! `data-plots-rendered` on the body), which headless-browser tests read back.

use crate::report::Report;
use std::fmt::Write as _;

/// Escape text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "
body { font-family: sans-serif; margin: 24px auto; max-width: 1140px; color: #222; }
h1 { font-size: 22px; margin-bottom: 4px; }
h2 { font-size: 17px; margin: 28px 0 6px; }
table.summary { border-collapse: collapse; margin: 12px 0 18px; font-size: 14px; }
table.summary th, table.summary td { border-bottom: 1px solid #ddd; padding: 4px 14px 4px 6px; text-align: left; vertical-align: top; }
table.summary tr.group th { background: #f2f2f2; font-size: 13px; text-transform: uppercase; letter-spacing: 0.04em; }
table.summary td.value { font-family: monospace; }
nav a { margin-right: 12px; font-size: 14px; }
figure.plot { margin: 18px 0 8px; border: 1px solid #e4e4e4; }
figure.plot svg { display: block; max-width: 100%; height: auto; }
";

/// Marks every figure whose SVG the browser has laid out with a non-empty box.
const SCRIPT: &str = "
window.addEventListener('load', function () {
  var figs = document.querySelectorAll('figure.plot');
  var n = 0;
  figs.forEach(function (f) {
    var svg = f.querySelector('svg');
    if (!svg) { f.setAttribute('data-rendered', 'no'); return; }
    var box = svg.getBBox();
    var shapes = svg.querySelectorAll('polyline, path, polygon, circle, rect, line').length;
    var ok = box.width > 0 && box.height > 0 && shapes > 0;
    f.setAttribute('data-rendered', ok ? 'yes' : 'no');
    f.setAttribute('data-shapes', String(shapes));
    if (ok) { n += 1; }
  });
  document.body.setAttribute('data-plots-rendered', String(n));
  document.body.setAttribute('data-plots-total', String(figs.length));
});
";

/// Drop an XML declaration or doctype before the `<svg` element (not allowed inline).
fn inline_svg(svg: &str) -> &str {
    match svg.find("<svg") {
        Some(i) => &svg[i..],
        None => svg,
    }
}

pub fn page(r: &Report) -> String {
    let mut h = String::with_capacity(r.figures.iter().map(|f| f.svg.len()).sum::<usize>() + 8192);
    let title = escape(&r.title);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"generator\" content=\"navfuse report\">\n<title>{title}</title>\n\
         <style>{STYLE}</style>\n</head>\n<body>\n<h1>{title}</h1>\n"
    );
    h.push_str("<nav>");
    h.push_str("<a href=\"#summary\">summary</a>");
    for f in &r.figures {
        let _ = write!(
            h,
            "<a href=\"#fig-{}\">{}</a>",
            escape(&f.name),
            escape(&f.name)
        );
    }
    h.push_str("</nav>\n<h2 id=\"summary\">Summary</h2>\n<table class=\"summary\">\n");
    let mut group = "";
    for row in &r.summary {
        if row.group != group {
            group = &row.group;
            let _ = writeln!(
                h,
                "<tr class=\"group\"><th colspan=\"2\">{}</th></tr>",
                escape(group)
            );
        }
        let _ = writeln!(
            h,
            "<tr><th>{}</th><td class=\"value\">{}</td></tr>",
            escape(&row.name),
            escape(&row.value)
        );
    }
    h.push_str("</table>\n");
    for f in &r.figures {
        let name = escape(&f.name);
        // The SVG carries its own title; the figure names it for screen readers.
        let _ = write!(
            h,
            "<section>\n<figure class=\"plot\" id=\"fig-{name}\" data-plot=\"{name}\" aria-label=\"{}\">\n",
            escape(&f.title)
        );
        h.push_str(inline_svg(&f.svg));
        let _ = write!(
            h,
            "\n<figcaption hidden>{name}.svg</figcaption>\n</figure>\n</section>\n"
        );
    }
    let _ = write!(h, "<script>{SCRIPT}</script>\n</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{RenderedFigure, SummaryRow};

    #[test]
    fn page_inlines_every_figure_and_escapes_text() {
        let r = Report {
            title: "a <b> & c".into(),
            figures: vec![
                RenderedFigure {
                    name: "one".into(),
                    title: "One".into(),
                    svg: "<?xml version=\"1.0\"?>\n<svg><circle/></svg>".into(),
                },
                RenderedFigure {
                    name: "two".into(),
                    title: "Two".into(),
                    svg: "<svg><rect/></svg>".into(),
                },
            ],
            summary: vec![SummaryRow::new("g", "file", "/tmp/<x>.csv")],
        };
        let p = page(&r);
        assert!(p.contains("a &lt;b&gt; &amp; c"));
        assert!(p.contains("/tmp/&lt;x&gt;.csv"));
        assert!(p.contains("id=\"fig-one\""));
        assert!(p.contains("id=\"fig-two\""));
        assert!(!p.contains("<?xml"));
        assert_eq!(p.matches("<svg").count(), 2);
    }
}
