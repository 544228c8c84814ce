//! `report.html`: the same content as `report.md`, for a browser, with the figures inline.
//! A converter for exactly the Markdown [`crate::report::markdown`] writes: `#` headings,
//! tables, images, list items and paragraphs.

/// Escapes text for HTML.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Inline Markdown of one line: images `![alt](src)`, links `[text](href)`, code spans.
fn inline(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while !rest.is_empty() {
        let image = rest.starts_with("![");
        let link = rest.starts_with('[');
        if (image || link)
            && let Some(close) = rest.find("](")
            && let Some(end) = rest[close..].find(')')
        {
            let text = &rest[if image { 2 } else { 1 }..close];
            let target = &rest[close + 2..close + end];
            if image {
                out.push_str(&format!(
                    "<img src=\"{}\" alt=\"{}\">",
                    escape(target),
                    escape(text)
                ));
            } else {
                out.push_str(&format!(
                    "<a href=\"{}\">{}</a>",
                    escape(target),
                    escape(text)
                ));
            }
            rest = &rest[close + end + 1..];
            continue;
        }
        if let Some(r) = rest.strip_prefix('`')
            && let Some(end) = r.find('`')
        {
            out.push_str(&format!("<code>{}</code>", escape(&r[..end])));
            rest = &r[end + 1..];
            continue;
        }
        let next = rest[1..]
            .find(['!', '[', '`'])
            .map_or(rest.len(), |i| i + 1);
        out.push_str(&escape(&rest[..next]));
        rest = &rest[next..];
    }
    out
}

fn cells(line: &str) -> Vec<&str> {
    line.trim()
        .trim_start_matches('|')
        .trim_end_matches('|')
        .split('|')
        .map(str::trim)
        .collect()
}

/// The HTML page of a report's Markdown.
pub fn from_markdown(md: &str) -> String {
    let mut body = String::new();
    let lines: Vec<&str> = md.lines().collect();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        if line.starts_with('|') {
            body.push_str("<table>\n");
            let header = cells(line);
            body.push_str("<tr>");
            for h in header {
                body.push_str(&format!("<th>{}</th>", inline(h)));
            }
            body.push_str("</tr>\n");
            i += 2; // the |---| line
            while i < lines.len() && lines[i].starts_with('|') {
                body.push_str("<tr>");
                for c in cells(lines[i]) {
                    body.push_str(&format!("<td>{}</td>", inline(c)));
                }
                body.push_str("</tr>\n");
                i += 1;
            }
            body.push_str("</table>\n");
            continue;
        }
        if let Some(h) = line.strip_prefix("## ") {
            body.push_str(&format!("<h2>{}</h2>\n", inline(h)));
        } else if let Some(h) = line.strip_prefix("# ") {
            body.push_str(&format!("<h1>{}</h1>\n", inline(h)));
        } else if let Some(item) = line.strip_prefix("- ") {
            body.push_str(&format!("<p>&bull; {}</p>\n", inline(item)));
        } else if !line.trim().is_empty() {
            body.push_str(&format!("<p>{}</p>\n", inline(line)));
        }
        i += 1;
    }
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>lifelong report</title>\n<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:left}}img{{max-width:100%}}</style></head>\n<body>\n{body}</body></html>\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headings_tables_images_and_escaping() {
        let md = "# T\n\n## e\n\n![curves](e_rewards.png) ([SVG](e.svg))\n\n| a | b |\n|---|---|\n| x<y | `1` |\n\n- not finished: `d`\n";
        let html = from_markdown(md);
        assert!(
            html.contains("<h1>T</h1>") && html.contains("<h2>e</h2>"),
            "{html}"
        );
        assert!(
            html.contains("<img src=\"e_rewards.png\" alt=\"curves\"> (<a href=\"e.svg\">SVG</a>)"),
            "{html}"
        );
        assert!(html.contains("<tr><th>a</th><th>b</th></tr>"), "{html}");
        assert!(
            html.contains("<tr><td>x&lt;y</td><td><code>1</code></td></tr>"),
            "{html}"
        );
        assert!(
            html.contains("<p>&bull; not finished: <code>d</code></p>"),
            "{html}"
        );
    }
}
