//! `report.html`: the Markdown report as one self-contained page for a browser — the same
//! text and tables (rendered by pulldown-cmark, CommonMark with GitHub tables), every figure's
//! SVG inlined in place of its image link, a small stylesheet, no script and no external asset.

use std::path::Path;

use pulldown_cmark::{CowStr, Event, Options, Parser, Tag, TagEnd};

const STYLE: &str = "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #ccc;padding:0.3em 0.6em;text-align:left}\
th{background:#f3f3f3}tr:nth-child(even) td{background:#fafafa}code{background:#f3f3f3;padding:0 0.2em}\
figure{margin:1em 0}figure svg{max-width:100%;height:auto}figcaption{font-size:0.85em;color:#555}";

/// A figure the page links that cannot be inlined.
#[derive(Debug, thiserror::Error)]
#[error("{dir}: figure {file}: {source}")]
pub struct FigureError {
    /// The report's folder.
    pub dir: String,
    /// The figure's file name, as linked.
    pub file: String,
    /// Why it could not be read.
    pub source: std::io::Error,
}

/// Renders `markdown` to a page; an image link to a local `.svg` in `dir` becomes that SVG
/// inline in a `<figure>` (its alt text the caption). A figure whose file cannot be read is an
/// error, not a broken image.
pub fn render(markdown: &str, dir: &Path, title: &str) -> Result<String, FigureError> {
    let parser = Parser::new_ext(markdown, Options::ENABLE_TABLES);
    let mut events: Vec<Event<'_>> = Vec::new();
    // Inside an image: its alt text is collected, the link's own events dropped.
    let mut image: Option<(String, String)> = None;
    for ev in parser {
        match (&mut image, ev) {
            (None, Event::Start(Tag::Image { dest_url, .. })) if is_local_svg(&dest_url) => {
                image = Some((dest_url.to_string(), String::new()));
            }
            (Some((_, alt)), Event::Text(t) | Event::Code(t) | Event::InlineHtml(t)) => alt.push_str(&t),
            (Some(_), Event::End(TagEnd::Image)) => {
                let (file, alt) = image.take().unwrap_or_default();
                let svg = std::fs::read_to_string(dir.join(&file)).map_err(|source| FigureError {
                    dir: dir.display().to_string(),
                    file: file.clone(),
                    source,
                })?;
                let svg = svg.trim_start_matches("<?xml version=\"1.0\" encoding=\"UTF-8\"?>").trim();
                events.push(Event::Html(CowStr::from(format!(
                    "<figure data-figure=\"{}\">{svg}<figcaption>{}</figcaption></figure>",
                    escape(&file),
                    escape(&alt)
                ))));
            }
            (Some(_), _) => {}
            (None, ev) => events.push(ev),
        }
    }
    let mut body = String::with_capacity(markdown.len() * 2);
    pulldown_cmark::html::push_html(&mut body, events.into_iter());
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}</body>\n</html>\n",
        escape(title)
    ))
}

/// A relative link to an SVG file in the report's folder (not a URL, not a path out of it).
fn is_local_svg(url: &str) -> bool {
    url.ends_with(".svg") && !url.contains(':') && !url.contains('/') && !url.contains('\\')
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_inlined_and_tables_rendered() {
        let dir = std::env::temp_dir().join(format!("railrig-html-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.svg"), "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\"></svg>").unwrap();
        let md =
            "# T\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n![lateral <x>](a.svg)\n\n![remote](http://example.com/b.svg)\n";
        let html = render(md, &dir, "t").unwrap();
        assert!(html.contains("<table>") && html.contains("<td>1</td>"), "{html}");
        assert!(html.contains("<figure data-figure=\"a.svg\"><svg xmlns"), "{html}");
        assert!(html.contains("<figcaption>lateral &lt;x&gt;</figcaption>"), "{html}");
        assert!(!html.contains("<?xml"));
        // Only local SVGs are inlined; anything else stays a link (the report writes none).
        assert!(html.contains("src=\"http://example.com/b.svg\""));
        let e = render("![missing](nope.svg)", &dir, "t").unwrap_err().to_string();
        assert!(e.contains("figure nope.svg"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
