//! The HTML page of a report: sections, tables, figures and collapsed blocks, all inline.

use std::fmt::Write as _;
use std::path::Path;

use base64::Engine as _;

use crate::{Error, Result};

/// Rows shown of a long CSV table.
pub const MAX_ROWS: usize = 40;

/// HTML-escapes text.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A CSV table cell: floats (as written by the CSV files, up to 17 digits) shortened to six
/// significant digits; anything else as it is.
pub fn cell(s: &str) -> String {
    let float_like = s.contains(['.', 'e', 'E'])
        && !s.contains(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E');
    match s.parse::<f64>() {
        Ok(v) if float_like && v.is_finite() => {
            let a = v.abs();
            if a != 0.0 && !(1e-3..1e6).contains(&a) {
                format!("{v:.5e}")
            } else {
                let t = format!("{v:.6}");
                t.trim_end_matches('0').trim_end_matches('.').to_string()
            }
        }
        _ => s.to_string(),
    }
}

/// One self-contained HTML page being written.
pub struct Page {
    body: String,
    title: String,
}

impl Page {
    /// A page with `title` as its heading.
    pub fn new(title: &str) -> Self {
        Self {
            body: format!("<h1>{}</h1>\n", escape(title)),
            title: title.to_string(),
        }
    }

    /// A fragment of HTML built by the report itself (its text already escaped).
    pub fn html(&mut self, html: &str) {
        self.body.push_str(html);
        self.body.push('\n');
    }

    /// A section heading.
    pub fn section(&mut self, name: &str) {
        let _ = writeln!(self.body, "<h2>{}</h2>", escape(name));
    }

    /// A grey note.
    pub fn note(&mut self, text: &str) {
        let _ = writeln!(self.body, "<p class=\"note\">{}</p>", escape(text));
    }

    /// A table of HTML cells (built by the report, text escaped); the columns listed in
    /// `numeric` are right-aligned.
    pub fn table(&mut self, header: &[&str], rows: &[Vec<String>], numeric: &[usize]) {
        self.body.push_str("<table>\n<tr>");
        for h in header {
            let _ = write!(self.body, "<th>{h}</th>");
        }
        self.body.push_str("</tr>\n");
        for row in rows {
            self.body.push_str("<tr>");
            for (k, c) in row.iter().enumerate() {
                let class = if numeric.contains(&k) {
                    " class=\"num\""
                } else {
                    ""
                };
                let _ = write!(self.body, "<td{class}>{c}</td>");
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</table>\n");
    }

    /// The PNG `png` inline, with an HTML caption.
    pub fn figure(&mut self, png: &Path, caption: &str) -> Result<()> {
        let bytes = std::fs::read(png).map_err(|e| Error::io(png, e))?;
        let data = base64::engine::general_purpose::STANDARD.encode(bytes);
        let alt = png
            .file_name()
            .map(|n| escape(&n.to_string_lossy()))
            .unwrap_or_default();
        let _ = writeln!(
            self.body,
            "<figure><img src=\"data:image/png;base64,{data}\" alt=\"{alt}\">\
             <figcaption>{caption}</figcaption></figure>"
        );
        Ok(())
    }

    /// Text in a collapsed block titled `summary`.
    pub fn pre_collapsed(&mut self, summary: &str, text: &str) {
        let _ = writeln!(
            self.body,
            "<details><summary>{}</summary><pre>{}</pre></details>",
            escape(summary),
            escape(text)
        );
    }

    /// The CSV file `p` as a collapsed table (its first [`MAX_ROWS`] rows), titled `name`
    /// with its row count.
    pub fn csv_collapsed(&mut self, p: &Path, name: &str) -> Result<()> {
        let io = |e: csv::Error| Error::io(p, std::io::Error::other(e));
        let mut r = csv::Reader::from_path(p).map_err(io)?;
        let header = r.headers().map_err(io)?.clone();
        let mut table = String::from("<table>\n<tr>");
        for h in &header {
            let _ = write!(table, "<th>{}</th>", escape(h));
        }
        table.push_str("</tr>\n");
        let mut n = 0;
        for rec in r.records() {
            let rec = rec.map_err(io)?;
            n += 1;
            if n > MAX_ROWS {
                continue;
            }
            table.push_str("<tr>");
            for c in &rec {
                let _ = write!(table, "<td>{}</td>", escape(&cell(c)));
            }
            table.push_str("</tr>\n");
        }
        table.push_str("</table>\n");
        let shown = if n > MAX_ROWS {
            format!("{n} rows, the first {MAX_ROWS} shown")
        } else {
            format!("{n} rows")
        };
        let _ = writeln!(
            self.body,
            "<details><summary>{} ({shown})</summary>\n{table}</details>",
            escape(name)
        );
        Ok(())
    }

    /// The whole page.
    pub fn finish(self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <title>{}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n{}</body>\n</html>\n",
            escape(&self.title),
            self.body
        )
    }
}

/// The page's style sheet: a readable column, tables with numbers aligned, figures at their
/// own size up to the column's width.
const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;margin:2em auto;\
max-width:1060px;padding:0 1.5em;color:#222;line-height:1.4}\n\
h1{font-size:1.6em;margin-bottom:0.3em}\nh2{font-size:1.25em;margin-top:1.6em;\
border-bottom:1px solid #ccc;padding-bottom:0.2em}\nh3{font-size:1.05em;margin:1.2em 0 0.3em}\n\
p.headline{font-size:1.12em;background:#f3f6fa;border-left:4px solid #3a6fb0;\
padding:0.7em 1em;margin:0.8em 0}\n\
table{border-collapse:collapse;margin:0.5em 0;font-size:0.9em}\n\
th,td{border:1px solid #c8c8c8;padding:3px 8px;text-align:left;vertical-align:top}\n\
th{background:#eef0f3}\ntd.num{text-align:right;font-variant-numeric:tabular-nums;\
white-space:nowrap}\n.key{color:#777;font-family:monospace;font-size:0.9em}\n\
.tables{display:flex;flex-wrap:wrap;gap:0 2.5em;align-items:flex-start}\n\
img{max-width:100%;height:auto;border:1px solid #ddd}\nfigure{margin:1em 0 1.6em}\n\
figcaption{color:#444;font-size:0.92em;margin-top:0.3em}\n\
details{margin:0.4em 0}\nsummary{cursor:pointer;color:#244f86}\n\
details table{font-size:0.8em}\n\
pre{background:#f6f6f6;padding:0.8em;overflow-x:auto;font-size:0.85em}\n.note{color:#666}\n";
