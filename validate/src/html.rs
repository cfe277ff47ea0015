//! The one HTML path: every page Bellows writes (the validation report, the seed
//! regression, the demo's index) is a maud template wrapped by [`page`], with the one
//! stylesheet `style.css` inlined, so each file is self-contained. maud escapes every
//! interpolated value, in text and in attributes alike (`"`, `<`, `>`, `&`; a `'` needs
//! none, since maud writes every attribute in double quotes).

use maud::{DOCTYPE, Markup, PreEscaped, html};

/// The stylesheet of every page.
const STYLE: &str = include_str!("style.css");

/// A complete page: title, stylesheet, body.
pub fn page(title: &str, body: Markup) -> String {
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                title { (title) }
                style { (PreEscaped(STYLE)) }
            }
            body { (body) }
        }
    }
    .into_string()
}

/// `PASS` or `FAIL` with its class.
pub fn verdict(pass: bool) -> Markup {
    if pass {
        html! { span.pass { "PASS" } }
    } else {
        html! { span.fail { "FAIL" } }
    }
}

/// An SVG file's markup, to inline (it is ours: plotters wrote it).
pub fn inline_svg(svg: &str) -> Markup {
    PreEscaped(svg.find("<svg").map_or(svg, |i| &svg[i..]).to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A metadata value with every character that matters to HTML, in text and in an
    /// attribute: nothing of it survives unescaped.
    #[test]
    fn values_are_escaped_in_text_and_attributes() {
        let v = r#"a"b'c<d>e&f"#;
        let out = page(v, html! { p title=(v) { (v) } a href=(v) { "x" } });
        assert!(!out.contains(v), "{out}");
        let escaped_text = "a&quot;b'c&lt;d&gt;e&amp;f";
        assert_eq!(out.matches(escaped_text).count(), 4, "title, p text, two attributes: {out}");
        // Every attribute is double-quoted, so the unescaped `'` cannot end one.
        assert!(out.contains(&format!("title=\"{escaped_text}\"")), "{out}");
        assert!(out.starts_with("<!DOCTYPE html>") && out.contains("border-collapse"));
    }
}
